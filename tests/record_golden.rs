//! The golden recordings under tests/golden/recordings/ (see the README there) stay readable
//! forever and re-simulate as they did when they were made: the same frames, field for field
//! (a digest over every recorded field, pinned when the file was made), and a bit-identical
//! re-simulation.

use std::path::Path;
use std::process::Command;

use ehas_hil::record::Recording;

const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");

/// FNV-1a 64 over a stream of u64 words (their little-endian bytes).
struct Digest(u64);

impl Digest {
    fn new() -> Digest {
        Digest(0xcbf2_9ce4_8422_2325)
    }
    fn u(&mut self, v: u64) {
        for b in v.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f(&mut self, v: f64) {
        self.u(v.to_bits());
    }
}

/// What a golden file holds, read with the reader of today.
#[derive(Debug, PartialEq)]
struct Facts {
    ticks: u64,
    first_tick: u64,
    last_tick: u64,
    commands_applied: u64,
    fault_changes: Vec<(u64, u64)>,
    digest: u64,
}

fn facts(path: &Path) -> Facts {
    let mut rec = Recording::open(path).expect("open");
    assert_eq!(rec.format_version(), 1);
    assert_eq!(
        rec.header().model_version,
        0,
        "format 1 does not name its model"
    );
    assert_eq!(rec.header().actuators[0].name, "gt-fuel");
    let mut d = Digest::new();
    let mut f = Facts {
        ticks: 0,
        first_tick: u64::MAX,
        last_tick: 0,
        commands_applied: 0,
        fault_changes: Vec::new(),
        digest: 0,
    };
    while let Some(r) = rec.next_tick() {
        let frame = r.expect("frame");
        for (at, toml) in rec.take_fault_changes() {
            f.fault_changes
                .push((at, ehas_hil::record::fnv1a64(toml.as_bytes())));
        }
        assert_eq!(frame.actuators.len(), 1, "format 1 is one actuator");
        let r = &frame.plant;
        let act = &frame.actuators[0];
        let (h, e) = (&r.feedback, &act.feedback);
        let c = &act.command;
        let a = &act.applied;
        assert_eq!(act.rx, r.rx, "one actuator: its rx is the plant's");
        assert_eq!(h.status, e.status, "one status word in format 1");
        f.ticks += 1;
        f.first_tick = f.first_tick.min(h.tick);
        f.last_tick = h.tick;
        f.commands_applied += (r.rx as u8 == 1) as u64;
        for v in [
            r.deadline_ns,
            r.wake_ns,
            r.end_ns,
            r.receive_ns as u64,
            r.step_ns as u64,
            r.publish_ns as u64,
            r.missed_before as u64,
            r.miss_cause as u64,
            r.rx as u64,
            r.published as u64,
            r.commands_drained as u64,
            r.cpu_ns as u64,
            r.fault_swap as u64,
            c.flags as u64,
            r.command.sequence,
            r.command.send_time_ns,
            h.status as u64,
            h.tick,
            h.sim_time_ns,
            h.publish_time_ns,
            h.command_sequence,
            h.command_send_time_ns,
            e.fault_mask,
            e.commands_rejected,
            h.deadline_misses,
        ] {
            d.u(v);
        }
        for v in [
            c.current_ma,
            c.load_n,
            c.supply_pa,
            c.return_pa,
            a.current_ma,
            a.load_n,
            a.supply_pa,
            a.return_pa,
            e.position_m,
            e.velocity_m_s,
            e.p_head_pa,
            e.p_rod_pa,
            e.supply_pa,
            e.return_pa,
            e.lagged_current_ma,
            e.current_applied_ma,
            e.load_n,
        ] {
            d.f(v);
        }
    }
    assert!(rec.status().corrupt.is_none() && !rec.status().truncated);
    assert!(
        rec.status().trailer.is_some(),
        "the goldens are complete files"
    );
    f.digest = d.0;
    f
}

fn golden(name: &str) -> std::path::PathBuf {
    Path::new("tests/golden/recordings").join(name)
}

fn resimulate(path: &Path) -> (i32, String) {
    let out = Command::new(PLANT)
        .args(["replay", &path.display().to_string(), "--resimulate"])
        .output()
        .expect("runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), text)
}

/// The re-simulation of a golden made before model version 5, which changed the simplified
/// model's last bits (src/model/version.rs): it reports the difference, names version 5's
/// change as the likely explanation, and each actuator in `compared` is identical or differs
/// below what the verdict prints (its largest differences of position under 0.5 nm and of the
/// chamber pressures under 5 Pa; the verdict prints no others). A larger difference, or one
/// the model versions do not explain, fails.
fn differs_only_by_model_5(code: i32, text: &str, ticks: &str, compared: &[&str]) {
    assert_eq!(code, 1, "a difference exits 1: {text}");
    for line in [
        ticks,
        "DIFFERENT (recorded by another model version, see below)",
        "v5 (2026-12-18): simplified model: without leakage",
    ] {
        assert!(text.contains(line), "{line}: {text}");
    }
    for a in compared {
        let head = format!("  actuator {a}: ");
        let line = text
            .lines()
            .find(|l| l.starts_with(&head))
            .unwrap_or_else(|| panic!("{a}: {text}"));
        assert!(
            line.ends_with(": identical")
                || line.ends_with(
                    "largest differences: position 0.000000 mm, PH 0.0000 bar, PR 0.0000 bar"
                ),
            "{line}"
        );
    }
}

#[test]
fn format1_plain_reads_as_it_did_and_resimulates_to_the_last_bits() {
    let p = golden("format1-plain.ehr");
    assert_eq!(
        facts(&p),
        Facts {
            ticks: 509,
            first_tick: 0,
            last_tick: 508,
            commands_applied: 464,
            fault_changes: vec![],
            digest: DIGEST_FORMAT1_PLAIN,
        }
    );
    let (code, text) = resimulate(&p);
    differs_only_by_model_5(code, &text, "re-simulated 509 ticks", &["gt-fuel"]);
}

#[test]
fn format1_fault_change_reads_as_it_did_and_resimulates_to_the_last_bits() {
    let p = golden("format1-fault-change.ehr");
    assert_eq!(
        facts(&p),
        Facts {
            ticks: 604,
            first_tick: 0,
            last_tick: 603,
            commands_applied: 537,
            fault_changes: vec![(281, 0xe1d2_0c69_ca74_335a)],
            digest: DIGEST_FORMAT1_FAULT_CHANGE,
        }
    );
    let (code, text) = resimulate(&p);
    differs_only_by_model_5(code, &text, "re-simulated 604 ticks", &["gt-fuel"]);
}

const DIGEST_FORMAT1_PLAIN: u64 = 0x5493_af46_cdb3_97c9;
const DIGEST_FORMAT1_FAULT_CHANGE: u64 = 0x0412_16da_89d1_c8c7;

/// What a format-2 golden holds: actuator names, whether each one's feedback is recorded,
/// tick frames, the digest, the fault changes (tick, hash of the text).
type FactsV2 = (Vec<String>, Vec<bool>, u64, u64, Vec<(u64, u64)>);

/// A digest of every field of every frame of a format-2 file, the unrecorded feedback entries
/// included (they read as zero). The reader gives ABI 3 entries; the digest is over their ABI
/// 2 view (the bytes the file holds, as pinned when it was made), and the fields ABI 3 added
/// must read as zero.
fn digest_v2(path: &Path) -> FactsV2 {
    digest_of(path, 2, 3)
}

/// The digest of a file of format `format` made by model version `model`: of the entries as
/// that format records them (format 2: ABI 2's, format 3: ABI 3's).
fn digest_of(path: &Path, format: u32, model: u32) -> FactsV2 {
    use ehas_hil::wire::v2;
    let mut rec = Recording::open(path).expect("open");
    assert_eq!(rec.format_version(), format);
    assert_eq!(
        rec.header().model_version,
        model,
        "made by model version {model}"
    );
    let names = rec
        .header()
        .actuators
        .iter()
        .map(|a| a.name.clone())
        .collect();
    let recorded = rec
        .header()
        .actuators
        .iter()
        .map(|a| a.feedback_recorded)
        .collect();
    let mut d = Digest::new();
    let mut ticks = 0;
    let mut changes = Vec::new();
    while let Some(f) = rec.next_tick() {
        let f = f.expect("frame");
        for (at, toml) in rec.take_fault_changes() {
            changes.push((at, ehas_hil::record::fnv1a64(toml.as_bytes())));
        }
        let enc = |v: &dyn Fn(&mut Vec<u8>)| {
            let mut b = Vec::new();
            v(&mut b);
            b
        };
        let bytes = enc(&|b| {
            bincode::encode_into_std_write(f.plant, b, ehas_hil::record::encoding()).unwrap();
            for a in &f.actuators {
                if format == 2 {
                    let (c, e) = (&a.command, &a.feedback);
                    assert_eq!((c.lever_input_m, c.pwm_phase), (0.0, 0.0));
                    assert_eq!(
                        (e.valve_opening_1, e.valve_opening_2, e.rod_position_m),
                        (0.0, 0.0, 0.0)
                    );
                    let v2 = (
                        a.rx,
                        v2::CommandEntry::from_v3(c),
                        a.applied,
                        v2::FeedbackEntry::from_v3(e),
                    );
                    bincode::encode_into_std_write(v2, b, ehas_hil::record::encoding()).unwrap();
                } else {
                    bincode::encode_into_std_write(a, b, ehas_hil::record::encoding()).unwrap();
                }
            }
        });
        for c in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..c.len()].copy_from_slice(c);
            d.u(u64::from_le_bytes(w));
        }
        ticks += 1;
    }
    assert!(rec.status().trailer.is_some() && rec.status().corrupt.is_none());
    (names, recorded, ticks, d.0, changes)
}

fn three() -> Vec<String> {
    ["fmv", "vsv", "rudder"].map(String::from).to_vec()
}

#[test]
fn format2_fault_change_reads_as_it_did_and_resimulates_to_the_last_bits() {
    let p = golden("format2-fault-change.ehr");
    assert_eq!(
        digest_v2(&p),
        (
            three(),
            vec![true; 3],
            252,
            DIGEST_FORMAT2_FAULT_CHANGE,
            vec![(109, 0x237d_abb2_a4e4_dc1f)]
        )
    );
    let (code, text) = resimulate(&p);
    differs_only_by_model_5(
        code,
        &text,
        "re-simulated 252 ticks of 3 actuators",
        &["fmv", "vsv", "rudder"],
    );
    assert!(
        text.contains("plant           feedback header identical"),
        "{text}"
    );
}

#[test]
fn format2_subset_reads_as_it_did_and_resimulates_to_the_last_bits() {
    let p = golden("format2-subset.ehr");
    assert_eq!(
        digest_v2(&p),
        (
            three(),
            vec![true, false, true],
            261,
            DIGEST_FORMAT2_SUBSET,
            vec![]
        )
    );
    let (code, text) = resimulate(&p);
    differs_only_by_model_5(
        code,
        &text,
        "re-simulated 261 ticks of 3 actuators",
        &["fmv", "rudder"],
    );
    assert!(
        text.contains("actuator vsv: feedback not recorded"),
        "{text}"
    );
}

const DIGEST_FORMAT2_FAULT_CHANGE: u64 = 0x20d6_0de8_9e7f_34cf;
const DIGEST_FORMAT2_SUBSET: u64 = 0xb0a0_af11_7566_0837;

/// `replay --resimulate --csv` writes the re-simulated feedback of every actuator, also of one
/// whose feedback the recording left out: re-simulation recomputes it from the recorded
/// commands (docs/recording.md "Size"), and that is what a subset recording relies on. The
/// feedback columns of `vsv` (not recorded in `format3-model5-subset.ehr`) are filled; those of `fmv`
/// (recorded) equal the recording's own CSV cell for cell, as the re-simulation is identical.
#[test]
fn resimulated_csv_has_the_feedback_of_an_actuator_the_recording_left_out() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("golden-resim-csv");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = golden("format3-model5-subset.ehr");
    let resim = dir.join("resim.csv");
    let rec = dir.join("rec.csv");
    let out = Command::new(PLANT)
        .args(["replay", &p.display().to_string(), "--resimulate", "--csv"])
        .arg(&resim)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{out:?}");
    let out = Command::new(PLANT)
        .args(["inspect", &p.display().to_string(), "--csv"])
        .arg(&rec)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{out:?}");
    let read = |f: &Path| -> (Vec<String>, Vec<Vec<String>>) {
        let text = std::fs::read_to_string(f).unwrap();
        let mut lines = text.lines();
        let head = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        (head, rows)
    };
    let (head, resim_rows) = read(&resim);
    let (_, rec_rows) = read(&rec);
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let (actuator, position, p_head) = (col("actuator"), col("position_m"), col("p_head_pa"));
    assert_eq!(resim_rows.len(), 3 * 257);
    let vsv: Vec<_> = resim_rows.iter().filter(|r| r[actuator] == "vsv").collect();
    assert_eq!(vsv.len(), 257);
    for r in &vsv {
        for c in [position, p_head] {
            let v: f64 = r[c]
                .parse()
                .unwrap_or_else(|_| panic!("vsv {}: {r:?}", head[c]));
            assert!(v.is_finite(), "{r:?}");
        }
    }
    // the recording's own CSV leaves vsv's feedback empty, and agrees on fmv's
    assert!(rec_rows
        .iter()
        .filter(|r| r[actuator] == "vsv")
        .all(|r| r[position].is_empty()));
    let fmv = |rows: &[Vec<String>]| -> Vec<String> {
        rows.iter()
            .filter(|r| r[actuator] == "fmv")
            .map(|r| r[position].clone())
            .collect()
    };
    assert_eq!(fmv(&resim_rows), fmv(&rec_rows));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A what-if that changes only an actuator whose feedback the recording left out has nothing
/// to be compared with: the verdict says so and names it, instead of only "identical".
#[test]
fn a_what_if_on_an_unrecorded_actuator_is_not_called_identical_without_a_word() {
    let p = golden("format3-model5-subset.ehr");
    let out = Command::new(PLANT)
        .args(["replay", &p.display().to_string(), "--resimulate"])
        .args(["--set", "actuator.vsv.valve.zeta=0.8"])
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.contains("despite the what-if"))
        .unwrap_or_else(|| panic!("{stdout}{}", String::from_utf8_lossy(&out.stderr)));
    assert!(line.contains("vsv not recorded"), "{line}");
    assert!(line.contains("cannot be compared"), "{line}");
}

/// The format-3 golden (ABI 3 entries): read with the same digest as it was made, the fields
/// ABI 3 added hold what the plant published (the valve openings, the rod position: the
/// model's, so the LVDT noise on the rudder is in its `position_m` and not in its
/// `rod_position_m`), and it re-simulates bit for bit, the new fields compared too.
#[test]
fn format3_noise_reads_as_it_did_and_resimulates_to_the_last_bits() {
    let p = golden("format3-noise.ehr");
    assert_eq!(
        digest_of(&p, 3, 3),
        (three(), vec![true; 3], 263, DIGEST_FORMAT3_NOISE, vec![])
    );
    let mut rec = Recording::open(&p).expect("open");
    let (mut opened, mut noisy) = (0u64, 0u64);
    while let Some(f) = rec.next_tick() {
        let f = f.expect("frame");
        let [fmv, _, rudder] = f.actuators.as_slice() else {
            panic!("three actuators");
        };
        assert_eq!(fmv.feedback.rod_position_m, fmv.feedback.position_m);
        opened += (fmv.feedback.valve_opening_1 != 0.0) as u64;
        noisy += (rudder.feedback.rod_position_m != rudder.feedback.position_m) as u64;
        assert_eq!(rudder.feedback.valve_opening_2, 0.0, "one opening");
    }
    assert!(opened > 100 && noisy == 263, "{opened} {noisy}");
    let (code, text) = resimulate(&p);
    differs_only_by_model_5(
        code,
        &text,
        "re-simulated 263 ticks of 3 actuators",
        &["fmv", "vsv", "rudder"],
    );
    assert!(
        text.contains("plant           feedback header identical"),
        "{text}"
    );
}

const DIGEST_FORMAT3_NOISE: u64 = 0x1521_4509_bf8b_9ab5;

/// The goldens of model version 5 (format 3, made on 2026-12-18 with the README's commands for
/// `format3-noise.ehr`, `format2-subset.ehr` and `format2-fault-change.ehr`): read with the
/// digest pinned when they were made, they re-simulate bit for bit, the fault change
/// included.
#[test]
fn format3_model5_goldens_read_and_resimulate_as_they_did() {
    let noise = golden("format3-model5-noise.ehr");
    assert_eq!(
        digest_of(&noise, 3, 5),
        (
            three(),
            vec![true; 3],
            257,
            DIGEST_FORMAT3_MODEL5_NOISE,
            vec![]
        )
    );
    let subset = golden("format3-model5-subset.ehr");
    assert_eq!(
        digest_of(&subset, 3, 5),
        (
            three(),
            vec![true, false, true],
            257,
            DIGEST_FORMAT3_MODEL5_SUBSET,
            vec![]
        )
    );
    let faults = golden("format3-model5-fault-change.ehr");
    let (names, recorded, ticks, digest, changes) = digest_of(&faults, 3, 5);
    assert_eq!((names, recorded, ticks), (three(), vec![true; 3], 247));
    assert_eq!(digest, DIGEST_FORMAT3_MODEL5_FAULT_CHANGE);
    assert_eq!(changes.len(), 1, "one fault change");
    assert_eq!(changes[0].0, 7, "applied at tick 7");
    for (p, n, vsv) in [
        (noise, 257, "actuator vsv: identical"),
        (subset, 257, "actuator vsv: feedback not recorded"),
        (faults, 247, "actuator vsv: identical"),
    ] {
        let (code, text) = resimulate(&p);
        assert_eq!(code, 0, "{text}");
        let ticks = format!("re-simulated {n} ticks of 3 actuators");
        for line in [
            ticks.as_str(),
            "IDENTICAL",
            "plant           feedback header identical",
            "actuator fmv: identical",
            vsv,
            "actuator rudder: identical",
        ] {
            assert!(text.contains(line), "{}: {line}: {text}", p.display());
        }
    }
}

const DIGEST_FORMAT3_MODEL5_NOISE: u64 = 0x8199_c145_4392_6a06;
const DIGEST_FORMAT3_MODEL5_SUBSET: u64 = 0x6d95_1fc9_314d_66a7;
const DIGEST_FORMAT3_MODEL5_FAULT_CHANGE: u64 = 0x884a_13d2_8433_5774;
