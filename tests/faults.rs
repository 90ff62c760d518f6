//! Fault injection: every fault kind moves the feedback the expected way, sensor faults leave
//! the truth alone, everything is deterministic, and schedule files load or fail clearly.

use std::path::Path;

use ehas_hil::config::ConfigError;
use ehas_hil::faults::*;
use ehas_hil::model::{
    AnyPlant, InitialState, ModelKind, Params, Plant, PlantInputs, PlantOutputs,
};

#[path = "common/setup.rs"]
mod setup;
use setup::{gt_fuel, inputs};

const MODELS: [ModelKind; 2] = [ModelKind::Simplified, ModelKind::Reference];

/// A run: the plant's true outputs and the sensor readings of every tick, and the masks.
struct Run {
    truth: Vec<PlantOutputs>,
    read: Vec<SensorReadings>,
    mask: Vec<u64>,
}

/// Runs `kind` from `x0` at rest for `ticks` ticks with inputs `inp(tick)` and `schedule`.
fn run_with(
    p: &Params,
    kind: ModelKind,
    schedule: &FaultSchedule,
    x0: f64,
    ticks: u64,
    inp: impl Fn(u64) -> PlantInputs,
) -> Run {
    let mut plant = AnyPlant::new(kind, p);
    plant.reset(
        &InitialState {
            position_m: x0,
            p_head_pa: None,
            p_rod_pa: None,
        },
        &inp(0),
    );
    let mut inj = FaultInjector::new(schedule, p.tick_s);
    let mut r = Run {
        truth: Vec::new(),
        read: Vec::new(),
        mask: Vec::new(),
    };
    for t in 0..ticks {
        let f = inj.plant_faults(t);
        plant.set_faults(&f);
        let out = plant.step(&inp(t), p.tick_s);
        r.read.push(inj.sensors(t, &out));
        r.truth.push(out);
        r.mask.push(inj.active_mask());
    }
    r
}

fn run(p: &Params, kind: ModelKind, schedule: &FaultSchedule, current: f64, load: f64) -> Run {
    // 80 ms from 10 mm: steady extension at +5 mA well before the stop.
    run_with(p, kind, schedule, 0.01, 80, |_| inputs(p, current, load))
}

fn one(kind: FaultKind, start_tick: u64, magnitude: f64) -> FaultSchedule {
    FaultSchedule::new(0, vec![FaultEvent::new(kind, start_tick, magnitude)]).expect("valid")
}

fn plant(k: PlantFault) -> FaultKind {
    FaultKind::Plant(k)
}

/// `PH + r^2 PR - K1` (extending branch) of the last tick's true pressures.
fn residual(p: &Params, o: &PlantOutputs) -> f64 {
    let r2 = (p.area_head_m2 / p.area_rod_m2).powi(2);
    o.p_head_pa + r2 * o.p_rod_pa - (o.supply_pa + r2 * o.return_pa)
}

fn last(r: &Run) -> &PlantOutputs {
    r.truth.last().expect("ran")
}

// ---------------------------------------------------------------- plant faults

/// `plant_faults_fresh` says `false` exactly when it returns the previous call's value again
/// (the banked engine then leaves the lane's faults as they are): at the first call, at an
/// event's start, every tick of its ramp, at its end, at a tick before the cached span, and
/// at the first call after a swap, it says `true`.
#[test]
fn plant_faults_are_fresh_exactly_when_they_may_change() {
    let ramped = FaultEvent {
        end_tick: Some(40),
        ramp_ticks: 5,
        ..FaultEvent::new(plant(PlantFault::SupplyDrop), 20, 1e6)
    };
    let schedule = FaultSchedule::new(0, vec![ramped]).expect("valid");
    let mut inj = FaultInjector::new(&schedule, 1e-3);
    let mut last: Option<ehas_hil::model::PlantFaults> = None;
    let mut fresh_at = Vec::new();
    for tick in 0..50 {
        let (f, fresh) = inj.plant_faults_fresh(tick);
        if !fresh {
            let prev = last.expect("a first call is fresh");
            assert_eq!(format!("{f:?}"), format!("{prev:?}"), "tick {tick}");
        }
        if fresh {
            fresh_at.push(tick);
        }
        last = Some(f);
    }
    // the start, the ramp's ticks up to full magnitude, the end
    assert_eq!(fresh_at, [0, 20, 21, 22, 23, 24, 25, 40]);
    // a tick before the cached span is evaluated again
    assert!(inj.plant_faults_fresh(30).1);
    assert!(!inj.plant_faults_fresh(31).1);
    // a swapped-in injector's first faults are fresh, even evaluated before the swap
    let mut next = FaultInjector::new(&schedule, 1e-3);
    let _ = next.plant_faults(32);
    assert!(!next.plant_faults_fresh(32).1);
    inj.swap_in(&mut next);
    assert!(inj.plant_faults_fresh(32).1);
    assert!(!inj.plant_faults_fresh(33).1);
}

#[test]
fn internal_leak_shifts_the_pressure_residual_and_slows_a_loaded_extension() {
    let p = gt_fuel();
    let leak = one(plant(PlantFault::InternalLeakage), 0, 5e-12);
    for m in MODELS {
        // 3 kN opposing: PH > PR, the leak runs head -> rod and robs the extension.
        let h = run(&p, m, &FaultSchedule::empty(), 5.0, 3000.0);
        let f = run(&p, m, &leak, 5.0, 3000.0);
        let (vh, vf) = (last(&h).velocity_m_s, last(&f).velocity_m_s);
        assert!(vf < 0.9 * vh, "{m:?}: loaded extension {vh} -> {vf}");
        assert!(
            residual(&p, last(&h)).abs() < 1e3,
            "{m:?}: healthy residual"
        );
        let rf = residual(&p, last(&f));
        assert!(rf > 5e5, "{m:?}: leaky residual {rf} Pa");
        assert!(last(&f).q_leak_internal_m3_s > 0.0);
        // No load: PR > PH, the leak runs rod -> head; the residual goes negative.
        let h0 = run(&p, m, &FaultSchedule::empty(), 5.0, 0.0);
        let f0 = run(&p, m, &leak, 5.0, 0.0);
        let rf0 = residual(&p, last(&f0));
        assert!(rf0 < -2e5, "{m:?}: no-load leaky residual {rf0}");
        assert!(residual(&p, last(&h0)).abs() < 1e3);
        assert!(last(&f0).q_leak_internal_m3_s < 0.0);
        assert_eq!(f.mask[0], FAULT_INTERNAL_LEAKAGE);
    }
}

#[test]
fn internal_leak_file_is_visible_in_the_simplified_pressure_relation() {
    let p = gt_fuel();
    assert!(p.simplified_leakage);
    let s = FaultSchedule::load(Path::new("hil-config/faults/internal-leak.toml"), p.tick_s)
        .expect("loads");
    assert_eq!(s.events()[0].start_tick, 200);
    let r = run_with(&p, ModelKind::Simplified, &s, 0.005, 300, |_| {
        inputs(&p, 5.0, 0.0)
    });
    let before = residual(&p, &r.truth[190]);
    let after = residual(&p, &r.truth[290]);
    assert!(before.abs() < 1.0, "healthy residual {before}");
    assert!(
        (after - -2.22e5).abs() < 0.1e5,
        "leaky residual {after} Pa, documented as -2.2 bar"
    );
    assert_eq!(r.mask[199], 0);
    assert_eq!(r.mask[200], FAULT_INTERNAL_LEAKAGE);
}

#[test]
fn external_leak_slows_the_extension() {
    let p = gt_fuel();
    let leak = one(plant(PlantFault::ExternalLeakage), 0, 1e-11);
    for m in MODELS {
        let h = run(&p, m, &FaultSchedule::empty(), 5.0, 0.0);
        let f = run(&p, m, &leak, 5.0, 0.0);
        let (vh, vf) = (last(&h).velocity_m_s, last(&f).velocity_m_s);
        assert!(vf < 0.95 * vh, "{m:?}: {vh} -> {vf}");
        assert_eq!(f.mask[0], FAULT_EXTERNAL_LEAKAGE);
        assert!(residual(&p, last(&f)).abs() > 1e5, "{m:?}: residual");
    }
}

#[test]
fn valve_gain_loss_slows_the_piston_in_proportion() {
    let p = gt_fuel();
    let clog = one(plant(PlantFault::ValveGainLoss), 0, 0.5);
    for m in MODELS {
        let h = run(&p, m, &FaultSchedule::empty(), 5.0, 0.0);
        let f = run(&p, m, &clog, 5.0, 0.0);
        let ratio = last(&f).velocity_m_s / last(&h).velocity_m_s;
        assert!((0.45..0.55).contains(&ratio), "{m:?}: speed ratio {ratio}");
        assert_eq!(f.mask[10], FAULT_VALVE_GAIN_LOSS);
    }
}

#[test]
fn null_bias_drift_moves_a_zero_current_piston() {
    let p = gt_fuel();
    for m in MODELS {
        let h = run(&p, m, &FaultSchedule::empty(), 0.0, 0.0);
        assert!(
            (last(&h).position_m - 0.01).abs() < 1e-6,
            "{m:?}: healthy at rest"
        );
        for bias in [1.0, -1.0] {
            let f = run(
                &p,
                m,
                &one(plant(PlantFault::NullBiasDrift), 0, bias),
                0.0,
                0.0,
            );
            let moved = last(&f).position_m - 0.01;
            assert!(moved * bias > 1e-3, "{m:?}: bias {bias} mA moved {moved} m");
            assert_eq!(last(&f).current_cmd_ma, bias);
        }
    }
}

#[test]
fn friction_growth_slows_the_piston() {
    let p = gt_fuel();
    let fr = one(plant(PlantFault::FrictionGrowth), 0, 4.0);
    for m in MODELS {
        let h = run(&p, m, &FaultSchedule::empty(), 5.0, 0.0);
        let f = run(&p, m, &fr, 5.0, 0.0);
        let (vh, vf) = (last(&h).velocity_m_s, last(&f).velocity_m_s);
        assert!(vf < 0.98 * vh, "{m:?}: {vh} -> {vf}");
    }
}

#[test]
fn supply_drop_lowers_ps_and_the_speed() {
    let p = gt_fuel();
    let drop = one(plant(PlantFault::SupplyDrop), 0, 2e6);
    for m in MODELS {
        let h = run(&p, m, &FaultSchedule::empty(), 5.0, 0.0);
        let f = run(&p, m, &drop, 5.0, 0.0);
        assert_eq!(last(&f).supply_pa, p.supply_pa - 2e6);
        let (vh, vf) = (last(&h).velocity_m_s, last(&f).velocity_m_s);
        assert!(vf < 0.9 * vh, "{m:?}: {vh} -> {vf}");
        // K1 follows the dropped Ps: the relation still holds on the applied pressures, but
        // not on the nominal supply an FDL expects.
        let r2 = (p.area_head_m2 / p.area_rod_m2).powi(2);
        let o = last(&f);
        let nominal = o.p_head_pa + r2 * o.p_rod_pa - (p.supply_pa + r2 * o.return_pa);
        assert!(
            nominal < -1.5e6,
            "{m:?}: residual against nominal Ps {nominal}"
        );
    }
}

#[test]
fn backlash_reading_lags_by_half_the_width_on_reversal() {
    let w = 1e-3;
    let s = one(plant(PlantFault::Backlash), 0, w);
    let mut inj = FaultInjector::new(&s, 1e-3);
    let truth = |x: f64| PlantOutputs {
        position_m: x,
        p_head_pa: 2e6,
        p_rod_pa: 3e6,
        ..PlantOutputs::default()
    };
    // Up from 10 mm to 20 mm in 10 um steps, then down to 10 mm.
    let mut t = 0;
    let mut step = |inj: &mut FaultInjector, x: f64| {
        let r = inj.sensors(t, &truth(x));
        t += 1;
        assert_eq!(r.p_head_pa, 2e6);
        r.position_m
    };
    let mut x = 0.01;
    assert_eq!(step(&mut inj, x), 0.01, "starts centred on the truth");
    for _ in 0..1000 {
        x += 1e-5;
        let y = step(&mut inj, x);
        if x > 0.0106 {
            assert!((x - y - w / 2.0).abs() < 1e-12, "rising: {x} read {y}");
        }
    }
    let top = step(&mut inj, x);
    // Reversal: the reading holds while the truth crosses the play ...
    let mut fell = 0.0;
    while fell < w - 2e-5 {
        x -= 1e-5;
        fell += 1e-5;
        assert_eq!(step(&mut inj, x), top, "inside the play after {fell} m");
    }
    // ... then follows half the width above it.
    for _ in 0..100 {
        x -= 1e-5;
        let y = step(&mut inj, x);
        if fell > w + 2e-5 {
            assert!((y - x - w / 2.0).abs() < 1e-12, "falling: {x} read {y}");
        }
        fell += 1e-5;
    }
    assert_eq!(inj.active_mask(), FAULT_BACKLASH);
    // The plant never sees backlash.
    assert_eq!(inj.plant_faults(5), ehas_hil::model::PlantFaults::default());
}

#[test]
fn backlash_on_a_reversing_plant() {
    let p = gt_fuel();
    let w = 5e-4;
    let s = one(plant(PlantFault::Backlash), 0, w);
    let h = run_with(&p, ModelKind::Simplified, &s, 0.02, 200, |t| {
        inputs(&p, if t < 100 { 5.0 } else { -5.0 }, 0.0)
    });
    // Steady extension: the LVDT reads half the play short.
    let lag = h.truth[90].position_m - h.read[90].position_m;
    assert!((lag - w / 2.0).abs() < 1e-12, "extending lag {lag}");
    // Steady retraction: half the play long.
    let lead = h.read[199].position_m - h.truth[199].position_m;
    assert!((lead - w / 2.0).abs() < 1e-12, "retracting offset {lead}");
}

// ---------------------------------------------------------------- sensor faults

fn sensor(t: SensorTarget, f: SensorFault) -> FaultKind {
    FaultKind::Sensor(t, f)
}

fn value(r: &SensorReadings, t: SensorTarget) -> f64 {
    match t {
        SensorTarget::Lvdt => r.position_m,
        SensorTarget::PressureHead => r.p_head_pa,
        SensorTarget::PressureRod => r.p_rod_pa,
    }
}

fn true_value(o: &PlantOutputs, t: SensorTarget) -> f64 {
    value(&SensorReadings::truth(o), t)
}

/// A typical magnitude per sensor (LVDT in m, transducers in Pa).
fn scale(t: SensorTarget) -> f64 {
    match t {
        SensorTarget::Lvdt => 1e-3,
        _ => 1e5,
    }
}

/// Runs the simplified model healthy and with `s`; asserts the truth is bit-identical and the
/// other two sensors untouched; returns (healthy run, faulted run).
fn sensor_run(p: &Params, s: &FaultSchedule, target: SensorTarget) -> (Run, Run) {
    let h = run_with(
        p,
        ModelKind::Simplified,
        &FaultSchedule::empty(),
        0.01,
        100,
        |_| inputs(p, 5.0, 0.0),
    );
    let f = run_with(p, ModelKind::Simplified, s, 0.01, 100, |_| {
        inputs(p, 5.0, 0.0)
    });
    for (a, b) in h.truth.iter().zip(&f.truth) {
        assert_eq!(
            format!("{a:?}"),
            format!("{b:?}"),
            "sensor fault changed the truth"
        );
    }
    for (i, (o, r)) in f.truth.iter().zip(&f.read).enumerate() {
        for other in SensorTarget::ALL {
            if other != target {
                assert_eq!(value(r, other), true_value(o, other), "tick {i} {other:?}");
            }
        }
    }
    (h, f)
}

#[test]
fn sensor_bias_offsets_the_reading() {
    let p = gt_fuel();
    for t in SensorTarget::ALL {
        let b = 2.0 * scale(t);
        let (_, f) = sensor_run(&p, &one(sensor(t, SensorFault::Bias), 20, b), t);
        for (i, (o, r)) in f.truth.iter().zip(&f.read).enumerate() {
            let expect = true_value(o, t) + if i >= 20 { b } else { 0.0 };
            assert_eq!(value(r, t), expect, "{t:?} tick {i}");
        }
        assert_eq!(f.mask[19], 0);
        assert_eq!(f.mask[20], sensor(t, SensorFault::Bias).bit());
    }
}

#[test]
fn sensor_bias_ramps_in_linearly() {
    let p = gt_fuel();
    let mut ev = FaultEvent::new(
        sensor(SensorTarget::PressureRod, SensorFault::Bias),
        10,
        1e5,
    );
    ev.ramp_ticks = 40;
    let s = FaultSchedule::new(0, vec![ev]).expect("valid");
    let (_, f) = sensor_run(&p, &s, SensorTarget::PressureRod);
    let off = |i: usize| f.read[i].p_rod_pa - f.truth[i].p_rod_pa;
    assert_eq!(off(10), 0.0);
    assert!((off(30) - 0.5e5).abs() < 1e-6, "half-way {}", off(30));
    assert!((off(50) - 1e5).abs() < 1e-6);
    assert!((off(90) - 1e5).abs() < 1e-6);
}

#[test]
fn sensor_drift_grows_at_its_rate() {
    let p = gt_fuel();
    for t in SensorTarget::ALL {
        let rate = scale(t); // per second
        let (_, f) = sensor_run(&p, &one(sensor(t, SensorFault::Drift), 10, rate), t);
        for (i, (o, r)) in f.truth.iter().zip(&f.read).enumerate() {
            let expect = if i >= 10 {
                rate * (i - 10) as f64 * p.tick_s
            } else {
                0.0
            };
            let got = value(r, t) - true_value(o, t);
            assert!(
                (got - expect).abs() <= 1e-9 * scale(t),
                "{t:?} tick {i}: {got}"
            );
        }
        let end = value(&f.read[99], t) - true_value(&f.truth[99], t);
        assert!((end - 0.089 * rate).abs() < 1e-9 * scale(t));
    }
}

#[test]
fn sensor_gain_error_scales_the_reading() {
    let p = gt_fuel();
    for t in SensorTarget::ALL {
        let (_, f) = sensor_run(&p, &one(sensor(t, SensorFault::GainError), 0, 0.05), t);
        for (o, r) in f.truth.iter().zip(&f.read) {
            assert_eq!(value(r, t), true_value(o, t) * 1.05);
        }
    }
}

#[test]
fn sensor_noise_has_the_given_standard_deviation() {
    let p = gt_fuel();
    for t in SensorTarget::ALL {
        let sd = scale(t);
        let s = one(sensor(t, SensorFault::Noise), 0, sd);
        let (_, f) = sensor_run(&p, &s, t);
        assert!(f
            .truth
            .iter()
            .zip(&f.read)
            .all(|(o, r)| value(r, t) != true_value(o, t)));
        // Statistics on a long synthetic run (cheap: no plant).
        let mut inj = FaultInjector::new(&s, p.tick_s);
        let o = f.truth[50];
        let n = 40_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for tick in 0..n {
            let e = value(&inj.sensors(tick, &o), t) - true_value(&o, t);
            sum += e;
            sum2 += e * e;
        }
        let mean = sum / n as f64;
        let std = (sum2 / n as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 0.02 * sd, "{t:?}: mean {mean}");
        assert!((std / sd - 1.0).abs() < 0.02, "{t:?}: std {std}");
    }
}

#[test]
fn sensor_stuck_at_holds_the_onset_reading_or_a_value() {
    let p = gt_fuel();
    for t in SensorTarget::ALL {
        // Hold the onset reading (bias active too: the hold includes it).
        let mut hold = FaultEvent::new(sensor(t, SensorFault::StuckAt), 30, 0.0);
        hold.hold_at_onset = true;
        hold.end_tick = Some(60);
        let bias = FaultEvent::new(sensor(t, SensorFault::Bias), 0, scale(t));
        let s = FaultSchedule::new(0, vec![bias, hold]).expect("valid");
        let (_, f) = sensor_run(&p, &s, t);
        let onset = true_value(&f.truth[30], t) + scale(t);
        for i in 30..60 {
            assert_eq!(value(&f.read[i], t), onset, "{t:?} held at tick {i}");
        }
        assert_eq!(
            value(&f.read[60], t),
            true_value(&f.truth[60], t) + scale(t)
        );
        if t == SensorTarget::Lvdt {
            assert!(
                f.truth[59].position_m > f.truth[30].position_m + 1e-3,
                "piston moved"
            );
        }
        // A given value.
        let (_, g) = sensor_run(&p, &one(sensor(t, SensorFault::StuckAt), 40, 1.25), t);
        assert!(g.read[40..].iter().all(|r| value(r, t) == 1.25));
        assert_eq!(g.mask[40], sensor(t, SensorFault::StuckAt).bit());
    }
}

#[test]
fn sensor_drop_out_reads_zero_or_the_given_value() {
    let p = gt_fuel();
    for t in SensorTarget::ALL {
        let mut ev = FaultEvent::new(sensor(t, SensorFault::DropOut), 25, 0.0);
        ev.end_tick = Some(50);
        let noise = FaultEvent::new(sensor(t, SensorFault::Noise), 0, scale(t));
        let s = FaultSchedule::new(9, vec![noise, ev]).expect("valid");
        let (_, f) = sensor_run(&p, &s, t);
        for (i, r) in f.read.iter().enumerate() {
            let v = value(r, t);
            if (25..50).contains(&i) {
                assert_eq!(v.to_bits(), 0.0f64.to_bits(), "{t:?} tick {i}");
            } else {
                assert_ne!(v, 0.0);
            }
        }
        let (_, g) = sensor_run(&p, &one(sensor(t, SensorFault::DropOut), 0, -7.5), t);
        assert!(g.read.iter().all(|r| value(r, t) == -7.5));
    }
}

// ---------------------------------------------------------------- determinism, mask, swap

fn every_kind(seed: u64) -> FaultSchedule {
    let mut events = Vec::new();
    let mags = |k: FaultKind| match k {
        FaultKind::Plant(PlantFault::InternalLeakage) => 2e-12,
        FaultKind::Plant(PlantFault::ExternalLeakage) => 1e-12,
        FaultKind::Plant(PlantFault::ValveGainLoss) => 0.2,
        FaultKind::Plant(PlantFault::NullBiasDrift) => 0.3,
        FaultKind::Plant(PlantFault::FrictionGrowth) => 1.0,
        FaultKind::Plant(PlantFault::Backlash) => 2e-4,
        FaultKind::Plant(PlantFault::SupplyDrop) => 5e5,
        FaultKind::Plant(PlantFault::PilotContamination) => 0.5,
        FaultKind::Plant(PlantFault::HysteresisGrowth) => 0.1,
        FaultKind::Plant(PlantFault::TorqueMotorNoise) => 0.05,
        // the on/off valve faults (seed 003); a proportional plant ignores them
        FaultKind::Plant(PlantFault::Valve1SlowPoppet | PlantFault::Valve2SlowPoppet) => 2e-3,
        FaultKind::Plant(PlantFault::Valve1WeakCoil | PlantFault::Valve2WeakCoil) => 0.3,
        FaultKind::Plant(PlantFault::SupplySag) => 2e5,
        FaultKind::Plant(_) => 1.0,
        FaultKind::Sensor(t, SensorFault::GainError) => 0.01 * scale(t) / scale(t),
        FaultKind::Sensor(t, _) => 0.1 * scale(t),
    };
    for (i, k) in FaultKind::all().enumerate() {
        let mut ev = FaultEvent::new(k, 3 * i as u64, mags(k));
        ev.end_tick = Some(3 * i as u64 + 150);
        if !matches!(
            k,
            FaultKind::Sensor(_, SensorFault::StuckAt | SensorFault::DropOut)
        ) {
            ev.ramp_ticks = 20;
        }
        if matches!(k, FaultKind::Sensor(_, SensorFault::StuckAt)) {
            ev.hold_at_onset = i % 2 == 0;
        }
        events.push(ev);
    }
    FaultSchedule::new(seed, events).expect("valid")
}

fn bits(r: &Run) -> Vec<u64> {
    r.read
        .iter()
        .flat_map(|x| [x.position_m, x.p_head_pa, x.p_rod_pa])
        .chain(
            r.truth
                .iter()
                .flat_map(|o| [o.position_m, o.velocity_m_s, o.p_head_pa]),
        )
        .map(f64::to_bits)
        .chain(r.mask.iter().copied())
        .collect()
}

#[test]
fn same_schedule_same_bits_noise_included() {
    let p = gt_fuel();
    let s = every_kind(1234);
    let inp = |t: u64| inputs(&p, if t < 120 { 4.0 } else { -4.0 }, 500.0);
    for m in MODELS {
        let ticks = if m == ModelKind::Reference { 150 } else { 250 };
        let a = run_with(&p, m, &s, 0.02, ticks, inp);
        let b = run_with(&p, m, &s, 0.02, ticks, inp);
        assert_eq!(bits(&a), bits(&b), "{m:?}");
        // Through TOML and back: the same.
        let back = FaultSchedule::from_toml_str("rt.toml", &s.to_toml(), p.tick_s).expect("ok");
        let c = run_with(&p, m, &back, 0.02, ticks, inp);
        assert_eq!(bits(&a), bits(&c), "{m:?} after to_toml");
        // Another seed: other noise.
        let d = run_with(&p, m, &every_kind(1235), 0.02, ticks, inp);
        assert_ne!(bits(&a), bits(&d));
    }
}

#[test]
fn noise_is_a_function_of_the_tick_not_of_history() {
    let s = every_kind(99);
    let o = PlantOutputs {
        position_m: 0.02,
        p_head_pa: 2e6,
        p_rod_pa: 3e6,
        ..PlantOutputs::default()
    };
    let noise_only = FaultSchedule::new(
        99,
        s.events()
            .iter()
            .copied()
            .filter(|e| matches!(e.kind, FaultKind::Sensor(_, SensorFault::Noise)))
            .collect(),
    )
    .expect("valid");
    let mut a = FaultInjector::new(&noise_only, 1e-3);
    let mut b = FaultInjector::new(&noise_only, 1e-3);
    let from_start: Vec<_> = (0..200).map(|t| a.sensors(t, &o)).collect();
    for t in (100..200).step_by(7) {
        assert_eq!(b.sensors(t, &o), from_start[t as usize], "tick {t}");
    }
}

/// `plant_faults` reuses its last result while no plant event starts, ramps or ends: what it
/// gives (and the mask) must be what a fresh injector, with nothing to reuse, gives at that
/// tick, bit for bit, in order, out of order and across every start, ramp and end.
#[test]
fn plant_faults_reused_between_changes_are_the_fresh_ones() {
    let s = every_kind(7);
    let mut ev = FaultEvent::new(plant(PlantFault::InternalLeakage), 40, 3e-12);
    ev.end_tick = Some(45);
    let mut events = s.events().to_vec();
    events.push(ev);
    events.push(FaultEvent::new(plant(PlantFault::SupplyDrop), 90, 1e5));
    let s = FaultSchedule::new(7, events).expect("valid");
    let plant_bits = || {
        PlantFault::ALL
            .iter()
            .fold(0u64, |m, k| m | FaultKind::Plant(*k).bit())
    };
    let fresh = |t: u64| {
        let mut f = FaultInjector::new(&s, 1e-3);
        let pf = f.plant_faults(t);
        (pf, f.active_mask() & plant_bits())
    };
    let mut inj = FaultInjector::new(&s, 1e-3);
    let ticks: Vec<u64> = (0..260).chain([30, 5, 200, 41, 44, 45, 0, 1000]).collect();
    for t in ticks {
        let got = inj.plant_faults(t);
        let (want, mask) = fresh(t);
        assert_eq!(
            format!("{got:?}"),
            format!("{want:?}"),
            "tick {t}: the same values"
        );
        assert_eq!(
            [
                got.extra_leak_internal_m3_s_pa,
                got.extra_leak_external_m3_s_pa,
                got.valve_gain_factor,
                got.extra_null_bias_ma,
                got.friction_factor,
                got.supply_drop_pa
            ]
            .map(f64::to_bits),
            [
                want.extra_leak_internal_m3_s_pa,
                want.extra_leak_external_m3_s_pa,
                want.valve_gain_factor,
                want.extra_null_bias_ma,
                want.friction_factor,
                want.supply_drop_pa
            ]
            .map(f64::to_bits),
            "tick {t}"
        );
        assert_eq!(inj.active_mask() & plant_bits(), mask, "tick {t}");
    }
}

#[test]
fn mask_follows_the_schedule() {
    let s = every_kind(5);
    let mut inj = FaultInjector::new(&s, 1e-3);
    let o = PlantOutputs::default();
    assert_eq!(inj.active_mask(), 0);
    for t in 0..300u64 {
        inj.plant_faults(t);
        let m = inj.active_mask();
        inj.sensors(t, &o);
        assert_eq!(m, inj.active_mask());
        assert_eq!(m, inj.mask_at(t));
        for (i, k) in FaultKind::all().enumerate() {
            let on = t >= 3 * i as u64 && t < 3 * i as u64 + 150;
            assert_eq!(m & k.bit() != 0, on, "tick {t} {}", k.name());
        }
    }
    assert_eq!(inj.mask_at(40) & !FAULT_KNOWN_MASK, 0);
}

#[test]
fn swap_in_starts_late_events_at_once_and_returns_the_old_injector() {
    let o = |x: f64| PlantOutputs {
        position_m: x,
        p_head_pa: 2e6,
        p_rod_pa: 3e6,
        ..PlantOutputs::default()
    };
    let w = 1e-3;
    let backlash = one(plant(PlantFault::Backlash), 0, w);
    let mut live = FaultInjector::new(&backlash, 1e-3);
    let mut x = 0.01;
    for t in 0..100 {
        x += 2e-5;
        live.sensors(t, &o(x));
    }
    let before = live.sensors(100, &o(x)).position_m;
    assert!((x - before - w / 2.0).abs() < 1e-12);

    // The non-RT side adds a bias "now" (start in the past) and keeps the backlash.
    let mut s = backlash.clone();
    s.push(FaultEvent::new(
        FaultKind::Sensor(SensorTarget::PressureHead, SensorFault::Bias),
        50,
        1e5,
    ))
    .expect("valid");
    let mut next = FaultInjector::new(&s, 1e-3);
    live.swap_in(&mut next);
    assert_eq!(next.events().count(), 1, "the old injector comes back");
    assert_eq!(live.events().count(), 2);
    let r = live.sensors(101, &o(x));
    assert_eq!(r.position_m, before, "backlash state carried over");
    assert_eq!(r.p_head_pa, 2e6 + 1e5, "late event active at once");
    assert_eq!(
        live.active_mask(),
        FAULT_BACKLASH | FAULT_PRESSURE_HEAD_BIAS
    );

    // Clearing all faults: a healthy injector.
    let mut healthy = FaultInjector::healthy(1e-3);
    live.swap_in(&mut healthy);
    assert_eq!(live.sensors(102, &o(x)).position_m, x);
    assert_eq!(live.active_mask(), 0);
}

#[test]
fn swap_in_keeps_a_stuck_hold() {
    let o = |x: f64| PlantOutputs {
        position_m: x,
        ..PlantOutputs::default()
    };
    let mut ev = FaultEvent::new(
        FaultKind::Sensor(SensorTarget::Lvdt, SensorFault::StuckAt),
        5,
        0.0,
    );
    ev.hold_at_onset = true;
    let s = FaultSchedule::new(0, vec![ev]).expect("valid");
    let mut live = FaultInjector::new(&s, 1e-3);
    for t in 0..10 {
        live.sensors(t, &o(t as f64));
    }
    let mut next = FaultInjector::new(&s, 1e-3);
    live.swap_in(&mut next);
    assert_eq!(live.sensors(10, &o(10.0)).position_m, 5.0);
}

// ---------------------------------------------------------------- files

#[test]
fn every_schedule_file_loads_and_round_trips() {
    let p = gt_fuel();
    let mut n = 0;
    let mut dir: Vec<_> = std::fs::read_dir("hil-config/faults")
        .expect("dir")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    dir.sort();
    for path in dir {
        let s = FaultSchedule::load(&path, p.tick_s)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(!s.is_empty(), "{}", path.display());
        for tick_s in [p.tick_s, 0.25e-3] {
            let back = FaultSchedule::from_toml_str("again.toml", &s.to_toml(), tick_s)
                .unwrap_or_else(|e| panic!("{}: {e}\n{}", path.display(), s.to_toml()));
            assert_eq!(back, s, "{}", path.display());
        }
        n += 1;
    }
    assert!(n >= 4, "only {n} schedule files");
    let all = FaultSchedule::load(Path::new("hil-config/faults/all-kinds.toml"), p.tick_s)
        .expect("loads");
    let mask = all.events().iter().fold(0, |m, e| m | e.kind.bit());
    for k in PlantFault::ALL {
        assert_ne!(mask & FaultKind::Plant(k).bit(), 0, "{k:?} missing");
    }
    for k in SensorFault::ALL {
        assert!(
            SensorTarget::ALL
                .iter()
                .any(|t| mask & FaultKind::Sensor(*t, k).bit() != 0),
            "{k:?} missing"
        );
    }
}

#[test]
fn times_in_seconds_round_to_ticks() {
    let text = r#"
        [[fault]]
        kind = "bias"
        target = "lvdt"
        at_s = 0.0104
        duration_s = 0.002
        ramp_s = 0.001
        magnitude = 1e-4
        [[fault]]
        kind = "supply_drop"
        at_tick = 7
        until_tick = 9
        magnitude = 1e5
        [[fault]]
        kind = "stuck_at"
        target = "pressure_rod"
        at_s = 1
        until_s = 2.5
    "#;
    let s = FaultSchedule::from_toml_str("t.toml", text, 1e-3).expect("ok");
    let e = s.events();
    assert_eq!(
        (e[0].start_tick, e[0].end_tick, e[0].ramp_ticks),
        (10, Some(12), 1)
    );
    assert_eq!((e[1].start_tick, e[1].end_tick), (7, Some(9)));
    assert_eq!((e[2].start_tick, e[2].end_tick), (1000, Some(2500)));
    assert!(e[2].hold_at_onset);
    assert_eq!(s.seed(), 0);
    assert!(FaultSchedule::from_toml_str("e.toml", "", 1e-3)
        .expect("ok")
        .is_empty());
}

fn bad(text: &str) -> String {
    match FaultSchedule::from_toml_str("bad.toml", text, 1e-3) {
        Ok(s) => panic!("accepted {text}: {s:?}"),
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.contains('\n'), "not one line: {msg}");
            assert!(msg.starts_with("bad.toml"), "{msg}");
            msg
        }
    }
}

#[test]
fn bad_schedules_give_one_line_errors_naming_file_key_and_value() {
    let head = "[[fault]]\nkind = \"supply_drop\"\nat_s = 1.0\n";
    let cases: &[(&str, &[&str])] = &[
        (
            "[[fault]]\nkind = \"supply_drop\"\nat_s = 1.0\nmagnitude = 1e5\nmagnitud = 2\n",
            &["fault[0].magnitud", "unknown key"],
        ),
        ("seeds = 3\n", &["seeds", "unknown key"]),
        (
            "[[fault]]\nkind = \"leak\"\nat_s = 1\nmagnitude = 1\n",
            &["fault[0].kind", "\"leak\"", "internal_leakage"],
        ),
        (
            "[[fault]]\nkind = \"supply_drop\"\nat_s = -1.0\nmagnitude = 1e5\n",
            &["fault[0].at_s", "-1", ">= 0"],
        ),
        (
            "[[fault]]\nkind = \"supply_drop\"\nat_tick = -3\nmagnitude = 1e5\n",
            &["fault[0].at_tick", "-3", ">= 0"],
        ),
        (&format!("{head}magnitude = nan\n"), &["fault[0].magnitude", "NaN", "finite"]),
        (&format!("{head}magnitude = -5.0\n"), &["fault[0].magnitude", "-5", ">= 0"]),
        (
            "[[fault]]\nkind = \"valve_gain_loss\"\nat_s = 0\nmagnitude = 1.0\n",
            &["fault[0].magnitude", "= 1", "[0, 1)"],
        ),
        (
            "[[fault]]\nkind = \"valve_gain_loss\"\nat_s = 0\nmagnitude = 1.5\n",
            &["fault[0].magnitude", "1.5", "1 - k_clog"],
        ),
        (
            "[[fault]]\nkind = \"internal_leakage\"\nat_s = 0\nmagnitude = 1e-3\n",
            &["fault[0].magnitude", "0.001", "1e-9"],
        ),
        (
            "[[fault]]\nkind = \"gain_error\"\ntarget = \"lvdt\"\nat_s = 0\nmagnitude = -1\n",
            &["fault[0].magnitude", "-1", "> -1"],
        ),
        (
            "[[fault]]\nkind = \"bias\"\nat_s = 0\nmagnitude = 1\n",
            &["fault[0].target", "missing"],
        ),
        (
            "[[fault]]\nkind = \"bias\"\ntarget = \"lvdt2\"\nat_s = 0\nmagnitude = 1\n",
            &["fault[0].target", "\"lvdt2\"", "pressure_head"],
        ),
        (
            &format!("{head}target = \"lvdt\"\nmagnitude = 1\n"),
            &["fault[0].target", "plant fault"],
        ),
        (
            "[[fault]]\nkind = \"supply_drop\"\nmagnitude = 1\n",
            &["fault[0].at_s", "missing", "at_tick"],
        ),
        (
            &format!("{head}at_tick = 3\nmagnitude = 1\n"),
            &["fault[0].at_tick = 3", "only one of at_s, at_tick"],
        ),
        (
            &format!("{head}until_s = 0.5\nmagnitude = 1\n"),
            &["fault[0].until_s = 0.5 (tick 500)", "after the start (tick 1000)"],
        ),
        (
            &format!("{head}duration_s = 1\nuntil_s = 3\nmagnitude = 1\n"),
            &["fault[0].until_s", "only one of"],
        ),
        (
            &format!("{head}duration_s = 0.0001\nmagnitude = 1\n"),
            &["fault[0].duration_s = 0.0001 (0 ticks)", "at least one tick"],
        ),
        (&format!("{head}\n"), &["fault[0].magnitude", "missing"]),
        (
            &format!("{head}magnitude = \"big\"\n"),
            &["fault[0].magnitude", "\"big\"", "number"],
        ),
        (
            "[[fault]]\nkind = \"stuck_at\"\ntarget = \"lvdt\"\nat_s = 0\nramp_s = 1\n",
            &["fault[0].ramp_s = 1", "stuck_at"],
        ),
        ("seed = -1\n", &["seed", "-1", ">= 0"]),
        ("fault = 3\n", &["fault", "3", "[[fault]]"]),
        ("[[fault]\n", &["TOML syntax error"]),
        (
            &format!("{head}magnitude = 1\n[[fault]]\nkind = \"noise\"\ntarget = \"lvdt\"\nat_s = 0\nmagnitude = -1e-5\n"),
            &["fault[1].magnitude", "-0.00001", ">= 0"],
        ),
    ];
    for (text, needles) in cases {
        let msg = bad(text);
        for n in *needles {
            assert!(msg.contains(n), "{msg:?} lacks {n:?}");
        }
    }
    // A bad tick, and a missing file.
    let e = FaultSchedule::from_toml_str("x.toml", "", 0.0).expect_err("tick 0");
    assert!(e.to_string().contains("tick_s"));
    let e = FaultSchedule::load(Path::new("hil-config/faults/nope.toml"), 1e-3).expect_err("io");
    assert!(matches!(e, ConfigError::Io { .. }));
    assert!(e
        .to_string()
        .starts_with("hil-config/faults/nope.toml: cannot read"));
}

#[test]
fn programmatic_events_are_checked_too() {
    let clog = FaultEvent::new(plant(PlantFault::ValveGainLoss), 0, 1.2);
    let e = FaultSchedule::new(0, vec![clog]).expect_err("k_clog >= 1");
    assert!(e.to_string().contains("fault[0].magnitude"), "{e}");
    let mut late = FaultEvent::new(plant(PlantFault::SupplyDrop), 10, 1.0);
    late.end_tick = Some(10);
    assert!(FaultSchedule::new(0, vec![late]).is_err());
    let mut ramped = FaultEvent::new(
        FaultKind::Sensor(SensorTarget::Lvdt, SensorFault::DropOut),
        0,
        0.0,
    );
    ramped.ramp_ticks = 3;
    assert!(FaultSchedule::new(0, vec![ramped]).is_err());
    let mut held = FaultEvent::new(plant(PlantFault::SupplyDrop), 0, 1.0);
    held.hold_at_onset = true;
    assert!(FaultSchedule::new(0, vec![held]).is_err());
    assert!(FaultSchedule::new(u64::MAX, vec![]).is_err());
}

#[test]
fn overlapping_plant_faults_add_up() {
    let s = FaultSchedule::new(
        0,
        vec![
            FaultEvent::new(plant(PlantFault::ValveGainLoss), 0, 0.6),
            FaultEvent::new(plant(PlantFault::ValveGainLoss), 0, 0.7),
            FaultEvent::new(plant(PlantFault::SupplyDrop), 0, 1e5),
            FaultEvent::new(plant(PlantFault::SupplyDrop), 0, 2e5),
            FaultEvent::new(plant(PlantFault::FrictionGrowth), 0, 1.5),
        ],
    )
    .expect("valid");
    let f = FaultInjector::new(&s, 1e-3).plant_faults(0);
    assert_eq!(f.valve_gain_factor, 0.0, "held at 0");
    assert_eq!(f.supply_drop_pa, 3e5);
    assert_eq!(f.friction_factor, 2.5);
}

// ---------------------------------------------------------------- swap and tick cost (item 8)

/// `n` stuck-at holds on the three sensors, active from tick 5, the i-th ending at `end0 + i`.
fn holds(n: usize, end0: u64) -> FaultSchedule {
    let targets = [
        SensorTarget::Lvdt,
        SensorTarget::PressureHead,
        SensorTarget::PressureRod,
    ];
    let events = (0..n)
        .map(|i| {
            let mut ev = FaultEvent::new(sensor(targets[i % 3], SensorFault::StuckAt), 5, 0.0);
            ev.hold_at_onset = true;
            ev.end_tick = Some(end0 + i as u64);
            ev
        })
        .collect();
    FaultSchedule::new(1, events).expect("valid")
}

fn moving(x: f64) -> PlantOutputs {
    PlantOutputs {
        position_m: x,
        p_head_pa: 2e6 + x,
        p_rod_pa: 3e6 + x,
        ..PlantOutputs::default()
    }
}

#[test]
fn swap_in_at_max_events_is_linear_not_quadratic() {
    // The old swap searched the old injector's events for each new hold: 1024 x 1024 event
    // comparisons on the real-time thread. Now one merge of two sorted lists.
    let n = MAX_EVENTS;
    let mut live = FaultInjector::new(&holds(n, 1 << 30), 1e-3);
    for t in 0..10 {
        live.sensors(t, &moving(t as f64));
    }
    // no hold in common: nothing carries over
    let mut other = FaultInjector::new(&holds(n, (1 << 30) + 5_000), 1e-3);
    live.swap_in(&mut other);
    let bound = 2 * (2 * n as u32);
    assert!(
        live.swap_work() <= bound,
        "{} entries examined for {n} + {n} holds",
        live.swap_work()
    );
    let r = live.sensors(10, &moving(10.0));
    assert_eq!(
        r.position_m, 10.0,
        "a fresh hold latches the current reading"
    );

    // the same schedule again: every hold carries its value over, in linear work too
    let mut same = FaultInjector::new(&holds(n, (1 << 30) + 5_000), 1e-3);
    live.swap_in(&mut same);
    assert!(live.swap_work() <= bound, "{}", live.swap_work());
    let r = live.sensors(11, &moving(11.0));
    assert_eq!(
        (r.position_m, r.p_head_pa, r.p_rod_pa),
        (10.0, 2e6 + 10.0, 3e6 + 10.0),
        "held values carried over"
    );
}

#[test]
fn swap_in_carries_runs_of_identical_holds_and_only_identical_ones() {
    let hold = |t: SensorTarget, start: u64, m: f64| {
        let mut ev = FaultEvent::new(sensor(t, SensorFault::StuckAt), start, m);
        ev.hold_at_onset = true;
        ev
    };
    let a = hold(SensorTarget::Lvdt, 3, 0.0);
    let b = hold(SensorTarget::PressureHead, 3, 0.0);
    let late = hold(SensorTarget::PressureRod, 50, 0.0);
    let old = FaultSchedule::new(0, vec![a, a, b, late, a]).expect("valid");
    let mut live = FaultInjector::new(&old, 1e-3);
    for t in 0..10 {
        live.sensors(t, &moving(t as f64));
    }
    // new: `a` twice (one with -0.0, identical to 0.0), `b` on another start (not identical),
    // and `late` (identical but never latched: nothing to carry)
    let a_neg = hold(SensorTarget::Lvdt, 3, -0.0);
    let b_other = hold(SensorTarget::PressureHead, 4, 0.0);
    let new = FaultSchedule::new(0, vec![b_other, a_neg, late, a]).expect("valid");
    let mut next = FaultInjector::new(&new, 1e-3);
    live.swap_in(&mut next);
    let r = live.sensors(10, &moving(10.0));
    assert_eq!(
        r.position_m, 3.0,
        "a's value held since its onset at tick 3"
    );
    assert_eq!(r.p_head_pa, 2e6 + 10.0, "b moved: latches afresh");
    assert_eq!(r.p_rod_pa, 3e6 + 10.0, "late is not active yet");
    let mut r = live.sensors(11, &moving(11.0));
    for t in 12..=60 {
        r = live.sensors(t, &moving(t as f64));
    }
    assert_eq!(r.p_rod_pa, 3e6 + 50.0, "late latches at its own onset");
    assert_eq!(r.position_m, 3.0, "a still held");
}

#[test]
fn active_mask_is_the_mask_of_the_tick_across_swaps() {
    // a pseudo-random schedule of every kind, overlapping, swapped twice while running
    let random = |seed: u64, n: usize| {
        let kinds: Vec<FaultKind> = FaultKind::all().collect();
        let mut x = seed;
        let mut next = || {
            x = splitmix64(x);
            x
        };
        let events = (0..n)
            .map(|i| {
                let k = kinds[(next() as usize) % kinds.len()];
                let start = next() % 3000;
                let m = match k {
                    FaultKind::Plant(PlantFault::InternalLeakage | PlantFault::ExternalLeakage) => {
                        1e-13
                    }
                    _ => 1e-4,
                };
                let mut ev = FaultEvent::new(k, start, m);
                if i % 3 != 0 {
                    ev.end_tick = Some(start + 1 + next() % 800);
                }
                if let FaultKind::Sensor(_, SensorFault::StuckAt) = k {
                    ev.hold_at_onset = i % 2 == 0;
                }
                ev
            })
            .collect();
        FaultSchedule::new(seed, events).expect("valid")
    };
    let mut live = FaultInjector::new(&random(1, 300), 1e-3);
    let mut swaps = [
        (1000u64, FaultInjector::new(&random(2, 200), 1e-3)),
        (2000, FaultInjector::new(&random(3, 400), 1e-3)),
    ];
    let mut seen = 0u64;
    for t in 0..3000u64 {
        for (at, next) in swaps.iter_mut() {
            if *at == t {
                let before = live.active_mask();
                live.swap_in(next);
                assert_eq!(
                    live.active_mask(),
                    before,
                    "until the first tick of the new one"
                );
            }
        }
        live.plant_faults(t);
        assert_eq!(
            live.active_mask(),
            live.mask_at(t),
            "after plant_faults, tick {t}"
        );
        live.sensors(t, &moving(t as f64 * 1e-6));
        assert_eq!(
            live.active_mask(),
            live.mask_at(t),
            "after sensors, tick {t}"
        );
        seen |= live.active_mask();
    }
    assert!(seen.count_ones() > 20, "the schedules exercise most kinds");
}
