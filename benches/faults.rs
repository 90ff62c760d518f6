//! Fault-injector benchmarks at the largest schedule accepted (`MAX_EVENTS` = 1024 events):
//!
//! * `tick_1024_active`: one tick of `plant_faults` + `sensors` + `active_mask` with every
//!   event active at once, every kind present (the most work a tick can be asked to do);
//! * `tick_1024_mostly_idle`: the same count of events spread over a long run, a few active;
//! * `swap_in_1024_stuck_holds`: `swap_in` of a freshly built injector of 1024 stuck-at holds
//!   (as the server builds them: nothing latched) into a live one of 1024 latched holds, none
//!   identical between the two (the old search scanned every old event for every new hold),
//!   and `swap_in_1024_same`: the same schedule swapped in again (every hold carries over).
//!
//! After the criterion figures it prints the per-tick and per-swap median, p99.9 and max
//! measured directly over many calls, against the 1 ms tick.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use ehas_hil::faults::*;
use ehas_hil::model::PlantOutputs;

fn magnitude(k: FaultKind) -> f64 {
    match k {
        FaultKind::Plant(PlantFault::InternalLeakage | PlantFault::ExternalLeakage) => 1e-15,
        FaultKind::Plant(PlantFault::ValveGainLoss) => 1e-4,
        FaultKind::Plant(PlantFault::Backlash) => 1e-7,
        FaultKind::Plant(PlantFault::FrictionGrowth) => 1e-3,
        FaultKind::Sensor(_, SensorFault::GainError) => 1e-5,
        _ => 1e-3,
    }
}

/// `MAX_EVENTS` events cycling through every kind; active over `[start, start + len)` with
/// start = `i * spacing`. Ramps on the kinds that take one, stuck-at holds on every other.
fn schedule(spacing: u64, len: u64, offset: u64) -> FaultSchedule {
    let kinds: Vec<FaultKind> = FaultKind::all().collect();
    let events = (0..MAX_EVENTS)
        .map(|i| {
            let k = kinds[i % kinds.len()];
            let start = offset + i as u64 * spacing;
            let mut ev = FaultEvent::new(k, start, magnitude(k));
            ev.end_tick = Some(start + len);
            match k {
                FaultKind::Sensor(_, SensorFault::StuckAt) => ev.hold_at_onset = i % 2 == 0,
                FaultKind::Sensor(_, SensorFault::DropOut) => {}
                _ => ev.ramp_ticks = 100,
            }
            ev
        })
        .collect();
    FaultSchedule::new(7, events).expect("valid")
}

/// `MAX_EVENTS` stuck-at holds on the three sensors, active from `start`, ending at
/// `end0 + i` (distinct events).
fn holds(start: u64, end0: u64) -> FaultSchedule {
    let targets = [
        SensorTarget::Lvdt,
        SensorTarget::PressureHead,
        SensorTarget::PressureRod,
    ];
    let events = (0..MAX_EVENTS)
        .map(|i| {
            let mut ev = FaultEvent::new(
                FaultKind::Sensor(targets[i % 3], SensorFault::StuckAt),
                start,
                0.0,
            );
            ev.hold_at_onset = true;
            ev.end_tick = Some(end0 + i as u64);
            ev
        })
        .collect();
    FaultSchedule::new(3, events).expect("valid")
}

fn truth(tick: u64) -> PlantOutputs {
    PlantOutputs {
        position_m: 0.02 + 0.01 * ((tick % 400) as f64 / 400.0),
        p_head_pa: 2e6,
        p_rod_pa: 3e6,
        ..PlantOutputs::default()
    }
}

fn one_tick(inj: &mut FaultInjector, tick: u64) -> f64 {
    let f = inj.plant_faults(tick);
    let r = inj.sensors(tick, &truth(tick));
    f.valve_gain_factor + r.position_m + r.p_head_pa + (inj.active_mask() & 1) as f64
}

/// An injector of `s` that has evaluated ticks up to `until` (stuck-at holds latched).
fn warmed(s: &FaultSchedule, until: u64) -> FaultInjector {
    let mut inj = FaultInjector::new(s, 1e-3);
    for t in until.saturating_sub(3)..until {
        one_tick(&mut inj, t);
    }
    inj
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("faults");

    // every event active from tick 1000 to far beyond the run
    let active = schedule(0, 1 << 40, 1000);
    let mut inj = warmed(&active, 2000);
    let mut tick = 2000u64;
    g.bench_function("tick_1024_active", |b| {
        b.iter(|| {
            tick += 1;
            black_box(one_tick(&mut inj, black_box(tick)))
        })
    });

    // 1024 events of 1 s each, one starting every 100 ticks: about 10 active at a time
    let idle = schedule(100, 1000, 0);
    let mut inj = warmed(&idle, 50_000);
    let mut tick = 50_000u64;
    g.bench_function("tick_1024_mostly_idle", |b| {
        b.iter(|| {
            tick += 1;
            black_box(one_tick(&mut inj, black_box(tick)))
        })
    });

    // swaps as the server does them: a freshly built injector (nothing latched) replaces a
    // live one whose 1024 holds are all latched; none in common, or all identical
    let a = holds(10, 1 << 30);
    let b_ = holds(10, (1 << 30) + 5000);
    let live_a = warmed(&a, 100);
    let fresh_b = FaultInjector::new(&b_, 1e-3);
    let fresh_a = FaultInjector::new(&a, 1e-3);
    g.bench_function("swap_in_1024_stuck_holds", |b| {
        b.iter_batched(
            || (live_a.clone(), fresh_b.clone()),
            |(mut live, mut next)| {
                live.swap_in(black_box(&mut next));
                (live, next) // dropped outside the timing
            },
            BatchSize::SmallInput,
        )
    });
    g.bench_function("swap_in_1024_same", |b| {
        b.iter_batched(
            || (live_a.clone(), fresh_a.clone()),
            |(mut live, mut next)| {
                live.swap_in(black_box(&mut next));
                (live, next)
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();

    // distribution over many calls, measured directly (the max includes the machine's own
    // preemptions; the median and p99.9 are the injector's)
    let pct = |v: &mut Vec<u128>, q: f64| {
        v.sort_unstable();
        v[((v.len() - 1) as f64 * q) as usize] as f64 / 1e3
    };
    let mut inj = warmed(&active, 2000);
    let mut ticks = Vec::with_capacity(20_000);
    for t in 2000..22_000u64 {
        let t0 = Instant::now();
        black_box(one_tick(&mut inj, t));
        ticks.push(t0.elapsed().as_nanos());
    }
    let mut swaps = Vec::with_capacity(500);
    for _ in 0..500 {
        let (mut live, mut next) = (live_a.clone(), fresh_b.clone());
        let t0 = Instant::now();
        live.swap_in(black_box(&mut next));
        swaps.push(t0.elapsed().as_nanos());
        drop((live, next));
    }
    println!(
        "fault injector, {MAX_EVENTS} events, us: tick (all active) median {:.1} p99.9 {:.1} max {:.1}; swap_in (all held) median {:.1} p99.9 {:.1} max {:.1}; the tick is 1000 us",
        pct(&mut ticks, 0.5),
        pct(&mut ticks, 0.999),
        pct(&mut ticks, 1.0),
        pct(&mut swaps, 0.5),
        pct(&mut swaps, 0.999),
        pct(&mut swaps, 1.0),
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
