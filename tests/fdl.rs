//! The example fault detector (src/fdl.rs, tools/fdl.rs): offline against the tick engine (no
//! IPC) for every scenario, both models, healthy and faulted; determinism and gaps; no
//! allocation per sample; and the FDL client live against a plant process.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use ehas_hil::config::HilConfig;
use ehas_hil::faults::{FaultEvent, FaultKind, FaultSchedule, PlantFault};
use ehas_hil::fdl::{DetectedFault, Detection, Detector, FdlSettings};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::scenario::{Drive, PiController, Scenario};
use ehas_hil::wire::v1::{
    Command, Feedback, ABI_VERSION, CMD_RETURN_OVERRIDE, CMD_SUPPLY_OVERRIDE,
};

#[path = "support/one_actuator.rs"]
mod one_actuator;
use one_actuator::OneActuator;

const MODES: [PlantMode; 2] = [PlantMode::Simplified, PlantMode::Reference];

fn cfg() -> HilConfig {
    HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).expect("gt-fuel loads")
}

fn scenario_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir("hil-config/scenarios")
        .expect("scenarios dir")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

/// One run: the feedback of every tick and the supply the controller expected at each tick.
struct Run {
    feedback: Vec<Feedback>,
    expected_supply: Vec<f64>,
}

/// Drives the tick engine through `sc` (open loop: its current profile; closed loop: its P/PI
/// controller on the fed-back position), loads and pressures as commands, for at most
/// `max_s` simulated seconds.
fn drive(
    cfg: &HilConfig,
    mode: PlantMode,
    sc: &Scenario,
    faults: &FaultSchedule,
    max_s: f64,
) -> Run {
    let mut cfg = cfg.clone();
    cfg.actuators[0].initial_position_m = sc.initial.position_m;
    let dt = cfg.tick_s();
    let n = sc.ticks(dt).min((max_s / dt).round() as u64);
    let mut e = Engine::with_faults(&cfg, mode, faults);
    let mut pi = PiController::for_drive(&sc.drive, cfg.actuators[0].params.valve_i_max_ma);
    let mut pos = sc.initial.position_m;
    let mut run = Run {
        feedback: Vec::with_capacity(n as usize),
        expected_supply: Vec::with_capacity(n as usize),
    };
    for k in 0..n {
        let t = k as f64 * dt;
        let env = sc.environment_at(&cfg, t);
        let current = match (&sc.drive, pi.as_mut()) {
            (Drive::OpenLoop { current_ma }, _) => current_ma.value_at(t),
            (Drive::ClosedLoop { reference_m, .. }, Some(c)) => {
                c.update(reference_m.value_at(t), pos, dt)
            }
            _ => 0.0,
        };
        let cmd = Command {
            version: ABI_VERSION,
            flags: CMD_SUPPLY_OVERRIDE | CMD_RETURN_OVERRIDE,
            sequence: k + 1,
            send_time_ns: 0,
            current_ma: current,
            load_n: env.load_n,
            supply_pa: env.supply_pa,
            return_pa: env.return_pa,
        };
        let o = e.tick1(Some(&cmd), false);
        pos = o.feedback.position_m;
        run.feedback.push(o.feedback);
        run.expected_supply.push(env.supply_pa);
    }
    run
}

fn detect(cfg: &HilConfig, settings: FdlSettings, run: &Run) -> Vec<Detection> {
    let mut d = Detector::new(&cfg.actuators[0].params, settings, cfg.tick_s());
    for (fb, ps) in run.feedback.iter().zip(&run.expected_supply) {
        d.set_expected_supply_pa(*ps);
        d.update(fb);
    }
    d.detections().to_vec()
}

fn load_schedule(cfg: &HilConfig, name: &str) -> FaultSchedule {
    FaultSchedule::load(
        Path::new(&format!("hil-config/faults/{name}.toml")),
        cfg.tick_s(),
    )
    .expect("schedule loads")
}

/// `schedule` with every event moved to start at `start_tick` (a scenario-appropriate copy).
fn starting_at(schedule: &FaultSchedule, start_tick: u64) -> FaultSchedule {
    let events = schedule
        .events()
        .iter()
        .map(|e| FaultEvent {
            start_tick,
            end_tick: e.end_tick.map(|t| t - e.start_tick + start_tick),
            ..*e
        })
        .collect();
    FaultSchedule::new(schedule.seed(), events).expect("valid")
}

fn load_scenario(cfg: &HilConfig, name: &str) -> Scenario {
    Scenario::load(Path::new(&format!("hil-config/scenarios/{name}.toml")), cfg)
        .expect("scenario loads")
}

fn kinds(d: &[Detection]) -> Vec<(DetectedFault, u64)> {
    d.iter().map(|d| (d.kind, d.tick)).collect()
}

// ---------------------------------------------------------------- healthy runs

#[test]
fn healthy_runs_of_every_scenario_are_never_flagged() {
    let cfg = cfg();
    let files = scenario_files();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        let sc = Scenario::load(f, &cfg).expect("scenario loads");
        for mode in MODES {
            let run = drive(&cfg, mode, &sc, &FaultSchedule::empty(), f64::INFINITY);
            assert!(run.feedback.iter().all(|fb| fb.fault_mask == 0));
            // the controller knows the supply it asked for (the pump speed): no detection
            let d = detect(&cfg, FdlSettings::default(), &run);
            assert!(
                d.is_empty(),
                "{} {}: healthy run flagged: {:?}",
                sc.name,
                mode.as_str(),
                kinds(&d)
            );
            // with only the nominal supply to compare against, a pump run-down is a supply
            // loss (it is one, seen from the actuator), but never a leak
            let mut det = Detector::new(
                &cfg.actuators[0].params,
                FdlSettings::default(),
                cfg.tick_s(),
            );
            for fb in &run.feedback {
                det.update(fb);
            }
            assert!(det.detection(DetectedFault::InternalLeakage).is_none());
            let supply_loss = det.detection(DetectedFault::SupplyLoss).is_some();
            assert_eq!(supply_loss, sc.name == "pump-speed", "{}", sc.name);
        }
    }
}

// ---------------------------------------------------------------- internal leakage

/// (scenario, leak onset tick (None: as in internal-leak.toml), most ticks from onset to
/// detection). Onsets moved where the file's 0.2 s finds the piston at rest (the leak is
/// invisible there: docs/recording.md "Example fault detector").
const LEAK_CASES: [(&str, Option<u64>, u64); 9] = [
    ("open-step", None, 25),
    ("load-step", None, 25),
    ("table", None, 25),
    ("ramp", None, 25),
    ("sine", None, 100),
    ("closed-step", Some(30), 100),
    ("demo-steps", Some(520), 100),
    ("pump-speed", Some(320), 100),
    ("rudder-step", Some(15), 100),
];

fn leak_run(cfg: &HilConfig, mode: PlantMode, name: &str, onset: Option<u64>) -> (Run, u64) {
    let file = load_schedule(cfg, "internal-leak");
    let schedule = match onset {
        Some(t) => starting_at(&file, t),
        None => file,
    };
    let start = schedule.events()[0].start_tick;
    let sc = load_scenario(cfg, name);
    (drive(cfg, mode, &sc, &schedule, 1.5), start)
}

#[test]
fn internal_leak_is_detected_shortly_after_onset_in_both_models() {
    let cfg = cfg();
    let leak_bit = FaultKind::Plant(PlantFault::InternalLeakage).bit();
    for (name, onset, max_latency) in LEAK_CASES {
        for mode in MODES {
            let (run, start) = leak_run(&cfg, mode, name, onset);
            let d = detect(&cfg, FdlSettings::default(), &run);
            let leak = d
                .iter()
                .find(|d| d.kind == DetectedFault::InternalLeakage)
                .unwrap_or_else(|| panic!("{name} {}: leak not detected: {d:?}", mode.as_str()));
            assert!(
                d.iter().all(|d| d.kind != DetectedFault::SupplyLoss),
                "{name}: {d:?}"
            );
            assert!(
                leak.onset_tick >= start && leak.tick <= start + max_latency,
                "{name} {}: leak from tick {start} detected at {} (onset {})",
                mode.as_str(),
                leak.tick,
                leak.onset_tick
            );
            assert_eq!(leak.tick - leak.onset_tick, 20, "persistence in ticks");
            assert!(leak.residual_pa.abs() > FdlSettings::default().residual_threshold_pa);
            // scored against the truth in the feedback
            let fb = &run.feedback[leak.tick as usize];
            assert_eq!(fb.tick, leak.tick);
            assert_ne!(fb.fault_mask & leak_bit, 0);
        }
    }
}

/// Prints the detection latency of every case (for docs/recording.md "Example fault detector"):
/// `cargo test --test fdl -- --ignored --nocapture latency_table`.
#[test]
#[ignore]
fn latency_table() {
    let cfg = cfg();
    println!("| scenario | leak onset tick | simplified: detected (latency, residual) | reference: detected (latency, residual) |");
    println!("|---|---|---|---|");
    let mut cases: Vec<(&str, Option<u64>)> = LEAK_CASES.iter().map(|(n, o, _)| (*n, *o)).collect();
    for (n, _, _) in LEAK_CASES.iter().filter(|c| c.1.is_some()) {
        cases.push((n, None));
    }
    cases.push(("chirp", None));
    for (name, onset) in cases {
        let mut cols = Vec::new();
        let mut start = 0;
        for mode in MODES {
            let (run, s) = leak_run(&cfg, mode, name, onset);
            start = s;
            let d = detect(&cfg, FdlSettings::default(), &run);
            cols.push(
                match d.iter().find(|d| d.kind == DetectedFault::InternalLeakage) {
                    Some(l) => format!(
                        "{} ({} ms, {:+.2} bar)",
                        l.tick,
                        l.tick - s,
                        l.residual_pa * 1e-5
                    ),
                    None => "not detected".into(),
                },
            );
        }
        println!("| {name} | {start} | {} | {} |", cols[0], cols[1]);
    }
}

// ---------------------------------------------------------------- supply loss

#[test]
fn supply_drop_is_a_supply_loss_not_a_leak() {
    let cfg = cfg();
    let s = FdlSettings::default();
    // the shipped file on the long scenario: 2 MPa over 0.5 s from 1 s, motion at 1.5 s
    let file = load_schedule(&cfg, "supply-drop");
    let ev = file.events()[0];
    // the threshold is crossed part-way up the ramp, then it must persist
    let crossing = ev.start_tick
        + (s.supply_drop_threshold_pa / ev.magnitude * ev.ramp_ticks as f64).floor() as u64;
    // and a fast copy during the open-loop extension
    let fast = FaultSchedule::new(
        0,
        vec![FaultEvent {
            ramp_ticks: 20,
            ..FaultEvent::new(FaultKind::Plant(PlantFault::SupplyDrop), 60, 2.0e6)
        }],
    )
    .expect("valid");
    for (name, schedule, first_violation) in [
        ("demo-steps", &file, crossing),
        ("open-step", &fast, 60 + 10),
        ("sine", &fast, 60 + 10),
    ] {
        for mode in MODES {
            let sc = load_scenario(&cfg, name);
            let run = drive(&cfg, mode, &sc, schedule, 2.5);
            let d = detect(&cfg, s, &run);
            assert_eq!(d.len(), 1, "{name} {}: {d:?}", mode.as_str());
            assert_eq!(d[0].kind, DetectedFault::SupplyLoss);
            let pers = (s.persistence_s / cfg.tick_s()).round() as u64;
            assert!(
                d[0].tick >= first_violation + pers && d[0].tick <= first_violation + pers + 2,
                "{name} {}: detected at {} (threshold crossed about {first_violation})",
                mode.as_str(),
                d[0].tick
            );
            assert!(d[0].residual_pa < -s.supply_drop_threshold_pa);
        }
    }
}

#[test]
fn the_residual_uses_the_measured_supply_so_a_supply_drop_does_not_move_it() {
    // Simplified model, extending against the lowered supply: the relation holds to rounding.
    let cfg = cfg();
    let sc = load_scenario(&cfg, "open-step");
    let drop = FaultSchedule::new(
        0,
        vec![FaultEvent::new(
            FaultKind::Plant(PlantFault::SupplyDrop),
            100,
            2.0e6,
        )],
    )
    .expect("valid");
    let run = drive(&cfg, PlantMode::Simplified, &sc, &drop, 1.0);
    let d = Detector::new(
        &cfg.actuators[0].params,
        FdlSettings::default(),
        cfg.tick_s(),
    );
    let mut judged = 0;
    for fb in &run.feedback[100..] {
        if let Some(j) = d.judge(fb) {
            assert!((fb.supply_pa - 5.0e6).abs() < 1.0);
            assert!(j.residual_pa.abs() < 1.0, "tick {}: {j:?}", fb.tick);
            judged += 1;
        }
    }
    assert!(judged > 100, "{judged}");
}

// ---------------------------------------------------------------- determinism, gaps

/// A small deterministic generator (64-bit LCG, high bits).
struct Lcg(u64);
impl Lcg {
    fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn feed<'a>(cfg: &HilConfig, samples: impl Iterator<Item = &'a Feedback>) -> Vec<Detection> {
    let mut d = Detector::new(
        &cfg.actuators[0].params,
        FdlSettings::default(),
        cfg.tick_s(),
    );
    for fb in samples {
        d.update(fb);
    }
    d.detections().to_vec()
}

#[test]
fn same_samples_same_detections_and_gaps_move_the_tick_by_at_most_the_gap() {
    let cfg = cfg();
    for (name, onset) in [
        ("open-step", None),
        ("sine", None),
        ("closed-step", Some(30)),
    ] {
        for mode in MODES {
            let (run, _) = leak_run(&cfg, mode, name, onset);
            let full = feed(&cfg, run.feedback.iter());
            assert_eq!(full.len(), 1, "{name}: {full:?}");
            assert_eq!(feed(&cfg, run.feedback.iter()), full, "deterministic");
            let tick = full[0].tick;
            for (seed, p_drop) in [(1u64, 0.05), (2, 0.2), (3, 0.5), (4, 0.8)] {
                let mut rng = Lcg(seed);
                let kept: Vec<&Feedback> = run
                    .feedback
                    .iter()
                    .filter(|_| rng.next_f64() >= p_drop)
                    .collect();
                // the longest run of consecutive ticks not seen
                let max_gap = kept
                    .windows(2)
                    .map(|w| w[1].tick - w[0].tick - 1)
                    .max()
                    .unwrap_or(0);
                let gapped = feed(&cfg, kept.iter().copied());
                let g = gapped
                    .iter()
                    .find(|d| d.kind == DetectedFault::InternalLeakage)
                    .unwrap_or_else(|| panic!("{name} drop {p_drop}: not detected"));
                // Persistence counts ticks, so gaps shift it by at most the gap. The settling
                // gate restarts on the operating point seen, so with heavy loss (half the
                // samples and more) in continuously varying motion it can settle in a later
                // window: bounded loosely there (docs/recording.md "Example fault detector"). The sine is
                // such motion throughout: with 20 % loss its simplified run settles 18 ticks
                // earlier than with every sample (measured since the ambient force on the rod,
                // issue 7 item 23, moved its operating points).
                let varying = name == "sine";
                let bound = if p_drop <= 0.05 || (p_drop <= 0.2 && !varying) {
                    max_gap
                } else {
                    60
                };
                assert!(
                    g.onset_tick >= full[0].onset_tick.saturating_sub(bound.max(max_gap))
                        && g.tick.abs_diff(tick) <= bound,
                    "{name} {} drop {p_drop}: {} vs {tick}, longest gap {max_gap}",
                    mode.as_str(),
                    g.tick
                );
            }
            // a burst of 15 lost ticks right after the onset: detected at the same tick
            let onset = full[0].onset_tick;
            let burst: Vec<&Feedback> = run
                .feedback
                .iter()
                .filter(|fb| !(onset + 1..onset + 16).contains(&fb.tick))
                .collect();
            assert_eq!(
                feed(&cfg, burst.into_iter()),
                full,
                "{name}: burst inside the run"
            );
            // repeated and stale samples are ignored
            let mut d = Detector::new(
                &cfg.actuators[0].params,
                FdlSettings::default(),
                cfg.tick_s(),
            );
            for fb in &run.feedback {
                d.update(fb);
                d.update(fb);
                d.update(&run.feedback[0]);
            }
            assert_eq!(d.detections(), &full[..]);
            assert_eq!(d.samples(), run.feedback.len() as u64);
        }
    }
}

// ---------------------------------------------------------------- no allocation per sample

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

#[test]
fn update_allocates_nothing() {
    let cfg = cfg();
    let (run, _) = leak_run(&cfg, PlantMode::Simplified, "open-step", None);
    let sc = load_scenario(&cfg, "pump-speed");
    let healthy = drive(
        &cfg,
        PlantMode::Simplified,
        &sc,
        &FaultSchedule::empty(),
        1.0,
    );
    let mut d = Detector::new(
        &cfg.actuators[0].params,
        FdlSettings::default(),
        cfg.tick_s(),
    );
    let (n, heap) = counting_alloc::count(|| {
        let mut n = 0;
        for fb in run.feedback.iter().chain(&healthy.feedback) {
            n += d.update(fb).is_some() as u32;
            let _ = d.detections().len();
        }
        n
    });
    assert_eq!(heap.events(), 0, "{heap:?}");
    assert!(n >= 1);

    // the plant's detectors (one per actuator) on the ABI-2 form of the same samples: each
    // finds what a detector of its own finds on its own entry, and nothing allocates
    let mut plant = ehas_hil::fdl::PlantFdl::new(
        [0usize, 1].map(|i| (i, ["leaky", "pump"][i], &cfg.actuators[0].params)),
        FdlSettings::default(),
        cfg.tick_s(),
    );
    let n = run.feedback.len().min(healthy.feedback.len());
    let frames: Vec<_> = run.feedback[..n]
        .iter()
        .zip(&healthy.feedback[..n])
        .map(|(a, b)| {
            let (h, ea) = a.to_frame();
            let (_, eb) = b.to_frame();
            (h, [ea, eb])
        })
        .collect();
    let alone = |fbs: &[ehas_hil::wire::v1::Feedback]| {
        let mut d = Detector::new(
            &cfg.actuators[0].params,
            FdlSettings::default(),
            cfg.tick_s(),
        );
        fbs.iter()
            .filter_map(|fb| d.update(fb).map(|x| (x.kind, x.tick)))
            .collect::<Vec<_>>()
    };
    let expected = [alone(&run.feedback[..n]), alone(&healthy.feedback[..n])];
    assert!(!expected[0].is_empty(), "the leak is found");
    let mut found: [[(ehas_hil::fdl::DetectedFault, u64); 2]; 2] =
        [[(ehas_hil::fdl::DetectedFault::SupplyLoss, 0); 2]; 2];
    let mut count = [0usize; 2];
    let (_, heap) = counting_alloc::count(|| {
        for (h, e) in &frames {
            plant.update(h, e, |i, _, d| {
                if count[i] < 2 {
                    found[i][count[i]] = (d.kind, d.tick);
                }
                count[i] += 1;
            });
        }
    });
    assert_eq!(heap.events(), 0, "{heap:?}");
    for i in 0..2 {
        assert_eq!(&found[i][..count[i]], &expected[i][..], "actuator {i}");
    }
}

// ---------------------------------------------------------------- live, over iceoryx2

const FDL: &str = env!("CARGO_BIN_EXE_ehas-hil-fdl");

#[test]
fn the_fdl_client_flags_a_live_leak_and_reports_json() {
    let rig = common::TestRig::new("fdl");
    let out = rig.dir.join("fdl.json");
    let mut fdl = {
        let mut c = std::process::Command::new(FDL);
        for s in rig.sets() {
            c.arg("--set").arg(s);
        }
        c.arg("--out")
            .arg(&out)
            .args(["--idle-exit-s", "1.0", "--connect-timeout-s", "20"])
            .stdin(std::process::Stdio::null())
            .stdout(std::fs::File::create(rig.dir.join("fdl.stdout")).expect("file"))
            .stderr(std::fs::File::create(rig.dir.join("fdl.stderr")).expect("file"));
        common::Proc {
            child: Some(c.spawn().expect("spawn fdl")),
            stdout: rig.dir.join("fdl.stdout"),
            stderr: rig.dir.join("fdl.stderr"),
        }
    };
    let mut plant = rig.spawn_plant(
        "plant",
        &[],
        &[
            "--duration",
            "2s",
            "--faults",
            "hil-config/faults/internal-leak.toml",
        ],
    );
    // the controller steps 25 -> 40 mm 0.5 s after it connects: motion with the leak active
    let mut ctl = rig.spawn_controller(
        "ctl",
        &[
            "--scenario",
            "hil-config/scenarios/demo-steps.toml",
            "--duration-s",
            "3",
        ],
    );
    assert_eq!(
        plant.wait(Duration::from_secs(30)),
        Some(0),
        "{}",
        plant.stderr_text()
    );
    let _ = ctl.wait(Duration::from_secs(30));
    assert_eq!(
        fdl.wait(Duration::from_secs(30)),
        Some(0),
        "{}",
        fdl.stderr_text()
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("fdl.json")).expect("json");
    let dets = report["detections"].as_array().expect("detections");
    assert_eq!(dets.len(), 1, "{report}");
    assert_eq!(dets[0]["kind"], "internal_leakage", "{report}");
    assert_eq!(dets[0]["active_faults"][0], "internal_leakage", "{report}");
    let tick = dets[0]["tick"].as_u64().expect("tick");
    assert_eq!(dets[0]["onset_tick"].as_u64(), Some(tick - 20));
    assert!(tick >= 200, "{report}");
    assert!(report["samples"].as_u64().unwrap_or(0) > 1000, "{report}");
    assert!(fdl.stdout_text().contains("internal_leakage"));
    // the closing line gives the tick range as numbers (it printed `Some(0)..Some(n)`)
    let (first, last) = (&report["first_tick"], &report["last_tick"]);
    assert!(
        fdl.stderr_text()
            .contains(&format!("samples, ticks {first}..={last}, ")),
        "{}",
        fdl.stderr_text()
    );
    eprintln!(
        "live: detected at tick {tick}; {} samples, {} gaps",
        report["samples"], report["gaps"]
    );
}

#[test]
fn a_healthy_plant_held_at_the_pressure_floor_is_not_a_leak() {
    // an aiding load beyond what the head chamber can hold (gt-fuel: -3000 N, issue 7 item 24)
    // puts that chamber at the pressure floor; the pressure relation the detector checks does
    // not hold there, so such samples (FB_CAVITATION) are not judged: no false leak
    let cfg = cfg();
    for mode in MODES {
        let mut e = Engine::new(&cfg, mode);
        let mut d = Detector::new(
            &cfg.actuators[0].params,
            FdlSettings::default(),
            cfg.tick_s(),
        );
        let mut cavitating = 0;
        for k in 0..150u64 {
            let cmd = Command {
                version: ABI_VERSION,
                flags: 0,
                sequence: k + 1,
                send_time_ns: 0,
                current_ma: 5.0,
                load_n: -3000.0,
                supply_pa: 0.0,
                return_pa: 0.0,
            };
            let fb = e.tick1(Some(&cmd), false).feedback;
            cavitating += (fb.status & ehas_hil::wire::FB_CAVITATION != 0) as u32;
            d.update(&fb);
        }
        assert!(cavitating > 100, "{mode:?}: {cavitating} cavitating ticks");
        assert!(d.detections().is_empty(), "{mode:?}: {:?}", d.detections());
    }
}
