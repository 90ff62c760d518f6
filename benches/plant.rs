//! Plant-model benchmarks: ns per simplified tick (1 ms), ns per reference 10 us substep, and
//! the stiff model's real-time factor (printed after the criterion figures).
//!
//! Each iteration is one `step(inputs, 1 ms)` in steady extension on gt-fuel (the simplified
//! model: one tick; the reference model: 100 RK4 substeps of 10 us). The model is reset
//! periodically so the piston never sits at a stop (a dead-headed state is cheaper).
//!
//! The `clock` group measures the loop's per-tick reads: `getrusage(RUSAGE_THREAD)`, the
//! thread CPU clock and CLOCK_MONOTONIC.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use ehas_hil::config::HilConfig;
use ehas_hil::model::{InitialState, Plant, PlantInputs, ReferenceModel, SimplifiedModel};

fn cfg() -> HilConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
    match HilConfig::load(&path, &[]) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    }
}

const INIT: InitialState = InitialState {
    position_m: 0.005,
    p_head_pa: None,
    p_rod_pa: None,
};

/// Steps `plant` once per call, resetting every `period` steps (the piston runs from 5 mm at
/// about 0.1 m/s, so 300 ticks stay clear of the 50 mm stop).
fn stepper<'a>(plant: &'a mut dyn Plant, inp: PlantInputs, dt: f64) -> impl FnMut() -> f64 + 'a {
    let mut k = 0u32;
    plant.reset(&INIT, &inp);
    move || {
        if k == 300 {
            plant.reset(&INIT, &inp);
            k = 0;
        }
        k += 1;
        plant.step(black_box(&inp), dt).position_m
    }
}

fn bench(c: &mut Criterion) {
    let cfg = cfg();
    let p = &cfg.first().params;
    let inp = PlantInputs {
        current_ma: 5.0,
        load_n: 0.0,
        supply_pa: p.supply_pa,
        return_pa: p.return_pa,
        ..PlantInputs::default()
    };
    let dt = p.tick_s;
    let substeps = (dt / p.reference_dt_s).round() as u64;

    let mut g = c.benchmark_group("plant");
    let mut simp = SimplifiedModel::new(p);
    let mut f = stepper(&mut simp, inp, dt);
    g.throughput(Throughput::Elements(1));
    g.bench_function("simplified_tick_1ms", |b| b.iter(|| black_box(f())));

    let mut reference = ReferenceModel::new(p);
    let mut f = stepper(&mut reference, inp, dt);
    g.throughput(Throughput::Elements(substeps));
    g.bench_function("reference_tick_1ms_100_substeps", |b| {
        b.iter(|| black_box(f()))
    });

    let mut euler_params = p.clone();
    euler_params.integrator = ehas_hil::model::Integrator::Euler;
    let mut euler = ReferenceModel::new(&euler_params);
    let mut f = stepper(&mut euler, inp, dt);
    g.bench_function("reference_euler_tick_1ms_100_substeps", |b| {
        b.iter(|| black_box(f()))
    });
    g.finish();

    // A direct real-time factor over 10 simulated seconds, on one core.
    let mut reference = ReferenceModel::new(p);
    let mut f = stepper(&mut reference, inp, dt);
    let ticks = 10_000;
    let t0 = Instant::now();
    let mut acc = 0.0;
    for _ in 0..ticks {
        acc += f();
    }
    let wall = t0.elapsed().as_secs_f64();
    black_box(acc);
    let per_tick = wall / ticks as f64;
    println!(
        "reference model (rk4, {} substeps of {} s): {:.0} ns per 1 ms tick, {:.1} ns per substep, real-time factor {:.0}x",
        substeps,
        p.reference_dt_s,
        per_tick * 1e9,
        per_tick * 1e9 / substeps as f64,
        dt / per_tick
    );
}

/// The per-tick clock and accounting reads of the loop: `getrusage(RUSAGE_THREAD)` (once per
/// wake-up, to tell blocking from preemption), the thread CPU clock and CLOCK_MONOTONIC.
fn bench_clocks(c: &mut Criterion) {
    use ehas_hil::rt::clock::{monotonic_ns, thread_cpu_ns, thread_usage};
    let mut g = c.benchmark_group("clock");
    g.bench_function("getrusage_thread", |b| b.iter(|| black_box(thread_usage())));
    g.bench_function("thread_cpu_ns", |b| b.iter(|| black_box(thread_cpu_ns())));
    g.bench_function("monotonic_ns", |b| b.iter(|| black_box(monotonic_ns())));
    g.finish();
}

criterion_group!(benches, bench, bench_clocks);
criterion_main!(benches);
