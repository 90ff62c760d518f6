//! Fault-injector benchmarks at the largest schedule accepted (`MAX_EVENTS` = 1024 events):
//!
//! * `tick_1024_active`: one tick of `plant_faults` + `sensors` + `active_mask` with every
//!   event active at once, every kind present (the most work a tick can be asked to do);
//! * `tick_1024_mostly_idle`: the same count of events spread over a long run, a few active;
//! * `swap_in_1024_stuck_holds`: `swap_in` between two injectors of 1024 stuck-at holds, all
//!   latched, none identical between the two (the most carry-over work a swap can be asked to
//!   do), and `swap_in_1024_same`: the same schedule swapped in again (every hold carries over).
//!
//! After the criterion figures it prints the per-tick and per-swap worst case measured
//! directly (max over many calls), against the 1 ms tick.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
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

    // swaps: two sets of latched holds, no event in common
    let a = holds(10, 1 << 30);
    let b_ = holds(10, (1 << 30) + 5000);
    let mut live = warmed(&a, 100);
    let mut other = warmed(&b_, 100);
    g.bench_function("swap_in_1024_stuck_holds", |b| {
        b.iter(|| {
            live.swap_in(black_box(&mut other));
        })
    });
    let mut live = warmed(&a, 100);
    let mut same = FaultInjector::new(&a, 1e-3);
    g.bench_function("swap_in_1024_same", |b| {
        b.iter(|| {
            live.swap_in(black_box(&mut same));
        })
    });
    g.finish();

    // worst case over many calls, measured directly
    let mut inj = warmed(&active, 2000);
    let mut worst_tick = 0u128;
    for t in 2000..22_000u64 {
        let t0 = Instant::now();
        black_box(one_tick(&mut inj, t));
        worst_tick = worst_tick.max(t0.elapsed().as_nanos());
    }
    let mut live = warmed(&a, 100);
    let mut other = warmed(&b_, 100);
    let mut worst_swap = 0u128;
    for _ in 0..200 {
        let t0 = Instant::now();
        live.swap_in(black_box(&mut other));
        worst_swap = worst_swap.max(t0.elapsed().as_nanos());
    }
    println!(
        "fault injector, {MAX_EVENTS} events: worst tick {:.1} us (all active), worst swap_in {:.1} us (all held), of a 1000 us tick",
        worst_tick as f64 / 1e3,
        worst_swap as f64 / 1e3
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
