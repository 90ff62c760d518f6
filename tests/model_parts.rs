//! Each part of the actuator tested alone (issue 8, item 1): the valve stage driven by a
//! scripted current, the rigid piston driven by a scripted force, the algebraic and the stiff
//! hydraulics with fixed supply, return and load, the sensors' operations, and the valve kind
//! in the configuration.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::faults::SensorTarget;
use ehas_hil::model::hydraulics::algebraic::{AlgebraicHydraulics, Branch, Chamber};
use ehas_hil::model::hydraulics::stiff::StiffHydraulics;
use ehas_hil::model::mechanics::rigid_piston::{Mode, RigidPiston};
use ehas_hil::model::ode::{StateVec, PH, VA, XA};
use ehas_hil::model::orifice::flow_sqrt;
use ehas_hil::model::sensors::{
    analog_reading, Backlash, SensorReadings, LVDT, PRESSURE_HEAD, PRESSURE_ROD,
};
use ehas_hil::model::valve::proportional::ProportionalValve;
use ehas_hil::model::{Params, PlantFaults, ValveKind, ValveStage};

fn load(file: &str, sets: &[&str]) -> HilConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config")
        .join(file);
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    HilConfig::load(&path, &sets).unwrap_or_else(|e| panic!("{e}"))
}

fn gt() -> Params {
    load("gt-fuel.toml", &[]).first().params.clone()
}

// ---------------------------------------------------------------------------------------
// Valve stage

/// The analytic unit-step response of `wn^2 / (s^2 + 2 zeta wn s + wn^2)` at `t` (any
/// damping).
fn step_response(wn: f64, zeta: f64, t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    if zeta < 1.0 {
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let phi = zeta.acos();
        1.0 - (-zeta * wn * t).exp() / (1.0 - zeta * zeta).sqrt() * (wd * t + phi).sin()
    } else if zeta == 1.0 {
        1.0 - (-wn * t).exp() * (1.0 + wn * t)
    } else {
        let b = wn * (zeta * zeta - 1.0).sqrt();
        let (s1, s2) = (-zeta * wn + b, -zeta * wn - b);
        1.0 + (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s1 - s2)
    }
}

/// A scripted current (a step up at 0, a step down at `t_down`) through the proportional
/// stage: the lagged current matches the analytic second-order response (superposition of
/// two steps) at every step end and, with the midpoint variant, at every half step, for
/// under-, critically and over-damped lags, at the tick and at the reference substep.
#[test]
fn valve_stage_follows_the_analytic_second_order_step_response() {
    for zeta in [0.4, 0.7, 1.0, 1.6] {
        for h in [1e-3, 1e-5] {
            let mut p = gt();
            p.valve_zeta = zeta;
            p.valve_null_bias_ma = 0.0;
            let wn = p.valve_wn_rad_s;
            let faults = PlantFaults::default();
            let (i_up, i_down) = (6.0, -2.0);
            let steps = if h == 1e-3 { 60 } else { 3000 };
            let t_down = (steps / 2) as f64 * h;
            let analytic = |t: f64| {
                i_up * step_response(wn, zeta, t)
                    + (i_down - i_up) * step_response(wn, zeta, t - t_down)
            };
            let mut v = ProportionalValve::new(&p, h);
            let mut mid = ProportionalValve::new(&p, h);
            let mut peak = 0.0f64;
            for k in 0..steps {
                let t0 = k as f64 * h;
                let cmd = v.command_ma(if t0 < t_down { i_up } else { i_down }, &faults);
                v.advance(cmd, 1.0);
                let [fn0, fn_half, fn1] = mid.advance_with_midpoint(cmd, 1.0);
                let t1 = t0 + h;
                let e = (v.lagged_current_ma() - analytic(t1)).abs();
                peak = peak.max(v.lagged_current_ma().abs());
                assert!(e < 1e-9, "zeta {zeta} h {h} step {k}: error {e} mA");
                // the midpoint variant: the same lag, and its flow numbers at t, t+h/2, t+h
                assert_eq!(mid.lagged_current_ma(), v.lagged_current_ma());
                let params = v.params();
                let fn_at = |i: f64| params.flow_number(i, 1.0);
                assert_eq!(fn1, fn_at(v.lagged_current_ma()));
                assert!((fn0 - fn_at(analytic(t0))).abs() <= 1e-9 * params.fn_per_ma);
                assert!((fn_half - fn_at(analytic(t0 + 0.5 * h))).abs() <= 1e-9 * params.fn_per_ma);
            }
            // the lag did move: the comparison is not of two zeros
            assert!(peak > 3.0, "zeta {zeta} h {h}: peak {peak} mA");
        }
    }
}

/// The stage's static map: null bias and the faulted extra bias join the command, the dead
/// band and the saturation shape the lagged current, the gain factor scales the flow number;
/// [`ValveStage`] of the default kind is the proportional stage.
#[test]
fn valve_stage_bias_dead_band_saturation_and_gain() {
    let mut p = gt();
    p.valve_null_bias_ma = 0.3;
    p.valve_deadband_ma = 0.2;
    let faults = PlantFaults {
        extra_null_bias_ma: 0.1,
        valve_gain_factor: 0.5,
        ..PlantFaults::default()
    };
    let mut stage = ValveStage::new(&p, 1e-3);
    assert_eq!(stage.kind(), ValveKind::Proportional);
    let cmd = stage.command_ma(2.0, &faults);
    assert_eq!(cmd, 2.0 + 0.3 + 0.1);
    let mut fnum = 0.0;
    for _ in 0..400 {
        fnum = stage.advance(cmd, &faults);
    }
    // settled at the command, less the dead band, times the gain
    let want = p.valve_fn_per_ma * 0.5 * (cmd - 0.2);
    assert!((fnum - want).abs() < 1e-12 * want.abs(), "{fnum} vs {want}");
    assert!((stage.lagged_current_ma() - cmd).abs() < 1e-9);
    // saturation at i_max
    let big = stage.command_ma(10.0 * p.valve_i_max_ma, &faults);
    for _ in 0..400 {
        fnum = stage.advance(big, &faults);
    }
    let sat = p.valve_fn_per_ma * 0.5 * p.valve_i_max_ma;
    assert!((fnum - sat).abs() < 1e-12 * sat, "{fnum} vs {sat}");
    // inside the dead band: closed
    stage.reset();
    let small = stage.command_ma(-0.45, &faults); // -0.45 + 0.4 of bias = -0.05
    for _ in 0..400 {
        fnum = stage.advance(small, &faults);
    }
    assert_eq!(fnum, 0.0);
}

// ---------------------------------------------------------------------------------------
// Mechanics

/// One forward-Euler step of the piston alone under the hydraulic force `force_n`.
fn piston_step(piston: &mut RigidPiston, s: &mut StateVec, force_n: f64, load_n: f64, h: f64) {
    let k = piston.step(load_n, &PlantFaults::default());
    let (dva, dxa) = k.derivatives(s, force_n, piston.mode());
    s[VA] += h * dva;
    s[XA] += h * dxa;
    piston.events(&k, s, |_| force_n);
}

/// A scripted force ramp on a stuck piston: it stays put while the net force is within the
/// breakaway friction and breaks away at the first step boundary where it exceeds it; the
/// acceleration while sliding is (F - L - B v - Fc)/M.
#[test]
fn piston_breaks_away_at_the_static_friction() {
    let p = gt();
    assert!(p.static_n > p.coulomb_n && p.coulomb_n > 0.0);
    let mut piston = RigidPiston::new(&p);
    let load_n = 100.0;
    let k = piston.step(load_n, &PlantFaults::default());
    // the load the piston feels includes ambient pressure on the rod's cross-section
    let ambient = p.ambient_pa * (p.area_head_m2 - p.area_rod_m2);
    assert_eq!(k.load, load_n + ambient);
    let x0 = 0.02;
    let mut s: StateVec = [0.0, 0.0, 0.0, x0];
    let h = 1e-5;
    let rate_n_per_s = 2.0e5; // 2 N per step
    let mut broke_at = None;
    for step in 0..10_000 {
        let f = rate_n_per_s * step as f64 * h;
        let net = f - k.load;
        let was_stuck = piston.mode() == Mode::Stuck;
        piston_step(&mut piston, &mut s, f, load_n, h);
        if was_stuck && piston.mode() == Mode::Stuck {
            assert_eq!(
                (s[VA], s[XA]),
                (0.0, x0),
                "moved while stuck at step {step}"
            );
            assert!(
                net <= p.static_n,
                "still stuck at net force {net} N > static"
            );
        }
        if was_stuck && piston.mode() != Mode::Stuck {
            assert!(
                net > p.static_n,
                "broke away at {net} N, static {}",
                p.static_n
            );
            assert!(
                net - rate_n_per_s * h <= p.static_n,
                "broke away a step late"
            );
            assert_eq!(piston.mode(), Mode::Sliding(1.0));
            broke_at = Some(f);
            break;
        }
    }
    let f = broke_at.expect("the ramp breaks the piston away");
    // sliding: the acceleration of the force balance
    let v = 0.01;
    let s: StateVec = [0.0, 0.0, v, x0];
    let (dva, dxa) = k.derivatives(&s, f, Mode::Sliding(1.0));
    let want = (f - k.load - p.viscous_n_s_per_m * v - p.coulomb_n) / p.mass_kg;
    assert!((dva - want).abs() <= 1e-12 * want.abs(), "{dva} vs {want}");
    assert_eq!(dxa, v);
}

/// A large scripted force drives the piston into the extend stop: it ends exactly at the
/// stroke with zero velocity (inelastic), stays there while pushed, and leaves it when the
/// force reverses; the same at the retract stop.
#[test]
fn piston_stops_at_the_end_stops() {
    let p = gt();
    let mut piston = RigidPiston::new(&p);
    let h = 1e-5;
    let push = 20.0 * p.static_n + 1000.0;
    let mut s: StateVec = [0.0, 0.0, 0.0, 0.5 * p.stroke_m];
    let mut hit = None;
    for step in 0..200_000 {
        piston_step(&mut piston, &mut s, push, 0.0, h);
        assert!(s[XA] <= p.stroke_m && s[XA] >= 0.0);
        if s[XA] == p.stroke_m {
            hit = Some(step);
            break;
        }
    }
    assert!(hit.is_some(), "never reached the stop: {s:?}");
    assert_eq!(s[VA], 0.0);
    for _ in 0..100 {
        piston_step(&mut piston, &mut s, push, 0.0, h);
        assert_eq!((s[XA], s[VA]), (p.stroke_m, 0.0));
    }
    // reverse: off the stop, retracting, then into the retract stop
    let mut left = false;
    for _ in 0..400_000 {
        piston_step(&mut piston, &mut s, -push, 0.0, h);
        left |= s[XA] < p.stroke_m && s[VA] < 0.0;
        if s[XA] == 0.0 {
            break;
        }
    }
    assert!(left);
    assert_eq!((s[XA], s[VA]), (0.0, 0.0));
    // the massless form stops the same way
    let (x, stopped, at_retract, at_extend) = piston.advance(p.stroke_m - 1e-4, 1.0, 1e-3);
    assert_eq!(
        (x, stopped, at_retract, at_extend),
        (p.stroke_m, true, false, true)
    );
    let (x, stopped, at_retract, at_extend) = piston.advance(1e-4, -1.0, 1e-3);
    assert_eq!(
        (x, stopped, at_retract, at_extend),
        (0.0, true, true, false)
    );
    let (x, stopped, ..) = piston.advance(0.02, 0.1, 1e-3);
    assert_eq!((x, stopped), (0.02 + 0.1 * 1e-3, false));
}

// ---------------------------------------------------------------------------------------
// Hydraulics

/// With fixed supply, return and load, the algebraic pressures satisfy the force balance of
/// ehas-model.md sections 3 and 4, `PH AH - PR AR = L + p_amb (AH - AR)`, and the branch
/// relation `PH + r^2 PR = K`; the velocity is the head land's flow over `AH`. Extending,
/// retracting, with leakage (the rudder set), and with an aiding load beyond what the fluid
/// holds (a chamber at the floor, the balance kept by the other).
#[test]
fn algebraic_pressures_satisfy_the_force_balance() {
    for file in ["gt-fuel.toml", "rudder-skydrol-ld4.toml"] {
        let p = load(file, &[]).first().params.clone();
        let piston = RigidPiston::new(&p);
        let (ps, pl) = (p.supply_pa, p.return_pa);
        let (ah, ar) = (p.area_head_m2, p.area_rod_m2);
        let r2 = (ah / ar) * (ah / ar);
        let leaky = p.leak_internal_m3_s_pa != 0.0 || p.leak_external_m3_s_pa != 0.0;
        let fnum = 0.5 * p.valve_fn_per_ma * p.valve_i_max_ma;
        for (sign, load_n) in [(1.0, 0.0), (1.0, 0.3 * ps * ah), (-1.0, 0.2 * ps * ar)] {
            let mut hyd = AlgebraicHydraulics::new(&p);
            let l_eff = piston.external_load_n(load_n);
            // at rest: the friction terms are zero and the load is the external one
            let terms = piston.load_terms(load_n, 0.0, &PlantFaults::default());
            assert_eq!(terms.effective_n, l_eff);
            let sol = hyd.solve(sign * fnum, ps, pl, &terms);
            let (ph, pr) = (sol.p_head_pa, sol.p_rod_pa);
            let balance = ph * ah - pr * ar - l_eff;
            assert!(
                balance.abs() <= 1e-9 * ps * ah,
                "{file} Fn {sign} L {load_n}: force balance off by {balance} N"
            );
            assert_eq!(sol.floored, None);
            let branch = if sign > 0.0 {
                Branch::Extend
            } else {
                Branch::Retract
            };
            assert_eq!(hyd.branch(), branch);
            if !leaky {
                let k = match branch {
                    Branch::Extend => ps + r2 * pl,
                    Branch::Retract => r2 * ps + pl,
                };
                assert!(
                    (ph + r2 * pr - k).abs() <= 1e-9 * k,
                    "{file}: branch relation"
                );
                let fs = match branch {
                    Branch::Extend => flow_sqrt(ps - ph, p.valve_p_tr_pa),
                    Branch::Retract => flow_sqrt(ph - pl, p.valve_p_tr_pa),
                };
                // model version 5: the head land's flow_sqrt times fnum/AH, within the last
                // bits of the head flow over AH
                assert_eq!(sol.velocity_m_s, fs * (sign * fnum / ah));
                let quotient = sign * fnum * fs / ah;
                assert!(
                    (sol.velocity_m_s - quotient).abs() <= 2.0 * f64::EPSILON * quotient.abs(),
                    "{file}: {} against {quotient}",
                    sol.velocity_m_s
                );
            }
            assert_eq!(sol.velocity_m_s > 0.0, sign > 0.0);
        }
        // an aiding load the fluid cannot hold: the head end (the chamber it pulls on) is at
        // the floor, the rod end carries the load
        let mut hyd = AlgebraicHydraulics::new(&p);
        let l_eff = piston.external_load_n(-1.5 * ps * ar);
        let terms = piston.load_terms(-1.5 * ps * ar, 0.0, &PlantFaults::default());
        let sol = hyd.solve(fnum, ps, pl, &terms);
        assert_eq!(sol.floored, Some(Chamber::Head), "{file}");
        assert_eq!(sol.p_head_pa, p.pressure_floor_pa);
        let balance = sol.p_head_pa * ah - sol.p_rod_pa * ar - l_eff;
        assert!(
            balance.abs() <= 1e-9 * ps * ah,
            "{file}: floored balance {balance}"
        );
        // a piston against a stop dead-heads the branch: no flow
        let ports = hyd.ports(&sol, 0.0, true, ps, pl);
        assert_eq!(
            (ports.p_head_pa, ports.p_rod_pa, ports.q_head_m3_s),
            (ps, pl, 0.0)
        );
    }
}

/// The stiff hydraulics alone, with the piston's slice held: a closed valve and a piston at
/// rest leave the pressures still; a moving piston compresses the chamber it moves into at
/// `Kb/V A v`; an open valve fills the head at `Kb/VH Qh`.
#[test]
fn stiff_chamber_pressures_follow_the_flows() {
    let p = gt();
    let hyd = StiffHydraulics::new(&p).step(p.supply_pa, p.return_pa, &PlantFaults::default());
    let x = 0.02;
    let (ph, pr) = (3.0e6, 1.5e6);
    let vh = p.area_head_m2 * x + p.pipe_volume_m3;
    let vr = p.area_rod_m2 * (p.stroke_m - x) + p.pipe_volume_m3;
    let kb = p.bulk_modulus_pa;
    let (dph, dpr, force) = hyd.derivatives(&[ph, pr, 0.0, x], 0.0);
    assert_eq!((dph, dpr), (0.0, 0.0));
    assert_eq!(force, ph * p.area_head_m2 - pr * p.area_rod_m2);
    let v = 0.05;
    let (dph, dpr, _) = hyd.derivatives(&[ph, pr, v, x], 0.0);
    assert!((dph + kb / vh * p.area_head_m2 * v).abs() <= 1e-12 * dph.abs());
    assert!((dpr - kb / vr * p.area_rod_m2 * v).abs() <= 1e-12 * dpr.abs());
    let fnum = p.valve_fn_per_ma * 5.0;
    let (dph, dpr, _) = hyd.derivatives(&[ph, pr, 0.0, x], fnum);
    let (qh, qr) = hyd.valve_flows(fnum, ph, pr);
    assert!(qh > 0.0 && qr > 0.0);
    assert!((dph - kb / vh * qh).abs() <= 1e-12 * dph.abs());
    assert!((dpr + kb / vr * qr).abs() <= 1e-12 * dpr.abs());
    // at the floor a chamber does not fall further
    let mut s: StateVec = [p.pressure_floor_pa - 10.0, pr, 0.0, x];
    assert!(hyd.clamp_to_floor(&mut s));
    assert_eq!(s[PH], p.pressure_floor_pa);
    let (dph, _, _) = hyd.derivatives(&s, -fnum);
    assert!(dph >= 0.0);
}

// ---------------------------------------------------------------------------------------
// Sensors

/// The sensor channels are the fault targets' indices; the analog front end and the
/// linkage's play.
#[test]
fn sensors_channels_front_end_and_backlash() {
    assert_eq!(SensorTarget::Lvdt.index(), LVDT);
    assert_eq!(SensorTarget::PressureHead.index(), PRESSURE_HEAD);
    assert_eq!(SensorTarget::PressureRod.index(), PRESSURE_ROD);
    let r = SensorReadings::from_channels([1.0, 2.0, 3.0]);
    assert_eq!((r.position_m, r.p_head_pa, r.p_rod_pa), (1.0, 2.0, 3.0));
    assert_eq!(analog_reading(2.0e6, 0.05, 1.0e4), 2.0e6 * 1.05 + 1.0e4);
    // play of 2 mm: the output waits until the input is 1 mm away, then follows 1 mm behind
    let mut b = Backlash::default();
    assert!(b.is_released());
    assert_eq!(b.apply(Some(2e-3), 0.010), 0.010);
    assert_eq!(b.apply(Some(2e-3), 0.0105), 0.010);
    assert_eq!(b.apply(Some(2e-3), 0.012), 0.012 - 1e-3);
    assert_eq!(b.apply(Some(2e-3), 0.0115), 0.012 - 1e-3);
    assert_eq!(b.apply(Some(2e-3), 0.009), 0.009 + 1e-3);
    // released without play
    assert_eq!(b.apply(None, 0.005), 0.005);
    assert!(b.is_released());
}

// ---------------------------------------------------------------------------------------
// Configuration

/// `[valve] kind` is `proportional` when absent and when given, is written back by the
/// configuration, and an unknown kind is a one-line error naming the file, the key, the value
/// and the known kinds.
#[test]
fn valve_kind_in_the_configuration() {
    let cfg = load("gt-fuel.toml", &[]);
    assert_eq!(cfg.first().params.valve_kind, ValveKind::Proportional);
    let text = cfg.to_toml();
    assert!(text.contains("kind = \"proportional\""), "{text}");
    let explicit = load("gt-fuel.toml", &["valve.kind=\"proportional\""]);
    assert_eq!(explicit.first().params, cfg.first().params);

    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-model-parts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml"),
    )
    .unwrap();
    // the file without the key: the default kind, the same parameters
    let without: String = src
        .lines()
        .filter(|l| !l.trim_start().starts_with("kind ="))
        .map(|l| format!("{l}\n"))
        .collect();
    let absent = dir.join("no-kind.toml");
    std::fs::write(&absent, &without).unwrap();
    let cfg_absent = HilConfig::load(&absent, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        cfg_absent.first().params.valve_kind,
        ValveKind::Proportional
    );
    assert_eq!(cfg_absent.first().params, cfg.first().params);
    // an unknown kind
    let bad = without.replacen("[valve]\n", "[valve]\nkind = \"no_such_valve\"\n", 1);
    assert_ne!(bad, without);
    let path = dir.join("bad-kind.toml");
    std::fs::write(&path, bad).unwrap();
    let err = HilConfig::load(&path, &[])
        .expect_err("unknown kind")
        .to_string();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!err.contains('\n'), "one line: {err}");
    for part in [
        "bad-kind.toml",
        "valve.kind",
        "no_such_valve",
        "must be one of proportional",
    ] {
        assert!(err.contains(part), "{err:?} lacks {part:?}");
    }
    let names: Vec<&str> = ValveKind::ALL.iter().map(|k| k.as_str()).collect();
    assert!(err.ends_with(&names.join(", ")), "{err}");
}

#[test]
fn every_valve_kind_has_its_own_abi_code() {
    let mut codes: Vec<u32> = ValveKind::ALL.iter().map(|k| k.code()).collect();
    for k in ValveKind::ALL {
        assert_eq!(ValveKind::from_code(k.code()), Some(k), "{}", k.as_str());
    }
    codes.sort_unstable();
    codes.dedup();
    assert_eq!(codes.len(), ValveKind::ALL.len(), "two kinds share a code");
    assert_eq!(ValveKind::from_code(0), None, "0 is no kind");
    assert_eq!(
        ValveKind::Proportional.code(),
        ehas_hil::wire::VALVE_PROPORTIONAL
    );
    assert_eq!(ValveKind::Proportional.command_flags(), 0, "a current only");
}
