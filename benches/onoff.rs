//! The on/off valve actuator (seed 003): ns per 1 ms tick (10 RK4 substeps of 100 us, the
//! real-time model) and its real-time factor (simulated time / compute time of one tick),
//! printed after the criterion figures.
//!
//! Each iteration is one `step(inputs, 1 ms)` of `hil-config/onoff-pwm.toml` under a 33 Hz
//! PWM descriptor at 40 % (the poppets switching, the piston slipping and sticking every
//! period), alternating direction every 0.5 s so the piston stays clear of the stops; and,
//! for comparison, raw bits with valve 1 held open (steady extension, reset every 1 s).
//! Before timing, one segment of each is run and checked (the piston moves as commanded and
//! stays clear of the stops), so the benchmark measures what it says.
//!
//! Run: `cargo bench --bench onoff` (figures in docs/seed-onoff.md "Real-time factor").

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use ehas_hil::config::HilConfig;
use ehas_hil::model::{AnyPlant, InitialState, ModelKind, Params, Plant, PlantInputs, PwmCommand};

fn params() -> Params {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/onoff-pwm.toml");
    match HilConfig::load(&path, &[]) {
        Ok(c) => c.first().params.clone(),
        Err(e) => panic!("{e}"),
    }
}

/// One tick per call: PWM 33 Hz at 40 %, direction flipping every 500 ticks.
fn pwm_stepper(p: &Params) -> impl FnMut() -> f64 {
    let mut m = AnyPlant::new(ModelKind::Reference, p);
    m.reset(&InitialState::at(0.075), &PlantInputs::at_rest(p));
    let rest = PlantInputs::at_rest(p);
    let dt = p.tick_s;
    let mut k = 0u64;
    move || {
        let inputs = PlantInputs {
            pwm: Some(PwmCommand {
                duty: 0.4,
                hz: 33.0,
                direction: if (k / 500).is_multiple_of(2) { 1 } else { -1 },
                phase: 0.0,
            }),
            ..rest
        };
        k += 1;
        m.step(black_box(&inputs), dt).position_m
    }
}

/// One tick per call: valve 1 held open, reset every 1000 ticks (25 mm of travel).
fn held_stepper(p: &Params) -> impl FnMut() -> f64 {
    let mut m = AnyPlant::new(ModelKind::Reference, p);
    let rest = PlantInputs::at_rest(p);
    let inputs = PlantInputs {
        valve_bits: 1,
        ..rest
    };
    let dt = p.tick_s;
    let mut k = 0u32;
    move || {
        if k.is_multiple_of(1000) {
            m.reset(&InitialState::at(0.05), &rest);
        }
        k += 1;
        m.step(black_box(&inputs), dt).position_m
    }
}

/// Runs one segment of each stepper and checks the motion: PWM 40 % extends by about
/// 8 mm/s (spec S5) over the first 500 ticks; valve 1 held extends by about 25 mm/s.
fn check_segments(p: &Params) {
    let mut f = pwm_stepper(p);
    let x: Vec<f64> = (0..500).map(|_| f()).collect();
    let moved_m = x[499] - x[0];
    assert!(
        (0.002..0.006).contains(&moved_m),
        "PWM 40 % moved {moved_m} m in 0.5 s"
    );
    let mut f = held_stepper(p);
    let x: Vec<f64> = (0..1000).map(|_| f()).collect();
    let moved_m = x[999] - x[0];
    assert!(
        (0.02..0.03).contains(&moved_m) && x[999] < p.stroke_m,
        "valve 1 held moved {moved_m} m in 1 s"
    );
}

fn bench(c: &mut Criterion) {
    let p = params();
    check_segments(&p);
    let substeps = (p.tick_s / p.reference_dt_s).round() as u64;
    let mut g = c.benchmark_group("onoff");
    g.throughput(Throughput::Elements(substeps));
    let mut f = pwm_stepper(&p);
    g.bench_function("tick_1ms_pwm_33hz_40pct", |b| b.iter(|| black_box(f())));
    let mut f = held_stepper(&p);
    g.bench_function("tick_1ms_valve_1_held", |b| b.iter(|| black_box(f())));
    g.finish();

    // the real-time factor over 20 simulated seconds of PWM, on one core
    let mut f = pwm_stepper(&p);
    let ticks = 20_000;
    let t0 = Instant::now();
    let mut acc = 0.0;
    for _ in 0..ticks {
        acc += f();
    }
    let wall = t0.elapsed().as_secs_f64();
    black_box(acc);
    let per_tick = wall / ticks as f64;
    println!(
        "onoff (rk4, {substeps} substeps of {} s, PWM 33 Hz 40 %): {:.0} ns per 1 ms tick, {:.1} ns per substep, real-time factor {:.0}x",
        p.reference_dt_s,
        per_tick * 1e9,
        per_tick * 1e9 / substeps as f64,
        p.tick_s / per_tick
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
