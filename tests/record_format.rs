//! Recording format 3 (three actuators, the feedback of two recorded, unless said otherwise):
//! round trips (NaN bit patterns included), the header and its hashes, truncation at every
//! byte, single-byte corruption, wrong magic and version, a fuzz loop over the reader, a disk
//! filling mid-run, /dev/full, per-actuator summary and CSV, and the size of a 1 kHz minute at
//! 1, 8 and 64 actuators.

use std::io::{self, Cursor, Write};
use std::path::Path;
use std::sync::{Arc, Mutex};

use ehas_hil::config::{parse_toml, HilConfig};
use ehas_hil::record::{
    csv_header, encoding, export_csv, summary_text, summary_text_for, RecordError,
    RecordedActuator, Recorder, Recording, RecordingHeader, TickFrame, FRAME_PREFIX_BYTES,
    HEADER_PREFIX_BYTES,
};
use ehas_hil::telemetry::tick::{
    ActuatorTick, AppliedInputs, MissCause, PlantTick, RxKind, TickRecord,
};
use ehas_hil::wire::frame::{CommandEntry, CommandHeader, FeedbackEntry, FeedbackHeader};
use ehas_hil::wire::{FB_FAULT_ACTIVE, FB_STALE_COMMAND};

/// splitmix64: small, deterministic.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    /// Any f64 bit pattern now and then (NaNs with payloads, infinities, subnormals, -0).
    fn f64(&mut self) -> f64 {
        match self.below(8) {
            0 => f64::from_bits(self.next()),
            1 => f64::from_bits(0x7FF0_0000_0000_0000 | (self.next() & 0x000F_FFFF_FFFF_FFFF) | 1),
            2 => -0.0,
            _ => (self.next() as i64) as f64 * 1e-12,
        }
    }
}

/// One actuator's part with every field varied (the feedback zero when not recorded: what the
/// reader gives back for it).
fn synth_actuator(rng: &mut Rng, i: u64, k: usize, recorded: bool) -> ActuatorTick {
    let feedback = FeedbackEntry {
        status: rng.next() as u32,
        reserved: rng.next() as u32,
        position_m: rng.f64(),
        velocity_m_s: rng.f64(),
        p_head_pa: rng.f64(),
        p_rod_pa: rng.f64(),
        supply_pa: rng.f64(),
        return_pa: rng.f64(),
        lagged_current_ma: rng.f64(),
        current_applied_ma: rng.f64(),
        load_n: rng.f64(),
        fault_mask: rng.next(),
        commands_rejected: rng.next(),
        valve_opening_1: rng.f64(),
        valve_opening_2: rng.f64(),
        rod_position_m: rng.f64(),
        reserved2: rng.next(),
    };
    ActuatorTick {
        rx: [RxKind::None, RxKind::Applied, RxKind::Rejected][rng.below(3) as usize],
        command: CommandEntry {
            flags: rng.next() as u32,
            valve_bits: rng.next() as u32,
            current_ma: f64::from_bits(0x7FF8_0000_0000_0000 | (i + 1 + k as u64)), // NaN
            load_n: rng.f64(),
            supply_pa: f64::from_bits(0xFFF0_0000_0000_0001 + i), // signalling NaNs, negative
            return_pa: rng.f64(),
            pwm_duty: rng.f64(),
            pwm_hz: rng.f64(),
            pwm_direction: rng.next() as i32,
            reserved: rng.next() as u32,
            lever_input_m: rng.f64(),
            pwm_phase: rng.f64(),
        },
        applied: AppliedInputs {
            current_ma: rng.f64(),
            load_n: rng.f64(),
            supply_pa: rng.f64(),
            return_pa: rng.f64(),
        },
        feedback: if recorded {
            feedback
        } else {
            FeedbackEntry::default()
        },
    }
}

/// A tick frame of `h`'s actuators with every field varied.
fn synth(rng: &mut Rng, i: u64, h: &RecordingHeader) -> TickFrame {
    let deadline = 1_000_000_000 + i * 1_000_000;
    let plant = PlantTick {
        deadline_ns: deadline,
        wake_ns: deadline + rng.below(200_000),
        end_ns: deadline + 200_000 + rng.below(100_000),
        receive_ns: rng.next() as u32,
        step_ns: rng.next() as u32,
        publish_ns: rng.next() as u32,
        missed_before: rng.below(4) as u32,
        miss_cause: [
            MissCause::None,
            MissCause::LateWakeup,
            MissCause::ComputeOverrun,
        ][rng.below(3) as usize],
        rx: [RxKind::None, RxKind::Applied, RxKind::Rejected][rng.below(3) as usize],
        published: rng.below(2) == 1,
        commands_drained: rng.next() as u32,
        cpu_ns: rng.next() as u32,
        fault_swap: rng.below(2) == 1,
        command: CommandHeader {
            version: rng.next() as u32,
            count: rng.next() as u32,
            sequence: rng.next(),
            send_time_ns: rng.next(),
            reserved: rng.next(),
        },
        feedback: FeedbackHeader {
            version: rng.next() as u32,
            status: rng.next() as u32,
            tick: i,
            sim_time_ns: (i + 1) * 1_000_000,
            publish_time_ns: rng.next(),
            command_sequence: rng.next(),
            command_send_time_ns: rng.next(),
            deadline_misses: rng.next(),
            count: rng.next() as u32,
            reserved: rng.next() as u32,
        },
    };
    let actuators = h
        .actuators
        .iter()
        .enumerate()
        .map(|(k, a)| synth_actuator(rng, i, k, a.feedback_recorded))
        .collect();
    TickFrame { plant, actuators }
}

fn records(n: u64, seed: u64) -> Vec<TickFrame> {
    records_for(n, seed, &small_header())
}

fn records_for(n: u64, seed: u64, h: &RecordingHeader) -> Vec<TickFrame> {
    let mut rng = Rng(seed);
    (0..n).map(|i| synth(&mut rng, i, h)).collect()
}

/// Bit-exact comparison (PartialEq fails on NaN): the encodings must be the same bytes.
fn same_bits(a: &TickFrame, b: &TickFrame) -> bool {
    let enc = |f: &TickFrame| {
        let mut v = bincode::encode_to_vec(f.plant, encoding()).unwrap();
        for x in &f.actuators {
            v.extend(bincode::encode_to_vec(x, encoding()).unwrap());
        }
        v
    };
    enc(a) == enc(b)
}

fn actuator(name: &str, recorded: bool) -> RecordedActuator {
    RecordedActuator {
        name: name.into(),
        valve_kind: 1,
        hydraulics_kind: 1,
        mechanics_kind: 1,
        mode: 1,
        feedback_recorded: recorded,
    }
}

/// Three actuators, the feedback of `fmv` and `rudder` recorded.
fn small_header() -> RecordingHeader {
    RecordingHeader::new(
        "simplified",
        1_000_000,
        "name = \"t\"\n".into(),
        String::new(),
        "test".into(),
        vec![
            actuator("fmv", true),
            actuator("vsv", false),
            actuator("rudder", true),
        ],
    )
}

/// One gt-fuel actuator, its feedback recorded.
fn gt_fuel_header(
    mode: &str,
    config_toml: String,
    faults: String,
    notes: String,
) -> RecordingHeader {
    RecordingHeader::new(
        mode,
        1_000_000,
        config_toml,
        faults,
        notes,
        vec![actuator("gt-fuel", true)],
    )
}

/// Bytes of a tick frame of [`small_header`]: 8 + 4 + 154 + 3 x 116 + 2 x 128.
const TICK_FRAME_BYTES: usize = 770;

/// A writer into shared memory that fails with ENOSPC once `limit` bytes are in (accepting
/// the part of a write that still fits, as a filling disk does).
#[derive(Clone)]
struct Disk {
    data: Arc<Mutex<Vec<u8>>>,
    limit: usize,
}

impl Disk {
    fn new(limit: usize) -> Disk {
        Disk {
            data: Arc::new(Mutex::new(Vec::new())),
            limit,
        }
    }
    fn bytes(&self) -> Vec<u8> {
        self.data.lock().unwrap().clone()
    }
}

impl Write for Disk {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut d = self.data.lock().unwrap();
        let room = self.limit.saturating_sub(d.len());
        if room == 0 {
            return Err(io::Error::from_raw_os_error(libc::ENOSPC));
        }
        let n = room.min(buf.len());
        d.extend_from_slice(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

fn write_file(header: &RecordingHeader, recs: &[TickFrame]) -> Vec<u8> {
    let disk = Disk::new(usize::MAX);
    let mut w = Recorder::from_writer(Box::new(disk.clone()), header).unwrap();
    for r in recs {
        w.write(&r.plant, &r.actuators);
    }
    w.dropped_upstream(7);
    let stats = w.finish().unwrap();
    assert_eq!(stats.frames_written, recs.len() as u64);
    assert!(stats.trailer_written);
    let bytes = disk.bytes();
    assert_eq!(stats.bytes, bytes.len() as u64);
    bytes
}

fn open_bytes(bytes: &[u8]) -> Result<Recording, RecordError> {
    Recording::from_reader(Box::new(Cursor::new(bytes.to_vec())))
}

fn header_len(bytes: &[u8]) -> usize {
    HEADER_PREFIX_BYTES + u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize
}

#[test]
fn frames_round_trip_bit_exact() {
    assert_eq!(small_header().tick_frame_bytes(), TICK_FRAME_BYTES);
    let recs = records(500, 1);
    let bytes = write_file(&small_header(), &recs);
    let mut rec = open_bytes(&bytes).unwrap();
    assert_eq!(rec.format_version(), 3);
    assert_eq!(rec.header().actuators, small_header().actuators);
    assert_eq!(
        rec.header().model_version,
        ehas_hil::model::version::MODEL_VERSION
    );
    let back = rec.read_all().unwrap();
    assert_eq!(back.len(), recs.len());
    for (i, (a, b)) in recs.iter().zip(&back).enumerate() {
        assert!(same_bits(a, b), "frame {i} differs");
        assert_eq!(b.actuators.len(), 3);
        for (x, y) in a.actuators.iter().zip(&b.actuators) {
            assert_eq!(
                x.command.current_ma.to_bits(),
                y.command.current_ma.to_bits()
            );
            assert_eq!(x.command.supply_pa.to_bits(), y.command.supply_pa.to_bits());
            assert!(y.command.current_ma.is_nan());
        }
        assert_eq!(
            b.actuators[1].feedback,
            FeedbackEntry::default(),
            "vsv: not recorded"
        );
    }
    let st = rec.status();
    assert!(!st.truncated && st.corrupt.is_none() && st.bytes_ignored == 0);
    assert_eq!(st.trailer.unwrap().frames, 500);
    assert_eq!(st.trailer.unwrap().dropped_upstream, 7);
    assert_eq!(st.bytes_read, bytes.len() as u64);
    // constant-size frames: header + n frames + trailer
    let trailer = bytes.len() - header_len(&bytes) - 500 * TICK_FRAME_BYTES;
    assert_eq!(trailer, FRAME_PREFIX_BYTES + 4 + 24);
}

#[test]
fn header_round_trip_with_the_resolved_config() {
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).unwrap();
    let toml = cfg.to_toml();
    let faults = "[[event]]\nkind = \"internal_leak\"\n".to_string();
    let h = gt_fuel_header("shadow", toml.clone(), faults, "notes: ü".into());
    let bytes = write_file(&h, &records_for(3, 2, &h));
    let mut rec = open_bytes(&bytes).unwrap();
    assert_eq!(rec.header(), &h);
    assert!(rec.header().config_hash_ok() && rec.header().faults_hash_ok());
    assert_eq!(
        rec.header().config_hash,
        ehas_hil::record::fnv1a64(toml.as_bytes())
    );
    // the embedded configuration loads again and resolves to the same text
    let again = rec.header().config().unwrap();
    assert_eq!(again.to_toml(), toml);
    parse_toml("x", &rec.header().config_toml).unwrap();
    let s = rec.summary();
    assert!(s.config_hash_ok && s.has_fault_schedule && s.ticks == 3);

    // a header whose stored hash does not match its text is reported, not trusted
    let mut bad = h.clone();
    bad.config_hash ^= 1;
    let bytes = write_file(&bad, &[]);
    let mut rec = open_bytes(&bytes).unwrap();
    assert!(!rec.header().config_hash_ok());
    let s = rec.summary();
    assert!(!s.config_hash_ok);
    assert!(summary_text(&s).contains("MISMATCH"));
}

#[test]
fn truncation_at_every_byte() {
    let recs = records(5, 3);
    let bytes = write_file(&small_header(), &recs);
    let hl = header_len(&bytes);
    for cut in 0..bytes.len() {
        let res = open_bytes(&bytes[..cut]);
        if cut < hl {
            match res {
                Err(RecordError::TruncatedHeader { len, .. }) => assert_eq!(len, cut as u64),
                other => panic!("cut {cut}: expected a truncated-header error, got {other:?}"),
            }
            continue;
        }
        let mut rec = res.unwrap_or_else(|e| panic!("cut {cut}: {e}"));
        let back = rec.read_all().unwrap_or_else(|e| panic!("cut {cut}: {e}"));
        let complete = ((cut - hl) / TICK_FRAME_BYTES).min(5);
        assert_eq!(back.len(), complete, "cut {cut}");
        for (a, b) in recs.iter().zip(&back) {
            assert!(same_bits(a, b));
        }
        let st = rec.status();
        let boundary = hl + complete * TICK_FRAME_BYTES;
        assert_eq!(st.truncated, cut != boundary, "cut {cut}");
        assert_eq!(st.bytes_ignored, (cut - boundary) as u64, "cut {cut}");
        assert!(st.trailer.is_none());
        assert!(st.corrupt.is_none());
    }
}

#[test]
fn a_flipped_byte_in_a_frame_is_caught_at_that_frame() {
    let recs = records(5, 4);
    let bytes = write_file(&small_header(), &recs);
    let hl = header_len(&bytes);
    for k in 0..5 {
        let start = hl + k * TICK_FRAME_BYTES;
        for pos in start..start + TICK_FRAME_BYTES {
            let mut b = bytes.clone();
            b[pos] ^= 0x40;
            let mut rec = open_bytes(&b).unwrap();
            let mut good = 0;
            let mut err = None;
            for r in rec.frames() {
                match r {
                    Ok(r) => {
                        assert!(same_bits(&r, &recs[good]));
                        good += 1;
                    }
                    Err(e) => err = Some(e),
                }
            }
            assert_eq!(good, k, "flip at {pos}");
            let st = rec.status();
            if pos >= start + FRAME_PREFIX_BYTES {
                // payload or stored crc: a checksum error at frame k, offset of frame k
                let e = err.expect("an error");
                let msg = e.to_string();
                assert!(
                    msg.starts_with(&format!("corrupt frame {k} at byte offset {start}:")),
                    "{msg}"
                );
                assert!(msg.contains("checksum mismatch"), "{msg}");
                assert_eq!(st.bytes_ignored as usize, b.len() - start);
            } else if pos < start + 4 {
                // the length field: too short or too long is corruption at frame k, never a
                // cut (a length running past the end is not a legal one: issue 7 item 12)
                let msg = err.expect("an error").to_string();
                assert!(
                    msg.starts_with(&format!("corrupt frame {k} at byte offset {start}:")),
                    "flip at {pos}: {msg}"
                );
                assert!(!st.truncated, "flip at {pos}");
            } else {
                // the crc field
                assert!(err.unwrap().to_string().contains("checksum mismatch"));
            }
        }
    }
}

/// Issue 7 item 12: every single-bit flip in the length field of the last frames (the last
/// tick frames and the trailer) reads as corruption naming that frame, never as a harmless cut.
#[test]
fn a_flipped_length_bit_near_the_end_is_corruption_naming_the_frame() {
    let recs = records(5, 11);
    let bytes = write_file(&small_header(), &recs);
    let hl = header_len(&bytes);
    // frames 3 and 4 (ticks), 5 (the trailer)
    for k in 3..=5usize {
        let start = hl + k * TICK_FRAME_BYTES;
        for bit in 0..32 {
            let mut b = bytes.clone();
            b[start + bit / 8] ^= 1 << (bit % 8);
            let mut rec = open_bytes(&b).unwrap();
            let good = rec.frames().filter(|r| r.is_ok()).count();
            let st = rec.status();
            assert_eq!(good, k.min(5), "bit {bit} of frame {k}");
            assert!(!st.truncated, "bit {bit} of frame {k}: read as a cut");
            let c = st
                .corrupt
                .as_ref()
                .unwrap_or_else(|| panic!("bit {bit} of frame {k}: no corruption reported"));
            assert_eq!((c.index, c.offset), (k as u64, start as u64), "{c:?}");
            assert_eq!(st.bytes_ignored as usize, b.len() - start);
        }
    }
    // a real cut inside the last tick frame or inside the trailer is still a cut
    for cut in [hl + 4 * TICK_FRAME_BYTES + 100, bytes.len() - 3] {
        let mut rec = open_bytes(&bytes[..cut]).unwrap();
        rec.read_all().unwrap();
        assert!(rec.status().truncated && rec.status().corrupt.is_none());
    }
}

/// Issue 7 item 14: a FIFO (and any other non-regular file) is refused at once with a
/// one-line error instead of blocking until someone writes to it.
#[test]
fn non_regular_inputs_are_refused() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-hil-fifo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("rec.fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    // a writer offering a valid recording: a reader that accepts FIFOs opens and reads it
    let valid = write_file(&small_header(), &records(2, 12));
    let writer = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            if let Ok(mut f) = std::fs::OpenOptions::new().write(true).open(&fifo) {
                let _ = f.write_all(&valid);
            }
        })
    };
    let e = Recording::open(&fifo).unwrap_err();
    assert!(
        matches!(e, RecordError::NotRegular { kind: "a FIFO", .. }),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("rec.fifo is a FIFO, not a regular file"),
        "{msg}"
    );
    assert!(!msg.contains('\n'));
    // release the writer thread (it waits for a reader)
    {
        use std::os::unix::fs::OpenOptionsExt;
        let _r = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&fifo)
            .unwrap();
        writer.join().unwrap();
    }
    let e = Recording::open(&dir).unwrap_err();
    assert!(e.to_string().contains("is a directory"), "{e}");
    let e = Recording::open(Path::new("/dev/null")).unwrap_err();
    assert!(e.to_string().contains("is a character device"), "{e}");
    // a symbolic link to a regular file is fine
    let file = dir.join("rec.ehr");
    std::fs::write(&file, write_file(&small_header(), &records(2, 12))).unwrap();
    let link = dir.join("link.ehr");
    std::os::unix::fs::symlink(&file, &link).unwrap();
    assert_eq!(Recording::open(&link).unwrap().read_all().unwrap().len(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 7 item 15: fault changes listed (text and JSON), ticks repeated or going back
/// reported, control characters in the header escaped.
#[test]
fn inspect_lists_fault_changes_order_problems_and_escapes_the_header() {
    let leak = std::fs::read_to_string("hil-config/faults/internal-leak.toml").unwrap();
    let mut h = small_header();
    h.notes = "run \u{1b}[2J\u{1b}]0;pwned\u{7} by\nsomeone".into();
    h.plant_mode = "simplified\r".into();
    let disk = Disk::new(usize::MAX);
    let mut w = Recorder::from_writer(Box::new(disk.clone()), &h).unwrap();
    let mut rng = Rng(13);
    // ticks 0 1 2 | change at 3 | 3 4 4 2 5 | cleared at 6 | 6
    for (i, t) in [0u64, 1, 2, 3, 4, 4, 2, 5, 6].into_iter().enumerate() {
        if t == 3 && i == 3 {
            w.write_fault_change(3, &leak);
        }
        if t == 6 {
            w.write_fault_change(6, "");
        }
        let mut r = synth(&mut rng, i as u64, &h);
        r.plant.feedback.tick = t;
        w.write_frame(&r);
    }
    w.write_fault_change(40, &leak); // after the last tick frame (its record was lost)
    w.finish().unwrap();
    let mut rec = open_bytes(&disk.bytes()).unwrap();
    let s = rec.summary();
    assert_eq!(s.ticks, 9);
    assert_eq!((s.ticks_duplicated, s.ticks_backwards), (1, 1));
    let first = s.first_out_of_order.clone().expect("out of order");
    assert_eq!((first.frame, first.tick, first.after_tick), (5, 4, 4));
    let at: Vec<u64> = s.fault_changes.iter().map(|c| c.at_tick).collect();
    assert_eq!(at, [3, 6, 40]);
    assert!(!s.fault_changes[0].cleared && s.fault_changes[0].events == 1);
    assert!(
        s.fault_changes[0].what[0].starts_with("internal_leakage from tick 200"),
        "{:?}",
        s.fault_changes[0]
    );
    assert!(s.fault_changes[1].cleared);
    let text = summary_text(&s);
    assert!(
        text.contains("fault change   at tick 3: 1 event: internal_leakage from tick 200"),
        "{text}"
    );
    assert!(
        text.contains("fault change   at tick 6: every fault cleared"),
        "{text}"
    );
    assert!(
        text.contains(
            "OUT OF ORDER: 1 duplicated, 1 backwards (first: frame 5 has tick 4 after tick 4)"
        ),
        "{text}"
    );
    assert!(
        !text.chars().any(|c| c.is_control() && c != '\n'),
        "control characters reach the terminal: {text:?}"
    );
    assert!(
        text.contains("notes          run \\u{1b}[2J\\u{1b}]0;pwned\\u{7} by\\nsomeone\n"),
        "{text}"
    );
    assert!(text.contains("plant mode simplified\\r,"), "{text}");
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["fault_changes"][0]["at_tick"], 3);
    assert_eq!(json["fault_changes"][1]["cleared"], true);
    assert_eq!(json["ticks_backwards"], 1);
    assert_eq!(json["notes"], h.notes.as_str());
}

#[test]
fn a_flipped_byte_in_the_header_is_an_error() {
    let bytes = write_file(&small_header(), &records(2, 5));
    for pos in 0..header_len(&bytes) {
        let mut b = bytes.clone();
        b[pos] ^= 0x01;
        assert!(open_bytes(&b).is_err(), "flip at {pos} accepted");
    }
}

#[test]
fn wrong_magic_and_version_are_clear_errors() {
    let bytes = write_file(&small_header(), &records(1, 6));
    let mut b = bytes.clone();
    b[..8].copy_from_slice(b"PK\x03\x04abcd");
    let e = open_bytes(&b).unwrap_err();
    assert!(matches!(e, RecordError::BadMagic { .. }));
    let msg = e.to_string();
    assert!(msg.starts_with("not an ehas-hil recording"), "{msg}");
    assert!(!msg.contains('\n'));

    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&4u32.to_le_bytes());
    let e = open_bytes(&b).unwrap_err();
    assert!(matches!(
        e,
        RecordError::UnsupportedVersion {
            found: 4,
            supported: 3
        }
    ));
    let msg = e.to_string();
    assert!(
        msg.contains("unsupported recording format version 4"),
        "{msg}"
    );
    assert!(msg.contains("reads versions 1 to 3"), "{msg}");
    // a format-3 file whose version field says 2: the header block is of the same type, but
    // format 3's header checksum covers the version, so the header is refused
    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&2u32.to_le_bytes());
    let e = open_bytes(&b).unwrap_err();
    assert!(matches!(e, RecordError::CorruptHeader { .. }), "{e}");
    assert!(e.to_string().contains("checksum mismatch"), "{e}");
    // with a format-2 checksum it opens, and its first tick frame is refused, not misread
    // (ABI 2's shorter entries)
    let len = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let crc = ehas_hil::record::crc32(&b[HEADER_PREFIX_BYTES..HEADER_PREFIX_BYTES + len]);
    b[16..20].copy_from_slice(&crc.to_le_bytes());
    let mut rec = open_bytes(&b).expect("the header of formats 2 and 3 is one type");
    let e = rec.next_tick().expect("a frame").unwrap_err();
    assert!(
        e.to_string().contains("a tick frame of 762 payload bytes")
            && e.to_string().contains("this recording's are 650"),
        "{e}"
    );
    // a format-3 file whose version field says 1 is a header that does not decode as one
    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&1u32.to_le_bytes());
    assert!(matches!(
        open_bytes(&b).unwrap_err(),
        RecordError::CorruptHeader { .. }
    ));

    let e = open_bytes(b"").unwrap_err();
    assert!(e.to_string().contains("truncated recording"), "{e}");
    let e = open_bytes(b"# a toml file\n").unwrap_err();
    assert!(matches!(e, RecordError::BadMagic { .. }));

    let e = Recording::open(Path::new("/nonexistent/x.ehasrec")).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/x.ehasrec"), "{e}");
}

/// Reads everything a reader can be asked for; must not panic.
fn exercise(bytes: &[u8]) -> usize {
    let Ok(mut rec) = open_bytes(bytes) else {
        return 0;
    };
    let mut n = 0;
    for r in rec.frames() {
        if r.is_err() {
            break;
        }
        n += 1;
    }
    let _ = summary_text(&rec.summary());
    let mut again = open_bytes(bytes).unwrap();
    let _ = export_csv(&mut again, &mut io::sink(), None);
    n
}

#[test]
fn fuzz_the_reader() {
    let valid = write_file(&small_header(), &records(4, 7));
    let hl = header_len(&valid);
    let mut rng = Rng(0xF022);
    let mut opened = 0;
    for case in 0..20_000u32 {
        let bytes: Vec<u8> = match case % 4 {
            // random bytes, with a valid magic and version half the time
            0 => {
                let n = rng.below(600) as usize;
                let mut b: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                if rng.below(2) == 0 && n >= 12 {
                    b[..12].copy_from_slice(&valid[..12]);
                }
                b
            }
            // a valid header followed by random frames (random lengths, some with valid crcs)
            1 => {
                let mut b = valid[..hl].to_vec();
                for _ in 0..rng.below(4) {
                    let len = match rng.below(3) {
                        0 => rng.next() as u32,
                        1 => rng.below(400) as u32,
                        _ => (TICK_FRAME_BYTES - FRAME_PREFIX_BYTES) as u32,
                    };
                    let body: Vec<u8> = (0..len.min(400)).map(|_| rng.next() as u8).collect();
                    b.extend_from_slice(&len.to_le_bytes());
                    b.extend_from_slice(&ehas_hil::record::crc32(&body).to_le_bytes());
                    b.extend_from_slice(&body);
                }
                b
            }
            // mutations of a valid file
            _ => {
                let mut b = valid.clone();
                for _ in 0..1 + rng.below(6) {
                    let at = rng.below(b.len() as u64 + 1) as usize;
                    match rng.below(4) {
                        0 if at < b.len() => b[at] = rng.next() as u8,
                        1 if at < b.len() => {
                            b.remove(at);
                        }
                        2 => b.insert(at, rng.next() as u8),
                        _ => b.truncate(at),
                    }
                }
                b
            }
        };
        if exercise(&bytes) > 0 {
            opened += 1;
        }
    }
    assert!(
        opened > 1000,
        "the fuzz loop should also reach the frames ({opened})"
    );
}

#[test]
fn disk_full_mid_run_keeps_the_good_frames() {
    let recs = records(1000, 8);
    let header = small_header();
    // fill the disk in the middle of frame ~700 (the buffer is flushed every ~220 frames)
    let hl = {
        let probe = write_file(&header, &[]);
        header_len(&probe)
    };
    let limit = hl + 700 * TICK_FRAME_BYTES + 123;
    let disk = Disk::new(limit);
    let mut w = Recorder::from_writer(Box::new(disk.clone()), &header).unwrap();
    for r in &recs {
        w.write_frame(r);
    }
    assert!(w.error().unwrap().contains("No space left on device"));
    w.dropped_upstream(3);
    let dropped_before_finish = w.dropped();
    assert!(dropped_before_finish > 0);
    let e = w.finish().unwrap_err();
    let RecordError::WriteFailed { reason, stats } = &e else {
        panic!("{e}")
    };
    assert!(reason.contains("No space left on device"), "{reason}");
    assert!(
        e.to_string().contains("700 frames written, 300 dropped"),
        "{e}"
    );
    assert_eq!(stats.frames_written, 700);
    assert_eq!(stats.frames_dropped, 300);
    assert_eq!(stats.bytes, limit as u64);
    assert!(!stats.trailer_written);

    let bytes = disk.bytes();
    assert_eq!(bytes.len(), limit);
    let mut rec = open_bytes(&bytes).unwrap();
    let back = rec.read_all().unwrap();
    assert_eq!(back.len(), 700);
    for (a, b) in recs.iter().zip(&back) {
        assert!(same_bits(a, b));
    }
    assert!(rec.status().truncated);
    assert_eq!(rec.status().bytes_ignored, 123);
    let s = open_bytes(&bytes).unwrap().summary();
    assert!(s.truncated && s.ticks == 700 && s.frames_dropped_upstream.is_none());
}

#[test]
fn dev_full_fails_at_create() {
    if !Path::new("/dev/full").exists() {
        return;
    }
    let e = Recorder::create(Path::new("/dev/full"), &small_header()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("/dev/full") && msg.contains("No space left"),
        "{msg}"
    );
}

#[test]
fn file_round_trip_summary_and_csv() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("record_format_summary.ehasrec");
    let mut recs = Vec::new();
    for i in 0..2000u64 {
        let mut r = TickRecord::default();
        r.deadline_ns = 5_000_000_000 + i * 1_000_000;
        r.wake_ns = r.deadline_ns + 20_000;
        r.end_ns = r.wake_ns + 50_000;
        r.published = i % 10 != 3;
        r.feedback.tick = if i < 1000 { i } else { i + 5 }; // 5 ticks lost
        r.feedback.sim_time_ns = (r.feedback.tick + 1) * 1_000_000;
        if i % 100 == 0 {
            r.missed_before = 2;
            r.miss_cause = MissCause::LateWakeup;
        }
        if i == 1550 {
            r.missed_before = 1;
            r.miss_cause = MissCause::ComputeOverrun;
        }
        r.rx = match i % 4 {
            0 => RxKind::Applied,
            1 if i < 40 => RxKind::Rejected,
            _ => RxKind::None,
        };
        if i < 25 {
            r.feedback.status |= FB_STALE_COMMAND;
        }
        if (1200..1300).contains(&i) {
            r.feedback.fault_mask = 1 << 3 | if i > 1250 { 1 << 9 } else { 0 };
            r.feedback.status |= FB_FAULT_ACTIVE;
        }
        r.command_rx.current_ma = f64::NAN;
        r.feedback.position_m = 0.001 * i as f64;
        recs.push(r);
    }
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).unwrap();
    let h = gt_fuel_header("simplified", cfg.to_toml(), String::new(), "".into());
    let mut w = Recorder::create(&path, &h).unwrap();
    for r in &recs {
        w.write_frame(&ehas_hil::record::v1::from_v1(r));
    }
    w.dropped_upstream(5);
    let stats = w.finish().unwrap();
    assert_eq!(stats.bytes, std::fs::metadata(&path).unwrap().len());

    let mut rec = Recording::open(&path).unwrap();
    let s = rec.summary();
    assert_eq!(s.ticks, 2000);
    assert_eq!((s.first_tick, s.last_tick), (Some(0), Some(2004)));
    assert_eq!(s.tick_gaps, 5);
    assert!((s.duration_s - 2.005).abs() < 1e-12);
    assert_eq!(s.published, 1800);
    assert_eq!(s.missed_late_wakeup, 40);
    assert_eq!(s.missed_compute_overrun, 1);
    assert_eq!(s.commands_applied, 500);
    assert_eq!(s.commands_rejected, 10);
    assert_eq!(s.watchdog_stale_ticks, 25);
    assert_eq!(s.fault_mask_union, 1 << 3 | 1 << 9);
    assert_eq!(s.fault_bits, vec![3, 9]);
    assert_eq!(s.fault_names.len(), 2);
    assert_eq!(s.fault_ticks, 100);
    assert_eq!(s.frames_dropped_upstream, Some(5));
    assert!(s.config_hash_ok && !s.truncated && s.corrupt.is_none());
    assert!((s.max_wake_late_us - 20.0).abs() < 1e-9);
    let text = summary_text(&s);
    println!("{text}");
    assert!(
        text.contains("40 late wake-up (OS), 1 compute overrun (ours: 0 in receive, 0 in the model step, 1 in publish)"),
        "{text}"
    );
    assert!(text.contains("complete (trailer present)"), "{text}");
    let json = serde_json::to_string(&s).unwrap();
    assert!(json.contains("\"fault_ticks\":100"), "{json}");

    let mut rec = Recording::open(&path).unwrap();
    let mut csv = Vec::new();
    assert_eq!(export_csv(&mut rec, &mut csv, None).unwrap(), 2000);
    let csv = String::from_utf8(csv).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 2001);
    let columns = csv_header();
    assert_eq!(lines[0], columns.join(","));
    for l in &lines {
        assert_eq!(l.split(',').count(), columns.len(), "{l}");
    }
    let row1: Vec<&str> = lines[2].split(',').collect();
    let col = |name: &str| columns.iter().position(|c| *c == name).unwrap();
    assert_eq!(row1[col("tick")], "1");
    assert_eq!(row1[col("t_s")], "0.002");
    assert_eq!(row1[col("wake_late_us")], "20.0");
    assert_eq!(row1[col("cmd_current_ma")], "NaN");
    assert_eq!(row1[col("rx")], "rejected");
    assert_eq!(row1[col("plant_rx")], "rejected");
    assert_eq!(row1[col("actuator")], "gt-fuel");
    assert_eq!(row1[col("stale")], "1");
    let _ = std::fs::remove_file(&path);
}

/// Bytes per minute at 1 kHz through the real writer (gt-fuel configuration text in the
/// header) for 1, 8 and 64 actuators, every feedback recorded and a subset: the figures of
/// docs/recording.md "Size". `cargo test --test record_format -- --nocapture size_of`.
/// One actuator writes the whole minute (60 000 frames); the others write 2 000 frames (the
/// frames of a file all have one size, checked here) and the minute is header + 60 000 frames
/// + trailer.
#[test]
fn size_of_a_1khz_minute() {
    // 60 000 frames through the real writer into a counting sink
    struct Count(Arc<Mutex<u64>>);
    impl Write for Count {
        fn write(&mut self, b: &[u8]) -> io::Result<usize> {
            *self.0.lock().unwrap() += b.len() as u64;
            Ok(b.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).unwrap();
    println!("| actuators | feedback recorded | tick frame, B | header, B | one minute at 1 kHz |");
    println!("|---:|---:|---:|---:|---:|");
    for (n, recorded) in [(1, 1), (8, 8), (8, 1), (64, 64), (64, 8), (64, 1)] {
        let acts = (0..n)
            .map(|i| actuator(&format!("actuator-{i:02}"), i < recorded))
            .collect();
        let h = RecordingHeader::new(
            "simplified",
            1_000_000,
            cfg.to_toml(),
            String::new(),
            "".into(),
            acts,
        );
        let total = Arc::new(Mutex::new(0u64));
        let mut w = Recorder::from_writer(Box::new(Count(total.clone())), &h).unwrap();
        let header_bytes = *total.lock().unwrap();
        let mut rng = Rng(9);
        let mut r = synth(&mut rng, 0, &h);
        let frames = if n == 1 { 60_000u64 } else { 2_000 };
        for i in 0..frames {
            r.plant.feedback.tick = i;
            w.write_frame(&r);
        }
        let stats = w.finish().unwrap();
        let written = *total.lock().unwrap();
        assert_eq!(stats.bytes, written);
        let frame = ehas_hil::record::tick_payload_bytes(n, recorded) + FRAME_PREFIX_BYTES;
        assert_eq!(frame, h.tick_frame_bytes());
        assert_eq!(written - header_bytes, frames * frame as u64 + 36);
        let bytes = header_bytes + 60_000 * frame as u64 + 36;
        println!(
            "| {n} | {recorded} | {frame} | {header_bytes} | {bytes} B = {:.1} MB ({:.1} MiB) |",
            bytes as f64 / 1e6,
            bytes as f64 / (1u64 << 20) as f64
        );
    }
}

/// A disk that takes the header, then blocks every write until it is opened (a stalled disk).
#[derive(Clone)]
struct StalledDisk {
    inner: Disk,
    open: Arc<(Mutex<bool>, std::sync::Condvar)>,
    writes: Arc<std::sync::atomic::AtomicU64>,
}

impl StalledDisk {
    fn new() -> StalledDisk {
        StalledDisk {
            inner: Disk::new(usize::MAX),
            open: Arc::new((Mutex::new(false), std::sync::Condvar::new())),
            writes: Arc::default(),
        }
    }
    fn release(&self) {
        *self.open.0.lock().unwrap() = true;
        self.open.1.notify_all();
    }
}

impl Write for StalledDisk {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        use std::sync::atomic::Ordering;
        if self.writes.fetch_add(1, Ordering::SeqCst) > 0 {
            let (m, cv) = &*self.open;
            let mut open = m.lock().unwrap();
            while !*open {
                open = cv.wait(open).unwrap();
            }
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// Issue 7 items 11 and 17: the recorder writes on its own thread. While its disk stalls,
/// handing records over never waits (they are dropped and counted once the queue is full),
/// and a fault change whose own tick record was dropped is still recorded at its tick with
/// its schedule.
#[test]
fn a_stalled_disk_never_blocks_the_caller_and_fault_changes_survive_drops() {
    use ehas_hil::record::RecorderThread;
    let disk = StalledDisk::new();
    let rec = Recorder::from_writer(Box::new(disk.clone()), &small_header()).unwrap();
    let mut t = RecorderThread::spawn(rec, 8).unwrap();
    // a failed assertion must not leave the writer stuck (dropping `t` waits for it)
    struct Release(StalledDisk);
    impl Drop for Release {
        fn drop(&mut self) {
            self.0.release();
        }
    }
    let _release = Release(disk.clone());
    let leak = std::fs::read_to_string("hil-config/faults/internal-leak.toml").unwrap();
    let recs = records(3000, 21);
    let with_tick = |i: usize| {
        let mut r = recs[i].clone();
        r.plant.feedback.tick = i as u64;
        r
    };
    // until the writer is stuck in its first write of frames, hand records over one by one
    // (a record refused while the writer catches up is offered again and not counted)
    let mut i = 0;
    let mut refused = 0;
    while disk.writes.load(std::sync::atomic::Ordering::SeqCst) < 2 {
        let before = t.dropped();
        let r = with_tick(i);
        t.record(&r.plant, &r.actuators);
        if t.dropped() == before {
            i += 1;
        } else {
            refused += 1;
            std::thread::yield_now();
        }
    }
    let stuck_at = i;
    assert!(stuck_at < 1000, "{stuck_at}");
    // the writer is stuck: 8 more fit in the queue, every other record is dropped
    for i in stuck_at..3000 {
        if i == 2000 {
            t.fault_change(2000, &leak); // its tick record is dropped
        }
        if i == 2500 {
            t.fault_change(2500, "");
        }
        let r = with_tick(i);
        t.record(&r.plant, &r.actuators);
    }
    // (the queue may already hold a few of the records offered before)
    let dropped = t.dropped() - refused;
    assert!(
        dropped >= (3000 - stuck_at - 8) as u64 && dropped <= (3000 - stuck_at) as u64,
        "{dropped} dropped, stuck at {stuck_at}"
    );
    disk.release();
    let out = t.finish(5);
    assert!(out.ok && out.trailer_written, "{out:?}");
    assert_eq!(out.dropped_queue, dropped + refused);
    assert_eq!(out.dropped_ring, 5);
    assert_eq!(out.frames_written + dropped, 3000);
    assert!(
        out.line()
            .contains(&format!("{} dropped", out.dropped_queue + 5)),
        "{}",
        out.line()
    );

    let mut back = open_bytes(&disk.inner.bytes()).unwrap();
    let frames = back.read_all().unwrap();
    assert_eq!(frames.len() as u64, out.frames_written);
    let ticks: Vec<u64> = frames.iter().map(|f| f.plant.feedback.tick).collect();
    assert_eq!(ticks, (0..out.frames_written).collect::<Vec<_>>());
    let st = back.status();
    assert_eq!(st.trailer.unwrap().dropped_upstream, out.dropped_queue + 5);
    // both changes kept, in order, each with its own tick and text (after the last frame:
    // their records were dropped)
    assert_eq!(
        st.fault_changes,
        vec![(2000, leak.clone()), (2500, String::new())]
    );
}

/// Fault changes are written just before the first record at or after their tick, also when
/// their own record is missing.
#[test]
fn fault_changes_are_placed_by_tick() {
    use ehas_hil::record::RecorderThread;
    let disk = Disk::new(usize::MAX);
    let rec = Recorder::from_writer(Box::new(disk.clone()), &small_header()).unwrap();
    let mut t = RecorderThread::spawn(rec, 1024).unwrap();
    for (i, r) in records(10, 22).iter().enumerate() {
        let mut r = r.clone();
        r.plant.feedback.tick = i as u64;
        if i == 4 {
            t.fault_change(4, "seed = 1\n");
            continue; // the record of the change's own tick is lost
        }
        t.record(&r.plant, &r.actuators);
    }
    let out = t.finish(1);
    assert!(out.ok, "{out:?}");
    let mut back = open_bytes(&disk.bytes()).unwrap();
    let mut seen = Vec::new();
    while let Some(f) = back.next_tick() {
        let f = f.unwrap();
        for (at, _) in back.take_fault_changes() {
            seen.push((at, f.plant.feedback.tick));
        }
    }
    assert_eq!(seen, [(4, 5)], "(change tick, first frame after it)");
}

/// `inspect` per actuator: the summary lists every actuator (kinds, mode, whether its feedback
/// is recorded, its own counts), one actuator's part alone, and the CSV has one row per tick
/// and actuator (or of the one chosen), feedback cells empty where it is not recorded.
#[test]
fn three_actuators_summary_and_csv_per_actuator() {
    let h = small_header();
    let mut recs = records(40, 31);
    for (i, r) in recs.iter_mut().enumerate() {
        for (k, a) in r.actuators.iter_mut().enumerate() {
            a.rx = if i % (k + 2) == 0 {
                RxKind::Applied
            } else {
                RxKind::None
            };
            a.feedback.fault_mask = if k == 2 && i >= 30 { 1 } else { 0 };
            a.feedback.status = 0;
            a.feedback.position_m = (k as f64 + 1.0) * 1e-3 * i as f64;
        }
        r.plant.feedback.tick = i as u64;
        r.plant.feedback.status = 0;
    }
    let bytes = write_file(&h, &recs);
    let s = open_bytes(&bytes).unwrap().summary();
    assert_eq!(s.actuators.len(), 3);
    let applied: Vec<u64> = s.actuators.iter().map(|a| a.commands_applied).collect();
    assert_eq!(applied, [20, 14, 10]);
    assert_eq!(s.actuators[2].fault_ticks, 10);
    assert_eq!(s.actuators[0].fault_ticks, 0);
    assert_eq!(s.fault_ticks, 10);
    assert_eq!(s.actuators[1].position_range_m, None, "vsv: not recorded");
    assert_eq!(s.actuators[2].position_range_m, Some((0.0, 0.117)));
    let text = summary_text(&s);
    assert!(
        text.contains("actuators      3 (2 with feedback recorded): fmv, vsv, rudder"),
        "{text}"
    );
    assert!(text.contains("actuator 1 vsv: proportional valve, algebraic hydraulics, rigid_piston mechanics, mode simplified; feedback not recorded"), "{text}");
    assert!(text.contains("actuator 2 rudder:"), "{text}");
    let one = summary_text_for(&s, Some(2));
    assert!(
        one.contains("actuator 2 rudder:") && !one.contains("actuator 0 fmv:"),
        "{one}"
    );
    assert!(
        one.contains("mask union 0x1 [0 internal_leakage], active in 10 ticks"),
        "{one}"
    );
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["actuators"][1]["name"], "vsv");
    assert_eq!(json["actuators"][1]["feedback_recorded"], false);

    let columns = csv_header();
    let col = |name: &str| columns.iter().position(|c| *c == name).unwrap();
    let mut all = Vec::new();
    assert_eq!(
        export_csv(&mut open_bytes(&bytes).unwrap(), &mut all, None).unwrap(),
        120
    );
    let all = String::from_utf8(all).unwrap();
    let rows: Vec<Vec<&str>> = all
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 120);
    assert!(rows.iter().all(|r| r.len() == columns.len()));
    let names: Vec<&str> = rows[..3].iter().map(|r| r[col("actuator")]).collect();
    assert_eq!(names, ["fmv", "vsv", "rudder"]);
    assert_eq!(rows[3 * 7 + 2][col("position_m")], "0.021");
    assert_eq!(rows[3 * 7 + 1][col("position_m")], "", "vsv: not recorded");
    assert_eq!(
        rows[3 * 7 + 1][col("applied_load_n")],
        format!("{:?}", recs[7].actuators[1].applied.load_n)
    );
    let mut vsv = Vec::new();
    assert_eq!(
        export_csv(&mut open_bytes(&bytes).unwrap(), &mut vsv, Some(1)).unwrap(),
        40
    );
    let vsv = String::from_utf8(vsv).unwrap();
    assert!(vsv
        .lines()
        .skip(1)
        .all(|l| l.split(',').nth(col("actuator")) == Some("vsv")));
}
