//! Plant-model benchmarks: ns per simplified tick (1 ms), ns per reference 10 us substep, and
//! the stiff model's real-time factor (printed after the criterion figures).
//!
//! Each iteration is one `step(inputs, 1 ms)` in steady extension on gt-fuel (the simplified
//! model: one tick; the reference model: 100 RK4 substeps of 10 us). The model is reset
//! periodically so the piston never sits at a stop (a dead-headed state is cheaper).
//! `simplified_harness_only` runs the same loop around a step that returns a kept copy of the
//! outputs: the harness alone, measured in the same run (its share of `simplified_tick_1ms`
//! is at most that: the two may overlap).
//!
//! The `stiff` group sets the stiff model's integrators side by side in the same run: RK4 at
//! 10 us (the accuracy reference), ros4 at a fixed 12 steps of 83 us and ros4 with its adaptive
//! step count, each per typical tick (steady extension) and per tick with the most work (a stop
//! impact, an aiding load step, dead-headed at the stop, a current reversal, a breakaway),
//! then prints each one's real-time factor, how many stiff gt-fuel actuators fit in a 1 ms
//! tick and, for ros4, the steps per tick (typical and the cap).
//!
//! The `clock` group measures the loop's per-tick reads: `getrusage(RUSAGE_THREAD)`, the
//! thread CPU clock and CLOCK_MONOTONIC.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use ehas_hil::config::HilConfig;
use ehas_hil::model::{
    InitialState, Integrator, Params, Plant, PlantFaults, PlantInputs, PlantOutputs,
    ReferenceModel, Ros4Settings, SimplifiedModel,
};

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

/// A plant whose step computes nothing: it returns a copy of the outputs kept at the last
/// reset, so the bench's loop around it is the loop around a tick (the closure, the `dyn
/// Plant` call, the output struct returned) without the tick. The loop alone runs freely,
/// with no chain from one step to the next; inside the tick's figure it may partly overlap
/// the tick, so its share of that figure is at most its own time.
struct OutputsOnly(SimplifiedModel, PlantOutputs);

impl Plant for OutputsOnly {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        self.0.reset(init, inputs);
        self.1 = self.0.outputs();
    }
    fn step(&mut self, _inputs: &PlantInputs, _dt_s: f64) -> PlantOutputs {
        self.1
    }
    fn outputs(&self) -> PlantOutputs {
        self.0.outputs()
    }
    fn set_faults(&mut self, faults: &PlantFaults) {
        self.0.set_faults(faults)
    }
}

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
    let substeps = 100;

    let mut g = c.benchmark_group("plant");
    let mut simp = SimplifiedModel::new(p);
    let mut f = stepper(&mut simp, inp, dt);
    g.throughput(Throughput::Elements(1));
    g.bench_function("simplified_tick_1ms", |b| b.iter(|| black_box(f())));

    // the same loop around a step that returns a kept copy of the outputs: the harness
    // (closure, `dyn Plant` call, the output struct) without the tick
    let model = SimplifiedModel::new(p);
    let kept = model.outputs();
    let mut floor = OutputsOnly(model, kept);
    let mut f = stepper(&mut floor, inp, dt);
    g.bench_function("simplified_harness_only", |b| b.iter(|| black_box(f())));

    // the 10 us RK4 whatever the shipped integrator is
    let rk4_params = stiff_variants(p)[0].1.clone();
    let mut reference = ReferenceModel::new(&rk4_params);
    let mut f = stepper(&mut reference, inp, dt);
    g.throughput(Throughput::Elements(substeps));
    g.bench_function("reference_tick_1ms_100_substeps", |b| {
        b.iter(|| black_box(f()))
    });

    let mut euler_params = rk4_params.clone();
    euler_params.integrator = Integrator::Euler;
    let mut euler = ReferenceModel::new(&euler_params);
    let mut f = stepper(&mut euler, inp, dt);
    g.bench_function("reference_euler_tick_1ms_100_substeps", |b| {
        b.iter(|| black_box(f()))
    });
    g.finish();
}
/// The stiff model's integrators, measured side by side: RK4 at 10 us (the accuracy reference),
/// ros4 at a fixed 12 steps per tick (the step control held at 12: the old fixed step of 83.3 us)
/// and ros4 with its adaptive step count (the shipped `[simulation.ros4]` defaults).
fn stiff_variants(p: &Params) -> [(&'static str, Params); 3] {
    let with = |integrator, ros4| {
        let mut q = p.clone();
        q.integrator = integrator;
        q.reference_dt_s = 1e-5;
        q.ros4 = ros4;
        q
    };
    [
        ("rk4_10us", with(Integrator::Rk4, Ros4Settings::default())),
        (
            "ros4_fixed_12",
            with(Integrator::Ros4, Ros4Settings::fixed(12)),
        ),
        (
            "ros4_adaptive",
            with(Integrator::Ros4, Ros4Settings::default()),
        ),
    ]
}

/// The inputs at `current_ma`, no load, rated pressures.
fn at_current(p: &Params, current_ma: f64) -> PlantInputs {
    PlantInputs {
        current_ma,
        load_n: 0.0,
        supply_pa: p.supply_pa,
        return_pa: p.return_pa,
        ..PlantInputs::default()
    }
}

/// The model after `ticks` ticks from rest at `x0_m` with `current_ma` held.
fn after(p: &Params, x0_m: f64, current_ma: f64, ticks: usize) -> ReferenceModel {
    let mut m = ReferenceModel::new(p);
    let inp = at_current(p, current_ma);
    m.reset(&InitialState::at(x0_m), &inp);
    for _ in 0..ticks {
        m.step(&inp, p.tick_s);
    }
    m
}

/// The ticks with the most work, each as (name, the state before it, its inputs): the tick
/// of the stop impact (extending at +5 mA into the 50 mm stop), a tick dead-headed at the
/// stop, a current reversal in steady motion (+5 -> -5 mA: lag, deceleration, stick and
/// breakaway) and a breakaway from rest (0 -> +5 mA).
fn worst_ticks(p: &Params) -> Vec<(&'static str, ReferenceModel, PlantInputs)> {
    let plus = at_current(p, 5.0);
    let mut m = after(p, 0.040, 5.0, 0);
    let impact = loop {
        let before = m.clone();
        if m.step(&plus, p.tick_s).at_extend_stop {
            break before;
        }
    };
    let mut loaded = plus;
    loaded.load_n = -1000.0;
    vec![
        ("stop_impact", impact, plus),
        // an aiding load (load-step's -1000 N) stepped on in steady motion: the liquid spring
        // rings and the head chamber reaches the floor
        ("load_step", after(p, 0.010, 5.0, 100), loaded),
        ("dead_headed", after(p, 0.049, 5.0, 100), plus),
        (
            "current_reversal",
            after(p, 0.010, 5.0, 100),
            at_current(p, -5.0),
        ),
        ("breakaway", after(p, 0.025, 0.0, 10), plus),
    ]
}

/// Median ns of one `step` from a copy of `pre` (the copy is made outside the timing).
fn median_tick_ns(pre: &ReferenceModel, inp: &PlantInputs, dt: f64, reps: usize) -> f64 {
    let mut ns: Vec<f64> = (0..reps)
        .map(|_| {
            let mut m = pre.clone();
            let t0 = Instant::now();
            black_box(m.step(black_box(inp), dt));
            t0.elapsed().as_secs_f64() * 1e9
        })
        .collect();
    ns.sort_by(f64::total_cmp);
    ns[reps / 2]
}

/// The stiff model per tick, RK4 at 10 us beside ros4: the typical tick (steady extension)
/// and the ticks with the most work; then the real-time factor of each and how many stiff
/// gt-fuel actuators fit in a 1 ms tick.
fn bench_stiff(c: &mut Criterion) {
    let cfg = cfg();
    let p = &cfg.first().params;
    let dt = p.tick_s;
    let mut g = c.benchmark_group("stiff");
    for (name, params) in stiff_variants(p) {
        let mut m = ReferenceModel::new(&params);
        let mut f = stepper(&mut m, at_current(p, 5.0), dt);
        g.bench_function(format!("{name}_typical_tick"), |b| {
            b.iter(|| black_box(f()))
        });
        for (case, pre, inp) in worst_ticks(&params) {
            g.bench_function(format!("{name}_{case}_tick"), |b| {
                b.iter_batched_ref(
                    || pre.clone(),
                    |m| black_box(m.step(black_box(&inp), dt)),
                    BatchSize::SmallInput,
                )
            });
        }
    }
    g.finish();

    // real-time factors over 10 simulated seconds of steady motion, and the worst tick's median
    for (name, params) in stiff_variants(p) {
        let mut m = ReferenceModel::new(&params);
        let mut f = stepper(&mut m, at_current(p, 5.0), dt);
        let ticks = 10_000;
        let t0 = Instant::now();
        let mut acc = 0.0;
        for _ in 0..ticks {
            acc += f();
        }
        black_box(acc);
        let typical_ns = t0.elapsed().as_secs_f64() * 1e9 / ticks as f64;
        let (case, worst_ns) = worst_ticks(&params)
            .iter()
            .map(|(case, pre, inp)| (*case, median_tick_ns(pre, inp, dt, 2001)))
            .fold(("", 0.0), |a, b| if b.1 > a.1 { b } else { a });
        println!(
            "stiff model {name}: typical {typical_ns:.0} ns per 1 ms tick (real-time factor {:.0}x, \
             {} actuators per tick); worst ({case}) {worst_ns:.0} ns (real-time factor {:.0}x, \
             {} actuators per tick){}",
            dt * 1e9 / typical_ns,
            (dt * 1e9 / typical_ns).floor(),
            dt * 1e9 / worst_ns,
            (dt * 1e9 / worst_ns).floor(),
            ros4_steps(&params),
        );
    }
}

/// For ros4: its steps per tick over the typical run (300 ticks from rest, as the stepper
/// runs them) and in each tick with the most work, beside the cap.
fn ros4_steps(params: &Params) -> String {
    if params.integrator != Integrator::Ros4 {
        return String::new();
    }
    let inp = at_current(params, 5.0);
    let mut m = ReferenceModel::new(params);
    m.reset(&INIT, &inp);
    let steps: u32 = (0..300)
        .map(|_| {
            m.step(&inp, params.tick_s);
            m.ros4_steps_taken()
        })
        .sum();
    let worst: Vec<String> = worst_ticks(params)
        .into_iter()
        .map(|(case, mut m, inp)| {
            m.step(&inp, params.tick_s);
            format!("{case} {}", m.ros4_steps_taken())
        })
        .collect();
    format!(
        "; steps per tick: typical {:.2} mean, {} (cap {} + 2 x 4 events)",
        steps as f64 / 300.0,
        worst.join(", "),
        params.ros4.max_steps_per_tick
    )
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

criterion_group!(benches, bench, bench_stiff, bench_clocks);
criterion_main!(benches);
