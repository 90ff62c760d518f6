//! Flapper-nozzle servovalve (seed 004) benchmarks: the cost of the valve stage per 1 ms tick
//! (reduced form; full form at 100 substeps of 10 us), and the real-time factor (simulated
//! time / compute time) of the whole actuator in both uses and both forms: use (A) on
//! gt-fuel-ehsv (simplified with the reduced valve; reference with the full valve and the
//! stiff hydraulics) and thesis mode (real-time form; reference form with the jack mass).
//!
//! The valve is driven by a 20 Hz +-6 mA square wave (so the spool slides, stops and breaks
//! away); the actuators by a P loop on the position towards a +-3 mm square wave about the
//! start, so they never sit at a stop (a dead-headed state is cheaper).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use ehas_hil::config::HilConfig;
use ehas_hil::model::valve::flapper_nozzle::{EhsvTickForm, FlapperNozzleValve};
use ehas_hil::model::{AnyPlant, InitialState, ModelKind, Plant, PlantFaults, PlantInputs};

fn cfg(file: &str) -> HilConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(file);
    match HilConfig::load(&path, &[]) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    }
}

/// A valve stepper at 1 ms in `form`.
fn valve(file: &str, form: EhsvTickForm) -> impl FnMut() -> f64 {
    let c = cfg(file);
    let mut e = c.first().params.ehsv.map(|s| s.valve).expect("[ehsv]");
    e.tick_form = form;
    let mut v = FlapperNozzleValve::with_params(e, 1e-3);
    let f = PlantFaults::default();
    let mut k = 0u64;
    move || {
        k += 1;
        let i = if (k / 25).is_multiple_of(2) {
            6.0
        } else {
            -6.0
        };
        v.advance(black_box(i), &f)
    }
}

/// A closed-loop actuator stepper at 1 ms.
fn actuator(file: &str, kind: ModelKind) -> impl FnMut() -> f64 {
    let c = cfg(file);
    let p = c.first().params.clone();
    let x0 = c.first().initial_position_m;
    let mut m = AnyPlant::new(kind, &p);
    let inp = PlantInputs::at_rest(&p);
    m.reset(&InitialState::at(x0), &inp);
    let mut k = 0u64;
    move || {
        k += 1;
        let r = x0
            + if (k / 300).is_multiple_of(2) {
                3e-3
            } else {
                -3e-3
            };
        let i = (2000.0 * (r - m.outputs().position_m)).clamp(-12.0, 12.0);
        let o = m.step(
            black_box(&PlantInputs {
                current_ma: i,
                ..inp
            }),
            1e-3,
        );
        o.position_m
    }
}

const USE_A: &str = "hil-config/gt-fuel-ehsv.toml";
const THESIS: &str = "hil-config/ehsv-thesis.toml";

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("ehsv_valve");
    g.warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    let mut f = valve(USE_A, EhsvTickForm::Reduced);
    g.bench_function("reduced_tick_1ms", |b| b.iter(|| black_box(f())));
    let mut f = valve(USE_A, EhsvTickForm::Substeps);
    g.bench_function("full_tick_1ms_100_substeps", |b| b.iter(|| black_box(f())));
    g.finish();
    let mut g = c.benchmark_group("ehsv_actuator");
    g.warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    for (name, file, kind) in cases() {
        let mut f = actuator(file, kind);
        g.bench_function(name, |b| b.iter(|| black_box(f())));
    }
    g.finish();
    // direct real-time factors over 10 simulated seconds, on one core
    for (name, file, kind) in cases() {
        let mut f = actuator(file, kind);
        let ticks = 10_000;
        let t0 = Instant::now();
        let mut acc = 0.0;
        for _ in 0..ticks {
            acc += f();
        }
        let per_tick = t0.elapsed().as_secs_f64() / ticks as f64;
        black_box(acc);
        println!(
            "{name}: {:.0} ns per 1 ms tick, real-time factor {:.0}x",
            per_tick * 1e9,
            1e-3 / per_tick
        );
    }
}

fn cases() -> [(&'static str, &'static str, ModelKind); 4] {
    [
        (
            "use_a_simplified_reduced_valve",
            USE_A,
            ModelKind::Simplified,
        ),
        ("use_a_reference_full_valve", USE_A, ModelKind::Reference),
        ("thesis_realtime_form", THESIS, ModelKind::Simplified),
        ("thesis_reference_form", THESIS, ModelKind::Reference),
    ]
}

criterion_group!(benches, bench);
criterion_main!(benches);
