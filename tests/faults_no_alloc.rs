//! The per-tick fault methods allocate nothing: a counting global allocator, armed only on the
//! measuring thread, counts every allocation, reallocation and free during 10 000 ticks of
//! `plant_faults` + `sensors` + `active_mask` on a schedule with every fault kind, and during
//! `swap_in`.

use ehas_hil::faults::*;
use ehas_hil::model::PlantOutputs;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

/// Heap events (allocations, reallocations, frees) made by `f` on this thread.
fn heap_events<R>(f: impl FnOnce() -> R) -> (u64, R) {
    let (r, heap) = counting_alloc::count(f);
    (heap.events(), r)
}

fn every_kind() -> FaultSchedule {
    let mut events = Vec::new();
    for (i, k) in FaultKind::all().enumerate() {
        let m = match k {
            FaultKind::Plant(PlantFault::InternalLeakage | PlantFault::ExternalLeakage) => 1e-12,
            FaultKind::Plant(PlantFault::ValveGainLoss) => 0.3,
            FaultKind::Plant(PlantFault::Backlash) => 1e-4,
            FaultKind::Sensor(_, SensorFault::GainError) => 0.02,
            _ => 1.0,
        };
        let mut ev = FaultEvent::new(k, 7 * i as u64, m);
        ev.end_tick = Some(7 * i as u64 + 5000);
        if let FaultKind::Sensor(_, SensorFault::StuckAt) = k {
            ev.hold_at_onset = i % 2 == 0;
        } else if !matches!(k, FaultKind::Sensor(_, SensorFault::DropOut)) {
            ev.ramp_ticks = 100;
        }
        events.push(ev);
    }
    FaultSchedule::new(77, events).expect("valid")
}

#[test]
fn per_tick_fault_methods_allocate_nothing() {
    // The counter works: a Box and a Vec on the armed thread are seen.
    let (n, b) = heap_events(|| Box::new(42u64));
    assert!(n >= 1, "counter missed an allocation");
    let (n, _) = heap_events(move || drop(b));
    assert!(n >= 1, "counter missed a free");
    let (n, v) = heap_events(|| {
        let mut v = Vec::with_capacity(1);
        v.extend_from_slice(&[1u8, 2, 3]);
        v
    });
    assert!(n >= 2, "counter missed a reallocation: {n}");
    drop(v);

    let schedule = every_kind();
    let mut inj = FaultInjector::new(&schedule, 1e-3);
    let mut next = FaultInjector::new(&schedule, 1e-3);
    let mut truth = PlantOutputs {
        position_m: 0.02,
        p_head_pa: 2e6,
        p_rod_pa: 3e6,
        ..PlantOutputs::default()
    };
    let (n, acc) = heap_events(|| {
        let mut acc = 0.0f64;
        let mut mask = 0u64;
        for tick in 0..10_000u64 {
            let f = inj.plant_faults(tick);
            truth.position_m = 0.02 + 0.01 * ((tick % 400) as f64 / 400.0);
            let r = inj.sensors(tick, &truth);
            mask |= inj.active_mask();
            acc += f.valve_gain_factor + r.position_m + r.p_head_pa + r.p_rod_pa;
            if tick == 5_000 {
                inj.swap_in(&mut next);
            }
        }
        assert_eq!(mask, FAULT_KNOWN_MASK);
        acc
    });
    assert!(acc.is_finite());
    assert_eq!(n, 0, "{n} heap events in 10 000 fault ticks");
}
