//! The on/off valve actuator of seed 003 against the spec's analytic results: the hold band
//! under load, the steady speeds with one valve held open, the opening integral of a pulse,
//! the PWM edges inside the tick, and determinism.

use ehas_hil::config::HilConfig;
use ehas_hil::model::{AnyPlant, ModelKind, Params, Plant, PlantInputs, PwmCommand};

const BAR: f64 = 1e5;
const P_AMB: f64 = 101_325.0;

fn params() -> Params {
    let cfg = HilConfig::load(std::path::Path::new("hil-config/onoff-pwm.toml"), &[])
        .expect("onoff-pwm.toml loads");
    cfg.first().params.clone()
}

fn plant(p: &Params) -> AnyPlant {
    let mut m = AnyPlant::new(ModelKind::Reference, p);
    m.reset(
        &ehas_hil::model::InitialState::at(0.075),
        &PlantInputs::at_rest(p),
    );
    m
}

fn bits(p: &Params, b: u32) -> PlantInputs {
    PlantInputs {
        valve_bits: b,
        ..PlantInputs::at_rest(p)
    }
}

#[test]
fn the_hold_band_under_load_is_the_friction_band() {
    // spec S1: both valves off, P1 in [(Ps A2 + FL - fd)/A1, (Ps A2 + FL + fd)/A1] (gauge):
    // a pressure inside the band holds the piston, one outside moves it
    let p = params();
    let (ps_g, a1, a2, fd) = (
        p.supply_pa - P_AMB,
        p.area_head_m2,
        p.area_rod_m2,
        p.coulomb_n,
    );
    for load in [0.0, 500.0, -300.0] {
        let lo = (ps_g * a2 + load - fd) / a1 + P_AMB;
        let hi = (ps_g * a2 + load + fd) / a1 + P_AMB;
        for (p1, moves) in [
            (lo + 0.01 * BAR, false),
            (hi - 0.01 * BAR, false),
            (lo - 0.05 * BAR, true),
            (hi + 0.05 * BAR, true),
        ] {
            let mut m = AnyPlant::new(ModelKind::Reference, &p);
            let inputs = PlantInputs {
                load_n: load,
                ..bits(&p, 0)
            };
            let init = ehas_hil::model::InitialState {
                position_m: 0.075,
                p_head_pa: Some(p1),
                p_rod_pa: None,
            };
            m.reset(&init, &inputs);
            let mut o = m.outputs();
            for _ in 0..50 {
                o = m.step(&inputs, p.tick_s);
            }
            let moved = (o.position_m - 0.075).abs() > 1e-9;
            assert_eq!(
                moved,
                moves,
                "load {load} N, P1 {} bar g: moved {moved}",
                (p1 - P_AMB) / BAR
            );
            if !moves {
                assert_eq!(o.p_head_pa, p1, "a held piston with closed valves keeps P1");
            }
        }
    }
}

fn steady(p: &Params, b: u32) -> (f64, f64) {
    let mut m = plant(p);
    let mut o = m.outputs();
    for _ in 0..300 {
        o = m.step(&bits(p, b), p.tick_s);
    }
    (o.velocity_m_s, (o.p_head_pa - P_AMB) / BAR)
}

#[test]
fn one_valve_held_open_gives_the_steady_speeds() {
    // spec S1 (derived, 0.1 %): valve 1: 25.342 mm/s at 27.430 bar g; valve 2: -24.798 mm/s
    // at 24.586 bar g
    let p = params();
    let (v1, p1) = steady(&p, 1);
    assert!(
        (v1 * 1e3 - 25.342).abs() < 0.001 * 25.342,
        "extend {} mm/s",
        v1 * 1e3
    );
    assert!((p1 - 27.430).abs() < 0.001 * 27.430, "extend P1 {p1} bar g");
    let (v2, p2) = steady(&p, 2);
    assert!(
        (v2 * 1e3 + 24.798).abs() < 0.001 * 24.798,
        "retract {} mm/s",
        v2 * 1e3
    );
    assert!(
        (p2 - 24.586).abs() < 0.001 * 24.586,
        "retract P1 {p2} bar g"
    );
}

/// The opening integral of valve 1 over a pulse of `t_on_ms`, from the model's outputs at
/// 10 us steps (trapezoids; Kvout is piecewise linear with kinks on whole 10 us steps here).
fn opening_integral_ms(p: &Params, t_on_ms: f64) -> f64 {
    let mut m = plant(p);
    let dt = 1e-5;
    let n_on = (t_on_ms * 1e-3 / dt).round() as usize;
    let mut prev = 0.0;
    let mut sum = 0.0;
    for i in 0..2000 {
        let b = u32::from(i < n_on);
        let o = m.step(&bits(p, b), dt);
        sum += 0.5 * (prev + o.valve_opening_1) * dt;
        prev = o.valve_opening_1;
    }
    sum * 1e3
}

#[test]
fn the_opening_integral_of_a_pulse_is_the_spec_formula() {
    // spec 2.1: T_on >= 4 ms: T_on - 2 ms; 2 < T_on < 4 ms: (T_on - 2)^2 / 2 ms; T_on <= 2: 0
    let p = params();
    for t_on in [1.0, 2.0, 2.6, 3.0, 3.5, 4.0, 6.0, 10.0] {
        let want = if t_on >= 4.0 {
            t_on - 2.0
        } else if t_on > 2.0 {
            (t_on - 2.0) * (t_on - 2.0) / 2.0
        } else {
            0.0
        };
        let got = opening_integral_ms(&p, t_on);
        assert!(
            (got - want).abs() < 1e-9,
            "T_on {t_on} ms: {got} ms, want {want} ms"
        );
    }
}

fn pwm(duty: f64, hz: f64) -> Option<PwmCommand> {
    Some(PwmCommand {
        duty,
        hz,
        direction: 1,
        phase: 0.0,
    })
}

#[test]
fn pwm_edges_fall_inside_the_tick_at_substep_resolution() {
    // a 33 Hz descriptor at 40 % and 40.05 % gives different motion inside the ticks (raw
    // bits at 1 kHz could not tell them apart: both are 12 ms on)
    let p = params();
    let run = |duty: f64| {
        let mut m = plant(&p);
        let inputs = PlantInputs {
            pwm: pwm(duty, 33.0),
            ..PlantInputs::at_rest(&p)
        };
        let mut o = m.outputs();
        for _ in 0..200 {
            o = m.step(&inputs, p.tick_s);
        }
        o.position_m
    };
    let (a, b) = (run(0.40), run(0.4005));
    assert!(b > a, "a longer on-time moves farther: {a} vs {b}");
    // a 12.12 ms pulse (40 % of 30.3 ms) is not a 12 ms or a 13 ms one
    let bits_run = |on_ticks: usize| {
        let mut m = plant(&p);
        let mut o = m.outputs();
        for i in 0..200 {
            let period = i % 30 < on_ticks;
            o = m.step(&bits(&p, u32::from(period)), p.tick_s);
        }
        o.position_m
    };
    let (lo, hi) = (bits_run(12), bits_run(13));
    assert!(
        lo < hi && a > lo.min(hi) - 1.0,
        "bits 12/13 ticks: {lo} {hi}; pwm {a}"
    );
}

#[test]
fn same_inputs_give_the_same_bits() {
    let p = params();
    let run = || {
        let mut m = plant(&p);
        let mut trace = Vec::new();
        for i in 0..500 {
            let inputs = PlantInputs {
                pwm: if i < 250 { pwm(0.37, 41.0) } else { None },
                valve_bits: 2,
                ..PlantInputs::at_rest(&p)
            };
            let o = m.step(&inputs, p.tick_s);
            trace.push((
                o.position_m.to_bits(),
                o.p_head_pa.to_bits(),
                o.valve_opening_1.to_bits(),
            ));
        }
        trace
    };
    assert_eq!(run(), run());
}

fn run_bits_with(
    p: &Params,
    f: &ehas_hil::model::PlantFaults,
    b: u32,
    ticks: usize,
) -> ehas_hil::model::PlantOutputs {
    let mut m = plant(p);
    m.set_faults(f);
    let mut o = m.outputs();
    for _ in 0..ticks {
        o = m.step(&bits(p, b), p.tick_s);
    }
    o
}

#[test]
fn the_valve_faults_act_on_the_poppets_and_the_supply() {
    use ehas_hil::model::PlantFaults;
    let p = params();
    let healthy = run_bits_with(&p, &PlantFaults::default(), 1, 300);
    let mut f = PlantFaults::default();
    f.on_off.stuck_closed[0] = true;
    let o = run_bits_with(&p, &f, 1, 300);
    assert_eq!(
        (o.position_m, o.valve_opening_1),
        (0.075, 0.0),
        "stuck closed: no motion"
    );
    let mut f = PlantFaults::default();
    f.on_off.stuck_open[1] = true;
    let o = run_bits_with(&p, &f, 0, 300);
    assert!(
        o.velocity_m_s < -0.024 && o.valve_opening_2 == 1.0,
        "stuck open: retracts"
    );
    let mut f = PlantFaults::default();
    f.on_off.weakness[0] = 0.5;
    let o = run_bits_with(&p, &f, 1, 300);
    assert_eq!(o.valve_opening_1, 0.5);
    assert!(
        o.velocity_m_s < 0.6 * healthy.velocity_m_s && o.velocity_m_s > 0.0,
        "weak coil"
    );
    let mut f = PlantFaults::default();
    f.on_off.supply_sag_pa = 5e5;
    let o = run_bits_with(&p, &f, 1, 300);
    assert_eq!(
        o.supply_pa,
        p.supply_pa - 5e5,
        "the supply sags with valve 1 open"
    );
    assert!(o.velocity_m_s < healthy.velocity_m_s);
    // slow poppet: a 10 ms pulse opens 3 ms later and for 3 ms less
    let mut f = PlantFaults::default();
    f.on_off.extra_delay_s[0] = 3e-3;
    let mut m = plant(&p);
    m.set_faults(&f);
    let mut sum = 0.0;
    for i in 0..3000 {
        let o = m.step(&bits(&p, u32::from(i < 1000)), 1e-5);
        sum += o.valve_opening_1 * 1e-5;
    }
    assert!(
        (sum * 1e3 - 5.0).abs() < 1e-6,
        "opening integral {} ms, want 10 - 2 - 3",
        sum * 1e3
    );
}
