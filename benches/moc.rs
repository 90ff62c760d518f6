//! Line-model benchmarks (`moc_lines`, seed 000): ns per reach per substep, ns per 1 ms tick
//! of gt-fuel-lines (2 m supply, 1 m head and rod lines: 357 reaches, 100 substeps of 10 us),
//! its real-time factor, and the largest line that fits a 1 ms tick (printed after the
//! criterion figures).
//!
//! The tick cost is fitted as `fixed + per_reach * reaches` per substep from two grids (the
//! default set and one with a 10 m supply line); the largest line is the reach count at which
//! that fit fills the tick, times `dx = a dt`.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use ehas_hil::config::HilConfig;
use ehas_hil::model::lines::grid::{Line, LineSpec, ReachFriction};
use ehas_hil::model::lines::LinesModel;
use ehas_hil::model::{InitialState, Params, Plant, PlantInputs};

fn params(sets: &[&str]) -> Params {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel-lines.toml");
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match HilConfig::load(&path, &sets) {
        Ok(c) => c.actuators[0].params.clone(),
        Err(e) => panic!("{e}"),
    }
}

const INIT: InitialState = InitialState {
    position_m: 0.005,
    p_head_pa: None,
    p_rod_pa: None,
};

/// A line model of `p` stepped in steady extension, reset every 300 ticks (clear of the stop).
fn stepper(p: &Params) -> (impl FnMut() -> f64, usize) {
    let lines = p.lines.clone().expect("lines");
    let mut m = LinesModel::new(p, &lines);
    let reaches = m.reaches();
    let inp = PlantInputs {
        current_ma: 5.0,
        ..PlantInputs::at_rest(p)
    };
    let dt = p.tick_s;
    let mut k = 0u32;
    m.reset(&INIT, &inp);
    let f = move || {
        if k == 300 {
            m.reset(&INIT, &inp);
            k = 0;
        }
        k += 1;
        m.step(black_box(&inp), dt).position_m
    };
    (f, reaches)
}

/// ns per 1 ms tick over `ticks` ticks.
fn ns_per_tick(f: &mut impl FnMut() -> f64, ticks: usize) -> f64 {
    let t0 = Instant::now();
    let mut acc = 0.0;
    for _ in 0..ticks {
        acc += f();
    }
    black_box(acc);
    t0.elapsed().as_secs_f64() * 1e9 / ticks as f64
}

fn bench(c: &mut Criterion) {
    let p = params(&[]);
    let substeps = (p.tick_s / p.reference_dt_s).round() as u64;
    let mut g = c.benchmark_group("moc");
    g.measurement_time(Duration::from_secs(3));
    let spec = LineSpec {
        reaches: 1000,
        length_m: 11.18,
        diameter_m: 5e-3,
        density_kg_m3: 800.0,
        friction: ReachFriction::NONE,
        p_vap_pa: 0.0,
    };
    let mut line = Line::new(&spec, 1e-5, 2e6);
    line.fill(2e6, 1e-4);
    g.throughput(Throughput::Elements(1000));
    g.bench_function("line_interior_1000_reaches_one_substep", |b| {
        b.iter(|| black_box(line.step_interior(1e-5)))
    });
    let (mut f, reaches) = stepper(&p);
    g.throughput(Throughput::Elements(reaches as u64 * substeps));
    g.bench_function("gt_fuel_lines_tick_1ms", |b| b.iter(|| black_box(f())));
    g.finish();

    let (mut f, r1) = stepper(&p);
    let (mut f2, r2) = stepper(&params(&["lines.supply.length_m=10.0"]));
    ns_per_tick(&mut f, 2000);
    ns_per_tick(&mut f2, 500);
    let t1 = ns_per_tick(&mut f, 10_000);
    let t2 = ns_per_tick(&mut f2, 3000);
    let per_reach_substep = (t2 - t1) / ((r2 - r1) as f64 * substeps as f64);
    let fixed_per_substep = t1 / substeps as f64 - per_reach_substep * r1 as f64;
    let tick_ns = p.tick_s * 1e9;
    let max_reaches = (tick_ns / substeps as f64 - fixed_per_substep) / per_reach_substep;
    let dx = p.lines.as_ref().map_or(0.0, |l| l.head.wave_speed_m_s) * p.reference_dt_s;
    println!(
        "gt-fuel-lines ({r1} reaches, {substeps} substeps of {} s): {t1:.0} ns per 1 ms tick, real-time factor {:.1}x",
        p.reference_dt_s,
        tick_ns / t1
    );
    println!(
        "with a 10 m supply line ({r2} reaches): {t2:.0} ns per tick; fit: {per_reach_substep:.2} ns per reach per substep + {fixed_per_substep:.0} ns per substep (valve, lands, chambers, piston)"
    );
    println!(
        "largest total line that fills a 1 ms tick at {} s: {max_reaches:.0} reaches = {:.1} m of line (dx {:.4} m); half the tick: {:.1} m",
        p.reference_dt_s,
        max_reaches * dx,
        dx,
        ((0.5 * tick_ns / substeps as f64 - fixed_per_substep) / per_reach_substep) * dx
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
