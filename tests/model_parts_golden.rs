//! Bit-for-bit golden runs of both plant models (issue 8, item 1: the composable actuator).
//!
//! The models were split into parts (valve stage, hydraulics, mechanics, sensors) with the
//! physics unchanged. This test pins that: every run below hashes every field of
//! [`PlantOutputs`] (the bits of each `f64`, each flag) at every tick, and, for the faulted
//! runs, the sensor readings and the fault mask, and compares the hash with a constant
//! computed from the code before the split (the commit that added this test, 5b8fa12 + 1).
//! One changed bit in one field of one tick changes the hash.
//!
//! The simplified model's hashes (gt-fuel's six, the rudder set's five with the previous
//! tick's friction) are model version 5's (src/model/version.rs: the velocity without leakage
//! as the head land's `flow_sqrt` times `fnum/AH`, the friction added to the solved pressures
//! term by term; a change in the last bits, docs/performance.md "Session 11" gives the largest
//! difference over the shipped scenarios). Every other hash is still the pre-split code's.
//!
//! Runs: gt-fuel and the rudder servo (Skydrol LD-4), the simplified model and the reference
//! model with RK4 and with forward Euler, through an open-loop current step (into the extend
//! stop), a current sine (reversals, stick-slip), a load step (an opposing load, then an
//! aiding load beyond what the fluid holds: the pressure floor), the open step with the
//! paper's friction form, a start from given chamber pressures, and a schedule of every plant
//! and sensor fault compressed into the 500 ticks.

use std::fmt::Write as _;

use ehas_hil::faults::{
    FaultEvent, FaultInjector, FaultKind, FaultSchedule, PlantFault, SensorFault, SensorReadings,
    SensorTarget,
};
use ehas_hil::model::{
    AnyPlant, FrictionCompensation, InitialState, Integrator, ModelKind, Params, Plant,
    PlantInputs, PlantOutputs,
};

const TICKS: u64 = 500;

/// FNV-1a 64 over little-endian words.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f(&mut self, x: f64) {
        self.word(x.to_bits());
    }
    fn outputs(&mut self, o: &PlantOutputs) {
        for x in [
            o.position_m,
            o.velocity_m_s,
            o.p_head_pa,
            o.p_rod_pa,
            o.supply_pa,
            o.return_pa,
            o.load_n,
            o.q_head_m3_s,
            o.q_rod_m3_s,
            o.q_leak_internal_m3_s,
            o.current_cmd_ma,
            o.lagged_current_ma,
            o.flow_number,
        ] {
            self.f(x);
        }
        self.word(
            o.at_retract_stop as u64
                | (o.at_extend_stop as u64) << 1
                | (o.at_pressure_floor as u64) << 2,
        );
    }
    fn readings(&mut self, r: &SensorReadings) {
        self.f(r.position_m);
        self.f(r.p_head_pa);
        self.f(r.p_rod_pa);
    }
}

#[path = "common/setup.rs"]
mod setup;
use setup::{config_of, params_of as load};

fn initial_position(file: &str) -> f64 {
    config_of(file).first().initial_position_m
}

/// The scripted inputs of a scenario at tick `k`.
fn inputs(scenario: &str, p: &Params, k: u64) -> PlantInputs {
    let i = p.valve_i_max_ma;
    let t = k as f64 * p.tick_s;
    let (current_ma, load_n) = match scenario {
        "open_step" | "paper_friction" | "initial_pressures" | "faulted" => {
            (if k < 20 { 0.0 } else { 0.6 * i }, 0.0)
        }
        "sine" => (
            0.05 * i + 0.3 * i * (2.0 * std::f64::consts::PI * 6.0 * t).sin(),
            0.0,
        ),
        "load_step" => {
            let load = if k < 150 {
                0.0
            } else if k < 320 {
                0.5 * p.supply_pa * p.area_head_m2
            } else {
                -1.5 * p.supply_pa * p.area_rod_m2
            };
            (if k < 10 { 0.0 } else { 0.25 * i }, load)
        }
        other => panic!("unknown scenario {other}"),
    };
    setup::inputs(p, current_ma, load_n)
}

/// Every plant and sensor fault, each on for a window of the 500 ticks (some ramped, some
/// overlapping).
fn all_faults(p: &Params) -> FaultSchedule {
    use PlantFault as P;
    use SensorFault as S;
    use SensorTarget as T;
    let ev = |kind, start: u64, end: u64, magnitude: f64, ramp: u64| FaultEvent {
        start_tick: start,
        end_tick: Some(end),
        kind,
        magnitude,
        ramp_ticks: ramp,
        hold_at_onset: false,
    };
    let mut events = vec![
        ev(FaultKind::Plant(P::InternalLeakage), 30, 90, 5e-12, 0),
        ev(FaultKind::Plant(P::ExternalLeakage), 60, 120, 2e-12, 10),
        ev(FaultKind::Plant(P::ValveGainLoss), 100, 180, 0.3, 20),
        ev(FaultKind::Plant(P::NullBiasDrift), 150, 260, 0.5, 40),
        ev(FaultKind::Plant(P::FrictionGrowth), 200, 300, 2.0, 0),
        ev(FaultKind::Plant(P::Backlash), 240, 330, 2e-4, 0),
        ev(
            FaultKind::Plant(P::SupplyDrop),
            280,
            360,
            0.2 * p.supply_pa,
            5,
        ),
        ev(FaultKind::Sensor(T::Lvdt, S::Bias), 40, 140, 1e-4, 0),
        ev(
            FaultKind::Sensor(T::PressureHead, S::Drift),
            50,
            400,
            1e5,
            30,
        ),
        ev(
            FaultKind::Sensor(T::PressureRod, S::GainError),
            70,
            250,
            0.05,
            10,
        ),
        ev(FaultKind::Sensor(T::Lvdt, S::Noise), 90, 450, 2e-5, 0),
        ev(
            FaultKind::Sensor(T::PressureHead, S::Noise),
            90,
            450,
            3e4,
            0,
        ),
        ev(
            FaultKind::Sensor(T::PressureRod, S::StuckAt),
            300,
            340,
            4e5,
            0,
        ),
        ev(
            FaultKind::Sensor(T::PressureRod, S::DropOut),
            420,
            440,
            0.0,
            0,
        ),
    ];
    let mut hold = ev(FaultKind::Sensor(T::Lvdt, S::StuckAt), 380, 410, 0.0, 0);
    hold.hold_at_onset = true;
    events.push(hold);
    FaultSchedule::new(11, events).unwrap_or_else(|e| panic!("{e}"))
}

/// What a run went through: ticks at a stop, at the pressure floor, velocity reversals.
#[derive(Debug, Default)]
struct Coverage {
    stop: u32,
    floor: u32,
    reversals: u32,
}

/// One run's hash and coverage.
fn run(file: &str, model: &str, scenario: &str) -> (u64, Coverage) {
    let mut p = load(file);
    let kind = match model {
        "simplified" => ModelKind::Simplified,
        "rk4" => {
            p.integrator = Integrator::Rk4;
            ModelKind::Reference
        }
        "euler" => {
            p.integrator = Integrator::Euler;
            ModelKind::Reference
        }
        other => panic!("unknown model {other}"),
    };
    if scenario == "paper_friction" {
        p.friction_compensation = FrictionCompensation::Paper;
    }
    let mut plant = AnyPlant::new(kind, &p);
    let x0 = initial_position(file);
    let init = if scenario == "initial_pressures" {
        InitialState {
            position_m: x0,
            p_head_pa: Some(0.3 * p.supply_pa),
            p_rod_pa: Some(0.9 * p.supply_pa),
        }
    } else {
        InitialState::at(x0)
    };
    let mut injector = if scenario == "faulted" {
        FaultInjector::new(&all_faults(&p), p.tick_s)
    } else {
        FaultInjector::healthy(p.tick_s)
    };
    let mut h = Fnv::new();
    let mut cov = Coverage::default();
    let mut last_v = 0.0f64;
    plant.reset(&init, &inputs(scenario, &p, 0));
    h.outputs(&plant.outputs());
    for k in 0..TICKS {
        let inp = inputs(scenario, &p, k);
        let faults = injector.plant_faults(k);
        plant.set_faults(&faults);
        let out = plant.step(&inp, p.tick_s);
        h.outputs(&out);
        assert_eq!(out, plant.outputs(), "{file} {model} {scenario} tick {k}");
        let r = injector.sensors(k, &out);
        h.readings(&r);
        h.word(injector.active_mask());
        cov.stop += (out.at_extend_stop || out.at_retract_stop) as u32;
        cov.floor += out.at_pressure_floor as u32;
        if out.velocity_m_s != 0.0 {
            cov.reversals += (out.velocity_m_s * last_v < 0.0) as u32;
            last_v = out.velocity_m_s;
        }
    }
    (h.0, cov)
}

const SETS: [&str; 2] = ["gt-fuel.toml", "rudder-skydrol-ld4.toml"];
const MODELS: [&str; 3] = ["simplified", "rk4", "euler"];
const SCENARIOS: [&str; 6] = [
    "open_step",
    "sine",
    "load_step",
    "paper_friction",
    "initial_pressures",
    "faulted",
];

/// The hashes of the code before the split, `(set, model, scenario, hash)`.
const GOLDEN: &[(&str, &str, &str, u64)] = &[
    (
        "gt-fuel.toml",
        "simplified",
        "open_step",
        0x3e5ad85a044cae57,
    ),
    ("gt-fuel.toml", "simplified", "sine", 0x6af44971c15889d2),
    (
        "gt-fuel.toml",
        "simplified",
        "load_step",
        0xe39af43362e5e9a4,
    ),
    (
        "gt-fuel.toml",
        "simplified",
        "paper_friction",
        0x77acfbbac0667349,
    ),
    (
        "gt-fuel.toml",
        "simplified",
        "initial_pressures",
        0x3e5ad85a044cae57,
    ),
    ("gt-fuel.toml", "simplified", "faulted", 0xf7fbe04549ece6b0),
    ("gt-fuel.toml", "rk4", "open_step", 0x58eb85b614be51e4),
    ("gt-fuel.toml", "rk4", "sine", 0x2e13db618651566f),
    ("gt-fuel.toml", "rk4", "load_step", 0xc69acaf0d3675f00),
    ("gt-fuel.toml", "rk4", "paper_friction", 0x58eb85b614be51e4),
    (
        "gt-fuel.toml",
        "rk4",
        "initial_pressures",
        0x0bfc72af0f98d32b,
    ),
    ("gt-fuel.toml", "rk4", "faulted", 0x9365287915ba3019),
    ("gt-fuel.toml", "euler", "open_step", 0xacff565c98509cf5),
    ("gt-fuel.toml", "euler", "sine", 0xc2ca071ddd5bef91),
    ("gt-fuel.toml", "euler", "load_step", 0x2dcf141256cf34e3),
    (
        "gt-fuel.toml",
        "euler",
        "paper_friction",
        0xacff565c98509cf5,
    ),
    (
        "gt-fuel.toml",
        "euler",
        "initial_pressures",
        0x5dbcf89ebe33328e,
    ),
    ("gt-fuel.toml", "euler", "faulted", 0x03c5dda67536c50a),
    (
        "rudder-skydrol-ld4.toml",
        "simplified",
        "open_step",
        0xec43e57cfa4ee04a,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "simplified",
        "sine",
        0x329b0b8dead5817f,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "simplified",
        "load_step",
        0xe1b0ac97e827c652,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "simplified",
        "paper_friction",
        0x76a4b3eaa5833deb,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "simplified",
        "initial_pressures",
        0xec43e57cfa4ee04a,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "simplified",
        "faulted",
        0x8ba6453b8fae6437,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "rk4",
        "open_step",
        0x5e981662ae524376,
    ),
    ("rudder-skydrol-ld4.toml", "rk4", "sine", 0x673c0df02b96dccd),
    (
        "rudder-skydrol-ld4.toml",
        "rk4",
        "load_step",
        0xa4bfdbf39302664a,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "rk4",
        "paper_friction",
        0x5e981662ae524376,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "rk4",
        "initial_pressures",
        0x94b33812dd6ec1a8,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "rk4",
        "faulted",
        0xa89d525a3075f17c,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "euler",
        "open_step",
        0xfa888d8bfdb2fa95,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "euler",
        "sine",
        0x9baaf59a4823f0f3,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "euler",
        "load_step",
        0x40c316558fbe2828,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "euler",
        "paper_friction",
        0xfa888d8bfdb2fa95,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "euler",
        "initial_pressures",
        0x2fc32fdbcc3a1a2f,
    ),
    (
        "rudder-skydrol-ld4.toml",
        "euler",
        "faulted",
        0xd08e7ca3e3228aa0,
    ),
];

#[test]
fn both_models_reproduce_the_pre_split_bits() {
    let mut table = String::new();
    let mut wrong = Vec::new();
    for set in SETS {
        for model in MODELS {
            for scenario in SCENARIOS {
                let (got, cov) = run(set, model, scenario);
                // the runs reach what they are for: the stop, the floor, reversals
                match scenario {
                    "open_step" => assert!(cov.stop > 0, "{set} {model}: {cov:?}"),
                    "load_step" => assert!(cov.floor > 0, "{set} {model}: {cov:?}"),
                    "sine" => assert!(cov.reversals >= 4, "{set} {model}: {cov:?}"),
                    _ => {}
                }
                let _ = writeln!(
                    table,
                    "    (\"{set}\", \"{model}\", \"{scenario}\", 0x{got:016x}),"
                );
                let want = GOLDEN
                    .iter()
                    .find(|g| g.0 == set && g.1 == model && g.2 == scenario)
                    .map(|g| g.3);
                if want != Some(got) {
                    wrong.push(format!("{set} {model} {scenario}: {want:x?} != {got:016x}"));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} of {} runs differ from the pre-split bits:\n{}\nthis code's table:\n{table}",
        wrong.len(),
        SETS.len() * MODELS.len() * SCENARIOS.len(),
        wrong.join("\n")
    );
}

/// The hash sees one bit: a run with the load changed by one ulp at one tick differs.
#[test]
fn the_hash_sees_one_bit_of_one_tick() {
    let p = load("gt-fuel.toml");
    let hash = |nudge: bool| {
        let mut plant = AnyPlant::new(ModelKind::Simplified, &p);
        plant.reset(&InitialState::at(0.02), &inputs("load_step", &p, 0));
        let mut h = Fnv::new();
        for k in 0..TICKS {
            let mut inp = inputs("load_step", &p, k);
            if nudge && k == 200 {
                inp.load_n = f64::from_bits(inp.load_n.to_bits() + 1);
            }
            h.outputs(&plant.step(&inp, p.tick_s));
        }
        h.0
    };
    assert_ne!(hash(false), hash(true));
}
