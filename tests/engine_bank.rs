//! The engine's bank of simplified actuators ([`Engine`] with [`SimplifiedBank`]) changes no
//! bit of a tick (issue 13, point 4).
//!
//! A plant of 20 actuators: 16 gt-fuel variants in simplified mode (banked: each with its own
//! areas, stroke, dead band, friction form, leakage and start position), two of them set to
//! the flapper-nozzle valve (not eligible: stepped alone), one in reference mode and one in
//! shadow mode (stepped alone). Plant and sensor faults on some actuators, commands both ways
//! with rejected entries, a sample that does not cover every actuator, a refused sample and a
//! gap that trips the watchdog. Every tick's whole outcome (feedback, shadow frame, each
//! actuator's inputs and truth), the counters and the watchdog state must equal those of the
//! same engine with every actuator stepped alone ([`Engine::unbanked`]).
//!
//! [`SimplifiedBank`]: ehas_hil::model::bank::SimplifiedBank

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::faults::{
    FaultEvent, FaultInjectors, FaultKind, FaultSchedule, PlantFault, SensorFault, SensorTarget,
};
use ehas_hil::model::{FrictionCompensation, ValveKind};
use ehas_hil::rt::engine::{Engine, PlantMode, Received, BANK_MIN_ACTUATORS};
use ehas_hil::wire::{self, CommandFrame};

const N: usize = 20;
const TICKS: u64 = 1500;

fn plant() -> HilConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel-ehsv.toml");
    let ehsv = HilConfig::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
    let base = HilConfig::load(&path, &["watchdog.timeout_s=0.02".to_string()])
        .unwrap_or_else(|e| panic!("{e}"));
    let mut cfg = base.replicated(N).unwrap_or_else(|e| panic!("{e}"));
    for (i, a) in cfg.actuators.iter_mut().enumerate() {
        let x = i as f64;
        let p = &mut a.params;
        p.area_head_m2 *= 1.0 + 0.02 * x;
        p.stroke_m *= 0.5 + 0.05 * x;
        p.valve_deadband_ma = 0.05 * (i % 3) as f64;
        if i % 4 == 1 {
            p.friction_compensation = FrictionCompensation::Paper;
        }
        if i % 5 == 2 {
            p.leak_internal_m3_s_pa = 3e-12;
        }
        a.initial_position_m = (0.1 + 0.04 * x) * p.stroke_m;
    }
    for i in [3, 11] {
        let name = cfg.actuators[i].name.clone();
        cfg.actuators[i] = ehsv.first().clone();
        cfg.actuators[i].name = name;
        assert_eq!(cfg.actuators[i].params.valve_kind, ValveKind::FlapperNozzle);
    }
    cfg.actuators[17].mode = Some(PlantMode::Reference);
    cfg.actuators[18].mode = Some(PlantMode::Shadow);
    cfg
}

fn schedule(cfg: &HilConfig) -> FaultSchedule {
    let mut s = FaultSchedule::empty();
    let name = |i: usize| cfg.actuators[i].name.clone();
    let ev = |kind, start: u64, end: u64, magnitude: f64| FaultEvent {
        end_tick: Some(end),
        ..FaultEvent::new(kind, start, magnitude)
    };
    let plan = [
        (
            0,
            ev(
                FaultKind::Plant(PlantFault::InternalLeakage),
                100,
                600,
                5e-12,
            ),
        ),
        (
            4,
            ev(FaultKind::Plant(PlantFault::SupplyDrop), 200, 900, 3e6),
        ),
        (
            5,
            ev(FaultKind::Plant(PlantFault::ValveGainLoss), 50, 1200, 0.4),
        ),
        (
            6,
            ev(FaultKind::Plant(PlantFault::FrictionGrowth), 300, 800, 2.0),
        ),
        (
            7,
            ev(FaultKind::Plant(PlantFault::NullBiasDrift), 0, 1000, 0.5),
        ),
        (
            8,
            ev(
                FaultKind::Plant(PlantFault::ExternalLeakage),
                400,
                1400,
                2e-12,
            ),
        ),
        (
            9,
            ev(
                FaultKind::Sensor(SensorTarget::Lvdt, SensorFault::Noise),
                0,
                1500,
                2e-5,
            ),
        ),
        (
            10,
            ev(
                FaultKind::Sensor(SensorTarget::PressureHead, SensorFault::Bias),
                10,
                700,
                1e5,
            ),
        ),
    ];
    for (i, e) in plan {
        s.push_for(e, Some(&name(i)))
            .unwrap_or_else(|e| panic!("{e}"));
    }
    s
}

/// The sample of tick `k` (`None`: nothing received).
fn command(k: u64) -> Option<CommandFrame> {
    if (600..640).contains(&k) {
        return None; // a gap: the watchdog trips
    }
    let mut c = CommandFrame::default();
    c.header.sequence = k;
    c.header.count = if (300..320).contains(&k) {
        12
    } else {
        N as u32
    };
    if k == 700 {
        c.header.version = 0; // refused as a whole
    }
    for (i, e) in c.entries[..N].iter_mut().enumerate() {
        let t = k as f64 * 1e-3;
        e.current_ma = 6.0 * (2.0 * std::f64::consts::PI * (0.8 + 0.1 * i as f64) * t).sin();
        e.load_n = if (k / 200 + i as u64).is_multiple_of(3) {
            2000.0
        } else {
            0.0
        };
        if (k + i as u64).is_multiple_of(97) {
            e.current_ma = f64::NAN; // rejected for this actuator only
        }
    }
    Some(c)
}

#[test]
fn the_bank_changes_no_bit_of_the_engine_tick() {
    let cfg = plant();
    let s = schedule(&cfg);
    let mut banked = Engine::with_faults(&cfg, PlantMode::Simplified, &s);
    let mut alone = banked.clone().unbanked();
    // 16 simplified gt-fuel actuators, of which two flapper-nozzle ones are not eligible
    assert_eq!(banked.banked_actuators(), 16);
    assert_eq!(alone.banked_actuators(), 0);
    assert!(!banked.bank_shares_constants(), "every lane differs");
    let (mut rejected, mut stale) = (0, 0);
    for k in 0..TICKS {
        let c = command(k);
        let a = alone.tick(c.as_ref(), false).clone();
        let b = banked.tick(c.as_ref(), false);
        assert_eq!(b, &a, "tick {k}");
        rejected += a
            .actuators
            .iter()
            .filter(|o| matches!(o.received, Received::Rejected(_)))
            .count();
        stale += a
            .feedback
            .active()
            .iter()
            .filter(|f| f.status & wire::FB_STALE_COMMAND != 0)
            .count();
    }
    assert_eq!(banked.counters(), alone.counters());
    assert!(
        rejected > N && stale > N,
        "rejected {rejected}, stale {stale}"
    );
    for i in 0..N {
        assert_eq!(banked.actuator_counters(i), alone.actuator_counters(i));
        assert_eq!(
            banked.faults(i).active_mask(),
            alone.faults(i).active_mask()
        );
    }
}

/// The second schedule [`faults_swapped_in_and_ramped_reach_the_lanes`] swaps in: ramps,
/// and events already under way at the swap.
fn second_schedule(cfg: &HilConfig) -> FaultSchedule {
    let mut s = FaultSchedule::empty();
    let plan = [
        (0, PlantFault::SupplyDrop, 300, 2e6, 0),
        (2, PlantFault::InternalLeakage, 420, 4e-12, 60),
        (5, PlantFault::ValveGainLoss, 380, 0.3, 60),
        (4, PlantFault::FrictionGrowth, 450, 1.5, 120),
    ];
    for (i, kind, start, magnitude, ramp_ticks) in plan {
        let e = FaultEvent {
            end_tick: Some(start + 200),
            ramp_ticks,
            ..FaultEvent::new(FaultKind::Plant(kind), start, magnitude)
        };
        s.push_for(e, Some(&cfg.actuators[i].name))
            .unwrap_or_else(|e| panic!("{e}"));
    }
    s
}

/// The bank's lanes take an actuator's plant faults only when the injector evaluated them
/// anew (`Actuator::faults_version`): a ramp changes them every tick (one is under way at
/// the swap, on actuator 5, and two start after it), and a swap brings in an injector that
/// may already hold an evaluation of its own (here: evaluated at the very tick of the swap
/// before it), which must still reach the lane (actuator 0's supply drop changes at the
/// swap from 4 to 2 MPa). Every actuator of the plan is banked.
#[test]
fn faults_swapped_in_and_ramped_reach_the_lanes() {
    const SWAP_AT: u64 = 400;
    let cfg = plant();
    let mut banked = Engine::with_faults(&cfg, PlantMode::Simplified, &s_first(&cfg));
    let mut alone = banked.clone().unbanked();
    let names: Vec<String> = cfg.actuators.iter().map(|a| a.name.clone()).collect();
    let next = FaultInjectors::new(&second_schedule(&cfg), &names, 1e-3);
    let (mut next_b, mut next_a) = (next.clone(), next);
    for n in next_b
        .per_actuator
        .iter_mut()
        .chain(&mut next_a.per_actuator)
    {
        let _ = n.plant_faults(SWAP_AT);
    }
    for k in 0..700 {
        if k == SWAP_AT {
            banked.swap_faults(&mut next_b);
            alone.swap_faults(&mut next_a);
        }
        let c = command(k);
        let a = alone.tick(c.as_ref(), false).clone();
        assert_eq!(banked.tick(c.as_ref(), false), &a, "tick {k}");
    }
}

/// The first schedule of the swap test: a supply drop on actuator 0 from tick 350 on (under
/// way at the swap, and replaced by the second schedule's).
fn s_first(cfg: &HilConfig) -> FaultSchedule {
    let mut s = FaultSchedule::empty();
    let e = FaultEvent::new(FaultKind::Plant(PlantFault::SupplyDrop), 350, 4e6);
    s.push_for(e, Some(&cfg.actuators[0].name))
        .unwrap_or_else(|e| panic!("{e}"));
    s
}

/// 16 actuators of one parameter set: the bank reads their constants once (one run), with
/// the plan's faults, commands and watchdog trip, and changes no bit of the engine's tick.
#[test]
fn a_bank_of_one_parameter_set_shares_its_constants() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
    let base = HilConfig::load(&path, &["watchdog.timeout_s=0.02".to_string()])
        .unwrap_or_else(|e| panic!("{e}"));
    let mut cfg = base.replicated(N).unwrap_or_else(|e| panic!("{e}"));
    for (i, a) in cfg.actuators.iter_mut().enumerate() {
        a.initial_position_m = (0.1 + 0.04 * i as f64) * a.params.stroke_m;
    }
    let mut banked = Engine::with_faults(&cfg, PlantMode::Simplified, &schedule(&cfg));
    let mut alone = banked.clone().unbanked();
    assert_eq!(banked.banked_actuators(), N);
    assert!(banked.bank_shares_constants());
    for k in 0..TICKS {
        let c = command(k);
        let a = alone.tick(c.as_ref(), false).clone();
        assert_eq!(banked.tick(c.as_ref(), false), &a, "tick {k}");
    }
}

#[test]
fn a_bank_needs_enough_eligible_actuators() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
    let one = HilConfig::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
    let e = Engine::new(&one, PlantMode::Simplified);
    const { assert!(BANK_MIN_ACTUATORS > 1) };
    assert_eq!(e.banked_actuators(), 0);
    let two = one
        .replicated(BANK_MIN_ACTUATORS)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        Engine::new(&two, PlantMode::Simplified).banked_actuators(),
        BANK_MIN_ACTUATORS
    );
    // in reference or shadow mode nothing is banked
    assert_eq!(
        Engine::new(&two, PlantMode::Reference).banked_actuators(),
        0
    );
    assert_eq!(Engine::new(&two, PlantMode::Shadow).banked_actuators(), 0);
}
