//! The rudder servo of seed 001: time per 1 ms tick of both forms and their real-time factor
//! (simulated time / compute time of one tick), printed after the criterion figures.
//!
//! Each iteration is one `step(inputs, 1 ms)` of the closed lever loop moving the surface:
//! the lever alternates between +-10 mm of commanded surface every 300 ticks (the spool
//! saturates, the rod moves at about 0.1 m/s, the loop closes), so the run is never a rest
//! state. The reference form at 10 us (100 RK4 substeps, the default) and at 5 us (200, the
//! spec's other end, section 6); the simplified form at its 1 ms tick.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use ehas_hil::config::HilConfig;
use ehas_hil::model::{AnyPlant, InitialState, ModelKind, Params, Plant, PlantInputs};

fn params(sets: &[&str]) -> Params {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/rudder-servo-skydrol-ld4.toml");
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match HilConfig::load(&path, &sets) {
        Ok(c) => c.first().params.clone(),
        Err(e) => panic!("{e}"),
    }
}

/// One tick per call of `plant`, the lever switching every 300 ticks.
fn stepper<'a>(plant: &'a mut AnyPlant, p: &Params) -> impl FnMut() -> f64 + 'a {
    let mut inp = PlantInputs::at_rest(p);
    plant.reset(&InitialState::at(0.5 * p.stroke_m), &inp);
    let dt = p.tick_s;
    let mut k = 0u32;
    move || {
        k = k.wrapping_add(1);
        inp.lever_input_m = if (k / 300).is_multiple_of(2) {
            0.0963
        } else {
            -0.0963
        };
        plant.step(black_box(&inp), dt).position_m
    }
}

const FORMS: [(&str, ModelKind, &[&str]); 3] = [
    ("simplified_tick_1ms", ModelKind::Simplified, &[]),
    ("reference_tick_1ms_10us", ModelKind::Reference, &[]),
    (
        "reference_tick_1ms_5us",
        ModelKind::Reference,
        &["simulation.reference_dt_s=5e-6"],
    ),
];

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("rudder");
    for (name, kind, sets) in FORMS {
        let p = params(sets);
        let mut plant = AnyPlant::new(kind, &p);
        let mut f = stepper(&mut plant, &p);
        g.bench_function(name, |b| b.iter(|| black_box(f())));
    }
    g.finish();

    // the real-time factor over 10 simulated seconds, on one core
    for (name, kind, sets) in FORMS {
        let p = params(sets);
        let mut plant = AnyPlant::new(kind, &p);
        let mut f = stepper(&mut plant, &p);
        let ticks = 10_000;
        let t0 = Instant::now();
        let mut acc = 0.0;
        for _ in 0..ticks {
            acc += f();
        }
        let per_tick = t0.elapsed().as_secs_f64() / ticks as f64;
        black_box(acc);
        println!(
            "rudder {name}: {:.0} ns per 1 ms tick, real-time factor {:.0}x",
            per_tick * 1e9,
            p.tick_s / per_tick
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
