//! Bit-for-bit traces of the simplified model on every shipped scenario (issue 13, point 2).
//!
//! The per-tick cost of the simplified model was cut (precomputed constants, fewer branches)
//! with its results unchanged. This test pins that: every parameter set shipped in
//! `hil-config/` (and every actuator of the rigs in `hil-config/rigs/`) whose plant is the
//! simplified model ([`AnyPlant::Simplified`]) runs
//!
//! * every scenario of `hil-config/scenarios/` that loads against it (open and closed loop,
//!   load steps, pump speed: the ends of the stroke, reversals and the pressure floor), and
//! * every fault schedule of `hil-config/faults/` (plant and sensor faults) under the closed
//!   loop of `sine.toml`, for 15 s,
//!
//! and hashes every field of [`PlantOutputs`], the sensor readings and the fault mask at every
//! tick. The hashes are compared with `tests/golden/simplified-traces.txt`, written from the
//! code before the change (commit "tests: record the simplified model's traces"). One changed
//! bit in one field of one tick changes a hash.
//!
//! The largest difference of that change was zero bits. Model version 5 (2026-12-18, the
//! velocity without leakage and the friction folded into the pressures, docs/performance.md
//! "Session 11") changed the last bits, and the golden file was rewritten with it; its largest
//! differences over these runs, old against new: position 6.9e-18 m, velocity 1.7e-15 m/s,
//! chamber pressures 6.0e-8 Pa, head flow 1.7e-18 m^3/s, lagged current 8.7e-14 mA (the closed
//! loops carry the differences into the command). To see differences field by field (should a later change alter the rounding),
//! dump the traces of the old code with `EHAS_TRACES_DUMP=DIR` and run the new code with
//! `EHAS_TRACES_OLD=DIR`: the test then prints the largest absolute difference per field.
//! `EHAS_TRACES_BLESS=1` rewrites the golden file (only for a change meant to alter results).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ehas_hil::config::HilConfig;
use ehas_hil::faults::{FaultInjector, FaultSchedule};
use ehas_hil::model::{AnyPlant, ModelKind, Plant, PlantOutputs};
use ehas_hil::scenario::{scenario_files, Drive, PiController, Scenario};

/// The recorded fields of a tick, in the order of [`row`].
const FIELDS: [&str; 23] = [
    "position_m",
    "velocity_m_s",
    "p_head_pa",
    "p_rod_pa",
    "supply_pa",
    "return_pa",
    "load_n",
    "q_head_m3_s",
    "q_rod_m3_s",
    "q_leak_internal_m3_s",
    "current_cmd_ma",
    "lagged_current_ma",
    "flow_number",
    "valve_opening_1",
    "valve_opening_2",
    "rod_position_m",
    "at_retract_stop",
    "at_extend_stop",
    "at_pressure_floor",
    "sensor_position_m",
    "sensor_p_head_pa",
    "sensor_p_rod_pa",
    "fault_mask",
];

/// Duration of a fault run, s.
const FAULT_RUN_S: f64 = 15.0;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// One tick as the bits of its fields.
fn row(o: &PlantOutputs, r: &ehas_hil::faults::SensorReadings, mask: u64) -> [u64; 23] {
    let mut row = [0u64; 23];
    row[..PlantOutputs::FIELDS].copy_from_slice(&o.field_bits());
    row[PlantOutputs::FIELDS..].copy_from_slice(&[
        r.position_m.to_bits(),
        r.p_head_pa.to_bits(),
        r.p_rod_pa.to_bits(),
        (mask as f64).to_bits(),
    ]);
    row
}

/// Every shipped configuration whose plant is the simplified model, as one-actuator
/// configurations named `file` or `file#actuator`.
fn simplified_sets() -> Vec<(String, HilConfig)> {
    let mut files = scenario_files(&root().join("hil-config")).expect("hil-config");
    files.extend(scenario_files(&root().join("hil-config/rigs")).expect("hil-config/rigs"));
    let mut sets = Vec::new();
    for f in files {
        let name = f.strip_prefix(root()).unwrap_or(&f).display().to_string();
        if name.ends_with("iceoryx2.toml") {
            continue;
        }
        let cfg = HilConfig::load(&f, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        for i in 0..cfg.actuators.len() {
            let one = cfg.single(i);
            let p = &one.first().params;
            if !matches!(
                AnyPlant::new(ModelKind::Simplified, p),
                AnyPlant::Simplified(_)
            ) {
                continue;
            }
            let label = if cfg.actuators.len() == 1 {
                name.clone()
            } else {
                format!("{name}#{}", cfg.actuators[i].name)
            };
            sets.push((label, one));
        }
    }
    sets
}

/// Runs the simplified model of `cfg` through `scenario` for `ticks` ticks with the fault
/// `schedule`: the bits of every tick, the initial state first.
fn run(cfg: &HilConfig, scenario: &Scenario, schedule: &FaultSchedule, ticks: u64) -> Vec<u64> {
    let a = cfg.first();
    let p = &a.params;
    let dt = p.tick_s;
    let mut plant = AnyPlant::new(ModelKind::Simplified, p);
    let env0 = scenario.environment_at(cfg, 0.0);
    plant.reset(&scenario.initial, &env0);
    let mut injector = FaultInjector::new(schedule, dt);
    let mut ctl = PiController::for_drive(&scenario.drive, p.valve_i_max_ma);
    let mut out = plant.outputs();
    let mut bits = Vec::with_capacity((ticks as usize + 1) * FIELDS.len());
    bits.extend(row(&out, &ehas_hil::faults::SensorReadings::truth(&out), 0));
    for k in 0..ticks {
        let t = k as f64 * dt;
        let mut inputs = scenario.environment_at(cfg, t);
        let readings_pos = out.position_m;
        inputs.current_ma = match (&scenario.drive, ctl.as_mut()) {
            (Drive::OpenLoop { current_ma }, _) => current_ma.value_at(t),
            (Drive::ClosedLoop { .. }, Some(c)) => {
                c.update(scenario.reference_at(t).unwrap_or(0.0), readings_pos, dt)
            }
            (Drive::ClosedLoop { .. }, None) => 0.0,
        };
        plant.set_faults(&injector.plant_faults(k));
        out = plant.step(&inputs, dt);
        let r = injector.sensors(k, &out);
        bits.extend(row(&out, &r, injector.active_mask()));
    }
    bits
}

/// FNV-1a 64 of the words.
fn hash(bits: &[u64]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for w in bits {
        for b in w.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// Every run: its name and its bits.
fn all_runs() -> Vec<(String, Vec<u64>)> {
    let scen_dir = root().join("hil-config/scenarios");
    let scenarios = scenario_files(&scen_dir).expect("scenarios");
    let faults = scenario_files(&root().join("hil-config/faults")).expect("faults");
    let mut runs = Vec::new();
    for (set, cfg) in simplified_sets() {
        let dt = cfg.first().params.tick_s;
        for s in &scenarios {
            // a scenario that does not fit the set (a longer stroke, no pump curve) is not run
            let Ok(sc) = Scenario::load(s, &cfg) else {
                continue;
            };
            let name = format!("{set} {}", s.file_name().unwrap().to_string_lossy());
            runs.push((name, run(&cfg, &sc, &FaultSchedule::empty(), sc.ticks(dt))));
        }
        let sine = Scenario::load(&scen_dir.join("sine.toml"), &cfg)
            .unwrap_or_else(|e| panic!("{set}: sine.toml: {e}"));
        let ticks = (FAULT_RUN_S / dt).round() as u64;
        for f in &faults {
            let sched = FaultSchedule::load(f, dt).unwrap_or_else(|e| panic!("{e}"));
            let name = format!("{set} faults/{}", f.file_name().unwrap().to_string_lossy());
            runs.push((name, run(&cfg, &sine, &sched, ticks)));
        }
    }
    runs
}

fn golden_path() -> PathBuf {
    root().join("tests/golden/simplified-traces.txt")
}

fn dump_name(dir: &Path, run: &str) -> PathBuf {
    dir.join(format!("{}.bin", run.replace(['/', ' ', '#'], "_")))
}

/// Largest absolute difference per field between `old` and `new` (NaN against NaN: none).
fn max_diff(old: &[u64], new: &[u64]) -> [f64; 23] {
    let mut d = [0.0f64; 23];
    for (i, (a, b)) in old.iter().zip(new).enumerate() {
        let (a, b) = (f64::from_bits(*a), f64::from_bits(*b));
        let x = if a.to_bits() == b.to_bits() {
            0.0
        } else {
            (a - b).abs()
        };
        let f = i % FIELDS.len();
        if x.is_nan() || x > d[f] {
            d[f] = x;
        }
    }
    d
}

fn compare_with_dumps(dir: &Path, runs: &[(String, Vec<u64>)]) {
    let mut worst = [0.0f64; 23];
    for (name, bits) in runs {
        let bytes = std::fs::read(dump_name(dir, name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let old: Vec<u64> = bytes
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(old.len(), bits.len(), "{name}: length");
        for (w, d) in worst.iter_mut().zip(max_diff(&old, bits)) {
            if d.is_nan() || d > *w {
                *w = d;
            }
        }
    }
    for (f, d) in FIELDS.iter().zip(worst) {
        println!("largest |new - old| of {f}: {d:e}");
    }
}

#[test]
fn the_simplified_model_keeps_its_traces_bit_for_bit() {
    let runs = all_runs();
    // what the test must cover: both simplified sets, every scenario written for gt-fuel
    assert!(runs
        .iter()
        .any(|(n, _)| n.starts_with("hil-config/gt-fuel.toml ")));
    assert!(runs
        .iter()
        .any(|(n, _)| n.starts_with("hil-config/gt-fuel-ehsv.toml ")));
    assert!(runs.len() >= 30, "{} runs", runs.len());
    if let Ok(dir) = std::env::var("EHAS_TRACES_DUMP") {
        std::fs::create_dir_all(&dir).expect("dump dir");
        for (name, bits) in &runs {
            let bytes: Vec<u8> = bits.iter().flat_map(|w| w.to_le_bytes()).collect();
            std::fs::write(dump_name(Path::new(&dir), name), bytes).expect("dump");
        }
    }
    if let Ok(dir) = std::env::var("EHAS_TRACES_OLD") {
        compare_with_dumps(Path::new(&dir), &runs);
    }
    let mut now = String::new();
    for (name, bits) in &runs {
        let ticks = bits.len() / FIELDS.len();
        writeln!(now, "{name} {ticks} {:016x}", hash(bits)).unwrap();
    }
    if std::env::var("EHAS_TRACES_BLESS").is_ok() {
        std::fs::write(golden_path(), &now).expect("write golden");
        return;
    }
    let golden =
        std::fs::read_to_string(golden_path()).expect("tests/golden/simplified-traces.txt");
    let parse = |s: &str| -> BTreeMap<String, String> {
        s.lines()
            .filter_map(|l| l.rsplit_once(' '))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    };
    let (want, got) = (parse(&golden), parse(&now));
    let differ: Vec<&String> = want
        .keys()
        .chain(got.keys())
        .filter(|k| want.get(*k) != got.get(*k))
        .collect();
    assert!(differ.is_empty(), "runs that changed: {differ:?}");
}
