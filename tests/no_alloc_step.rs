//! Zero heap allocations inside `step()` for both models.
//!
//! A counting global allocator, in its own test binary so it affects no other test. It counts
//! per thread (a thread-local counter) and only while the current thread has armed it, so
//! tests running in parallel on the harness's other threads cannot disturb each other's
//! count. The first test proves the counter sees a `Vec` allocation, so a `step` that
//! allocated would fail the others.

use std::path::PathBuf;

use ehas_hil::config::HilConfig;
use ehas_hil::model::{
    AnyPlant, InitialState, ModelKind, Plant, PlantFaults, PlantInputs, ReferenceModel,
    SimplifiedModel,
};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

/// Allocations made by this thread while running `f`.
fn count<R>(f: impl FnOnce() -> R) -> (u64, R) {
    let (r, heap) = counting_alloc::count(f);
    (heap.allocs, r)
}

fn cfg(sets: &[&str]) -> HilConfig {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
    HilConfig::load(&path, &sets).unwrap()
}

/// A varied input sequence: both valve branches, the dead band, a load and a pump-speed-like
/// pressure change, so every code path of `step` runs during the count.
fn inputs(k: usize, c: &HilConfig) -> PlantInputs {
    let phase = (k / 500) % 4;
    let current_ma = [6.0, 0.0, -6.0, 0.05][phase];
    let load_n = if k % 700 < 350 { 0.0 } else { 1500.0 };
    let ps = c.actuators[0].params.supply_pa * if k % 3000 < 1500 { 1.0 } else { 0.8 };
    PlantInputs {
        current_ma,
        load_n,
        supply_pa: ps,
        return_pa: c.actuators[0].params.return_pa,
        ..PlantInputs::default()
    }
}

fn assert_step_allocates_nothing(plant: &mut dyn Plant, c: &HilConfig, name: &str, ticks: usize) {
    let dt = c.tick_s();
    plant.reset(
        &InitialState {
            position_m: 0.025,
            p_head_pa: None,
            p_rod_pa: None,
        },
        &inputs(0, c),
    );
    // warm up (first-step set-up such as the substep discretisation)
    for k in 0..10 {
        plant.step(&inputs(k, c), dt);
    }
    let (n, checksum) = count(|| {
        let mut acc = 0.0;
        for k in 0..ticks {
            let o = plant.step(&inputs(k, c), dt);
            acc += o.position_m + o.p_head_pa;
        }
        acc
    });
    assert!(checksum.is_finite());
    assert_eq!(n, 0, "{name}: {n} heap allocations in {ticks} steps");
}

#[test]
fn the_counter_counts() {
    let (n, v) = count(|| vec![1.0_f64; 16]);
    assert_eq!(v.len(), 16);
    assert!(n >= 1, "a Vec allocation must be counted");
    let (n, b) = count(|| Box::new(PlantFaults::default()));
    assert!(n >= 1 && b.valve_gain_factor == 1.0);
    let (n, _) = count(|| 1 + 1);
    assert_eq!(n, 0);
}

#[test]
fn simplified_step_allocates_nothing() {
    let c = cfg(&[]);
    let mut m = SimplifiedModel::new(&c.actuators[0].params);
    assert_step_allocates_nothing(&mut m, &c, "simplified", 10_000);
    // with leakage the Newton pressure solve runs too
    let c = cfg(&["leak.internal_m3_s_pa=3e-12", "leak.external_m3_s_pa=1e-13"]);
    let mut m = SimplifiedModel::new(&c.actuators[0].params);
    assert_step_allocates_nothing(&mut m, &c, "simplified (leaky)", 10_000);
}

#[test]
fn reference_step_allocates_nothing() {
    let c = cfg(&["leak.internal_m3_s_pa=3e-12"]);
    let mut m = ReferenceModel::new(&c.actuators[0].params);
    assert_step_allocates_nothing(&mut m, &c, "reference", 10_000);
    let c = cfg(&["simulation.integrator=\"euler\""]);
    let mut m = ReferenceModel::new(&c.actuators[0].params);
    assert_step_allocates_nothing(&mut m, &c, "reference (euler)", 2_000);
}

#[test]
fn reference_ros4_step_allocates_nothing() {
    // ros4 with its adaptive step count (rejected steps, the count changing from tick to
    // tick, the floor rule) with leakage (every Jacobian term) and without, and at a fixed
    // count; the input sequence drives the piston into both stops, dead-heads it and sticks
    // it, so the event location inside a step runs during the count
    for sets in [
        &["simulation.integrator=\"ros4\""][..],
        &[
            "simulation.integrator=\"ros4\"",
            "leak.internal_m3_s_pa=3e-12",
            "leak.external_m3_s_pa=1e-13",
        ][..],
        &[
            "simulation.integrator=\"ros4\"",
            "simulation.ros4.min_steps_per_tick=10",
            "simulation.ros4.max_steps_per_tick=10",
        ][..],
    ] {
        let c = cfg(sets);
        let mut m = ReferenceModel::new(&c.actuators[0].params);
        assert_step_allocates_nothing(&mut m, &c, "reference (ros4)", 20_000);
    }
}

#[test]
fn any_plant_step_allocates_nothing() {
    let c = cfg(&[]);
    for kind in [ModelKind::Simplified, ModelKind::Reference] {
        let mut p = AnyPlant::new(kind, &c.actuators[0].params);
        assert_step_allocates_nothing(&mut p, &c, kind.as_str(), 2_000);
    }
}

/// The flapper-nozzle servovalve (seed 004): use (A) with the reduced and the substepped
/// valve at the tick and the reference model, thesis mode in both forms, with its wear faults
/// active (contamination, hysteresis growth, noise).
#[test]
fn ehsv_step_allocates_nothing() {
    let faults = PlantFaults {
        pilot_contamination: 0.5,
        extra_hysteresis_ma: 0.1,
        tm_noise_ma_rms: 0.2,
        ..PlantFaults::default()
    };
    let load = |file: &str, sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        HilConfig::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(file), &sets).unwrap()
    };
    let cases: [(&str, &[&str]); 3] = [
        ("hil-config/gt-fuel-ehsv.toml", &[]),
        (
            "hil-config/gt-fuel-ehsv.toml",
            &["ehsv.tick_form=\"substeps\""],
        ),
        ("hil-config/ehsv-thesis.toml", &[]),
    ];
    for (file, sets) in cases {
        let c = load(file, sets);
        for kind in [ModelKind::Simplified, ModelKind::Reference] {
            let mut p = AnyPlant::new(kind, &c.actuators[0].params);
            p.set_faults(&faults);
            let name = format!("{file} {sets:?} {}", kind.as_str());
            assert_step_allocates_nothing(&mut p, &c, &name, 1_000);
        }
    }
}

/// The engine's tick of the three-actuator rig, in every mode, with a fault on one actuator,
/// a rejected entry every fifth sample and a whole rejected sample every seventh: the outcome
/// lives in the engine, so the tick allocates nothing.
#[test]
fn engine_tick_of_three_actuators_allocates_nothing() {
    use ehas_hil::faults::FaultSchedule;
    use ehas_hil::rt::engine::{Engine, PlantMode};
    use ehas_hil::wire::CommandFrame;
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/rigs/three-actuators.toml");
    let c = HilConfig::load(&path, &[]).expect("rig");
    let faults = FaultSchedule::from_toml_str(
        "f",
        "seed = 1\n[[fault]]\nactuator = \"vsv\"\nkind = \"noise\"\ntarget = \"lvdt\"\nat_tick = 5\nmagnitude = 1e-5\n",
        c.tick_s(),
    )
    .expect("faults");
    for mode in [
        PlantMode::Simplified,
        PlantMode::Reference,
        PlantMode::Shadow,
    ] {
        let mut e = Engine::with_faults(&c, mode, &faults);
        // in simplified mode the three actuators are stepped by one bank
        let banked = if mode == PlantMode::Simplified { 3 } else { 0 };
        assert_eq!(e.banked_actuators(), banked, "{mode:?}");
        let samples: Vec<CommandFrame> = (0..35u64)
            .map(|k| {
                let mut s = CommandFrame::default();
                s.header.count = 3;
                s.header.sequence = k + 1;
                for (i, en) in s.entries[..3].iter_mut().enumerate() {
                    en.current_ma = inputs(k as usize * 200, &c).current_ma + i as f64;
                }
                if k % 5 == 0 {
                    s.entries[1].current_ma = f64::NAN;
                }
                if k % 7 == 0 {
                    s.header.count = 4;
                }
                s
            })
            .collect();
        for s in &samples[..5] {
            e.tick(Some(s), false);
        }
        let ticks = if mode == PlantMode::Simplified {
            3500
        } else {
            350
        };
        let (n, checksum) = count(|| {
            let mut acc = 0.0;
            for k in 0..ticks {
                let s = (k % 2 == 0).then(|| &samples[(k / 2) % samples.len()]);
                let o = e.tick(s, k % 11 == 0);
                acc += o.feedback.entries[2].position_m + o.actuators[1].truth.p_head_pa;
            }
            acc
        });
        assert!(checksum.is_finite());
        assert_eq!(n, 0, "{mode:?}: {n} heap allocations in {ticks} ticks");
        assert!(e.counters().commands_rejected > 0, "the reject paths ran");
    }
}

/// The bank of simplified actuators: every lane's inputs and faults set and the whole bank
/// stepped, with leakage faults switching on and off (the bank's list of leaking lanes
/// changes), both valve branches, loads and stops.
#[test]
fn bank_step_allocates_nothing() {
    use ehas_hil::model::bank::SimplifiedBank;
    let c = cfg(&[]);
    let n = 64;
    let params = vec![c.actuators[0].params.clone(); n];
    let mut bank = SimplifiedBank::new(&params).expect("eligible");
    let dt = c.tick_s();
    let step = |bank: &mut SimplifiedBank, k: usize| {
        for i in 0..n {
            let mut u = inputs(k + 37 * i, &c);
            u.current_ma *= 1.0 + 0.01 * i as f64;
            bank.set_inputs(i, &u);
            let f = PlantFaults {
                extra_leak_internal_m3_s_pa: if (k / 50 + i).is_multiple_of(3) {
                    3e-12
                } else {
                    0.0
                },
                valve_gain_factor: if (k / 70 + i).is_multiple_of(4) {
                    0.6
                } else {
                    1.0
                },
                ..PlantFaults::default()
            };
            bank.set_faults(i, &f);
        }
        bank.step(dt);
    };
    step(&mut bank, 0);
    let (allocs, acc) = count(|| {
        let mut acc = 0.0;
        for k in 1..4000 {
            step(&mut bank, k);
            acc += bank.outputs(k % n).position_m;
        }
        acc
    });
    assert!(acc.is_finite());
    assert_eq!(allocs, 0, "bank: {allocs} heap allocations");
    assert!((0..n).any(|i| bank.outputs(i).q_leak_internal_m3_s != 0.0));
}

fn lines_cfg(sets: &[&str]) -> HilConfig {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel-lines.toml");
    HilConfig::load(&path, &sets).unwrap()
}

/// The line model (`moc_lines`): lossless, laminar and turbulent friction; the input sequence
/// closes the valve from motion, so the vapour cavities open and collapse during the count.
#[test]
fn lines_step_allocates_nothing() {
    for sets in [
        &[][..],
        &[
            "lines.friction=\"laminar\"",
            "lines.kinematic_viscosity_m2_s=2e-6",
        ][..],
        &[
            "lines.friction=\"turbulent\"",
            "lines.darcy_friction_factor=0.03",
        ][..],
    ] {
        let c = lines_cfg(sets);
        let mut p = AnyPlant::new(ModelKind::Reference, &c.actuators[0].params);
        assert!(matches!(p, AnyPlant::Lines(_)));
        assert_step_allocates_nothing(&mut p, &c, "lines", 1_200);
        if let AnyPlant::Lines(m) = &p {
            assert!(m.reaches() > 300);
        }
    }
}

/// The engine's tick of the rig with a line actuator, in every mode (shadow: the lumped
/// reference beside the line model).
#[test]
fn engine_tick_with_lines_allocates_nothing() {
    use ehas_hil::rt::engine::{Engine, PlantMode};
    use ehas_hil::wire::CommandFrame;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/rigs/gt-fuel-lines.toml");
    let c = HilConfig::load(&path, &[]).expect("rig");
    for mode in [
        PlantMode::Simplified,
        PlantMode::Reference,
        PlantMode::Shadow,
    ] {
        let mut e = Engine::new(&c, mode);
        let mut s = CommandFrame::default();
        s.header.count = 2;
        for k in 0..5u64 {
            s.header.sequence = k + 1;
            e.tick(Some(&s), false);
        }
        let (n, checksum) = count(|| {
            let mut acc = 0.0;
            for k in 0..300u64 {
                s.header.sequence = k + 10;
                for en in s.entries[..2].iter_mut() {
                    en.current_ma = inputs(k as usize * 20, &c).current_ma;
                }
                let o = e.tick(Some(&s), false);
                acc += o.feedback.entries[1].position_m;
            }
            acc
        });
        assert!(checksum.is_finite());
        assert_eq!(n, 0, "{mode:?}: {n} heap allocations");
    }
}

/// The rudder servo (seed 001), both forms: lever steps both ways, into the stops, a surface
/// load and a supply change, with a plant fault active, so every branch of `step` runs.
#[test]
fn rudder_step_allocates_nothing() {
    use ehas_hil::model::PlantOutputs;
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/rudder-servo-skydrol-ld4.toml");
    let c = HilConfig::load(&path, &[]).expect("rudder set");
    let p = &c.actuators[0].params;
    let faults = PlantFaults {
        extra_leak_internal_m3_s_pa: 1e-13,
        friction_factor: 1.5,
        ..PlantFaults::default()
    };
    for kind in [ModelKind::Simplified, ModelKind::Reference] {
        let mut m = AnyPlant::new(kind, p);
        m.set_faults(&faults);
        let mut u = PlantInputs::at_rest(p);
        m.reset(&InitialState::at(0.5 * p.stroke_m), &u);
        let ticks = 1200;
        let (n, last): (u64, PlantOutputs) = count(|| {
            let mut o = PlantOutputs::default();
            for k in 0..ticks {
                u.lever_input_m = [0.3, -0.05, -0.3, 0.02][(k / 300) % 4];
                u.load_n = if k % 500 < 250 { 0.0 } else { 800.0 };
                u.supply_pa = p.supply_pa * if k % 900 < 450 { 1.0 } else { 0.7 };
                o = m.step(&u, c.tick_s());
            }
            o
        });
        assert!(last.position_m.is_finite());
        assert_eq!(n, 0, "rudder {}: {n} heap allocations", kind.as_str());
    }
}

/// The on/off valve actuator (seed 003): raw bits, PWM descriptors that change mid-period and
/// re-anchor, float, the valve faults, both integrators.
#[test]
fn onoff_step_allocates_nothing() {
    use ehas_hil::model::PwmCommand;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/onoff-pwm.toml");
    for sets in [vec![], vec!["simulation.integrator=\"euler\"".to_string()]] {
        let c = HilConfig::load(&path, &sets).expect("onoff-pwm");
        let p = &c.actuators[0].params;
        let mut m = AnyPlant::new(ModelKind::Reference, p);
        m.reset(&InitialState::at(0.075), &PlantInputs::at_rest(p));
        let input = |k: usize| PlantInputs {
            valve_bits: [1, 0, 2, 3][(k / 37) % 4],
            pwm: (k % 400 >= 200).then_some(PwmCommand {
                duty: 0.1 + 0.8 * ((k / 13) % 7) as f64 / 7.0,
                hz: [33.0, 50.0, 120.0][(k / 90) % 3],
                direction: [1, -1, 0, 2][(k / 51) % 4],
                phase: 0.25 * ((k / 150) % 2) as f64,
            }),
            load_n: if k % 700 < 350 { 0.0 } else { 300.0 },
            ..PlantInputs::at_rest(p)
        };
        let mut faults = PlantFaults::default();
        for k in 0..10 {
            m.step(&input(k), c.tick_s());
        }
        let (n, acc) = count(|| {
            let mut acc = 0.0;
            for k in 0..4000 {
                faults.on_off.weakness[0] = if k % 1000 < 500 { 0.0 } else { 0.3 };
                faults.on_off.stuck_open[1] = k % 1500 > 1400;
                faults.on_off.extra_delay_s[0] = if k % 800 < 400 { 0.0 } else { 3e-3 };
                faults.on_off.supply_sag_pa = if k % 900 < 450 { 0.0 } else { 2e5 };
                m.set_faults(&faults);
                let o = m.step(&input(k), c.tick_s());
                acc += o.position_m + o.valve_opening_1;
            }
            acc
        });
        assert!(acc.is_finite());
        assert_eq!(n, 0, "onoff {sets:?}: {n} heap allocations in 4000 steps");
    }
}
