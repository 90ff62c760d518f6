//! Physics evidence for the two plant models (issue 2, "Evidence").
//!
//! Every test here compares a model against an independent statement of what it must do (a
//! closed-form formula, an algebraic steady state solved here from scratch, the other model,
//! or a much finer run) and can fail. The scenarios are kept short where the reference model
//! runs, so the whole file stays fast in a debug build.

use std::path::PathBuf;

use ehas_hil::config::HilConfig;
use ehas_hil::model::orifice::flow_sqrt;
use ehas_hil::model::simplified::Branch;
use ehas_hil::model::{
    AnyPlant, FrictionCompensation, InitialState, Integrator, ModelKind, Plant, PlantInputs,
    PlantOutputs, ReferenceModel, SimplifiedModel,
};
use ehas_hil::scenario::{self, Drive, Profile, Scenario, Trace};
use ehas_hil::validate;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The default parameter set with `--set` style overrides.
fn cfg(sets: &[&str]) -> HilConfig {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    HilConfig::load(&root().join("hil-config/gt-fuel.toml"), &sets).unwrap()
}

fn scenario(name: &str, cfg: &HilConfig) -> Scenario {
    Scenario::load(
        &root().join(format!("hil-config/scenarios/{name}.toml")),
        cfg,
    )
    .unwrap()
}

fn run(kind: ModelKind, cfg: &HilConfig, sc: &Scenario) -> Trace {
    let mut plant = AnyPlant::new(kind, &cfg.actuators[0].params);
    scenario::run(&mut plant, kind, kind.as_str(), cfg, sc, &mut |_, _| {})
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The row at time `t_s` (rows are at `k * tick_s`).
fn at(trace: &Trace, t_s: f64) -> PlantOutputs {
    let dt = trace.rows[1].t_s - trace.rows[0].t_s;
    trace.rows[(t_s / dt).round() as usize].out
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Inputs at the configured pressures.
fn inputs(cfg: &HilConfig, current_ma: f64, load_n: f64) -> PlantInputs {
    PlantInputs {
        current_ma,
        load_n,
        supply_pa: cfg.actuators[0].params.supply_pa,
        return_pa: cfg.actuators[0].params.return_pa,
        ..PlantInputs::default()
    }
}

/// Runs the simplified model `ticks` ticks with constant inputs and returns the last outputs.
fn hold(m: &mut SimplifiedModel, inp: &PlantInputs, ticks: usize, dt: f64) -> PlantOutputs {
    let mut o = m.outputs();
    for _ in 0..ticks {
        o = m.step(inp, dt);
    }
    o
}

/// The ambient pressure's force on the rod's cross-section, `p_amb (AH - AR)`, N (spec section
/// 3: pressures are absolute, so it joins the load of every force balance).
fn ambient_force(c: &HilConfig) -> f64 {
    c.actuators[0].params.ambient_pa
        * (c.actuators[0].params.area_head_m2 - c.actuators[0].params.area_rod_m2)
}

/// A simplified model in the paper's form (friction neglected, so `L_eff = L + p_amb (AH - AR)`
/// exactly).
fn paper_model(c: &HilConfig) -> SimplifiedModel {
    let mut p = c.actuators[0].params.clone();
    p.friction_compensation = FrictionCompensation::Paper;
    SimplifiedModel::new(&p)
}

// ---------------------------------------------------------------------------------------------
// Simplified model: closed forms

#[test]
fn symmetric_areas_no_load_give_mean_pressure() {
    let c = cfg(&["cylinder.area_rod_m2=1.0e-3"]);
    let (ps, pl) = (
        c.actuators[0].params.supply_pa,
        c.actuators[0].params.return_pa,
    );
    for current in [5.0, -5.0] {
        let mut m = paper_model(&c);
        let o = hold(&mut m, &inputs(&c, current, 0.0), 50, c.tick_s());
        let mean = 0.5 * (ps + pl);
        assert!(
            rel(o.p_head_pa, mean) < 1e-12,
            "PH {} vs {mean}",
            o.p_head_pa
        );
        assert!(rel(o.p_rod_pa, mean) < 1e-12, "PR {} vs {mean}", o.p_rod_pa);
        assert!(o.velocity_m_s * current > 0.0, "moves with the current");
    }
}

#[test]
fn retract_branch_matches_closed_form() {
    let c = cfg(&[]);
    let p = &c.actuators[0].params;
    let (ah, ar, ps, pl) = (p.area_head_m2, p.area_rod_m2, p.supply_pa, p.return_pa);
    let r2 = (ah / ar) * (ah / ar);
    let k2 = r2 * ps + pl;
    for load in [0.0, 800.0, -1500.0] {
        let mut m = paper_model(&c);
        let o = hold(&mut m, &inputs(&c, -6.0, load), 50, p.tick_s);
        assert_eq!(m.branch(), Branch::Retract);
        let l_eff = load + ambient_force(&c);
        let ph = (ar * k2 + r2 * l_eff) / (ar + r2 * ah);
        let pr = (ah * k2 - l_eff) / (ar + r2 * ah);
        assert!(
            rel(o.p_head_pa, ph) < 1e-12,
            "L={load}: PH {} vs {ph}",
            o.p_head_pa
        );
        assert!(
            rel(o.p_rod_pa, pr) < 1e-12,
            "L={load}: PR {} vs {pr}",
            o.p_rod_pa
        );
        // Eq. 25: Va = Fn * flow_sqrt(PH - PL) / AH, negative (retracting)
        let fnum = p.valve_fn_per_ma * (-6.0 + p.valve_deadband_ma);
        let va = fnum * flow_sqrt(ph - pl, p.valve_p_tr_pa) / ah;
        assert!(o.velocity_m_s < 0.0);
        assert!(
            rel(o.velocity_m_s, va) < 1e-9,
            "Va {} vs {va}",
            o.velocity_m_s
        );
        // the two relations of Eq. 22 hold
        assert!((o.p_head_pa + r2 * o.p_rod_pa - k2).abs() < 1e-6 * ps);
        assert!((o.p_head_pa * ah - o.p_rod_pa * ar - l_eff).abs() < 1e-6);
    }
}

#[test]
fn stall_load_stops_and_beyond_stall_back_drives() {
    let c = cfg(&[]);
    let p = &c.actuators[0].params;
    let (ah, ar, ps, pl) = (p.area_head_m2, p.area_rod_m2, p.supply_pa, p.return_pa);
    // Extending: Va = 0 when PH = Ps; with PH = (AR K1 + r^2 L_eff)/(AR + r^2 AH),
    // K1 = Ps + r^2 PL and L_eff = L + p_amb (AH - AR) this gives
    // L_stall = Ps AH - PL AR - p_amb (AH - AR) (and then PR = PL).
    let f_amb = ambient_force(&c);
    let stall_extend = ps * ah - pl * ar - f_amb;
    // Retracting: Va = 0 when PH = PL; with K2 = r^2 Ps + PL:
    // L_stall = PL AH - Ps AR - p_amb (AH - AR).
    let stall_retract = pl * ah - ps * ar - f_amb;
    for (current, stall) in [(5.0, stall_extend), (-5.0, stall_retract)] {
        let mut m = paper_model(&c);
        let o = hold(&mut m, &inputs(&c, current, stall), 50, p.tick_s);
        assert!(
            o.velocity_m_s.abs() < 1e-9,
            "at stall ({stall} N) Va = {}",
            o.velocity_m_s
        );
        let mut m = paper_model(&c);
        let below = hold(&mut m, &inputs(&c, current, 0.5 * stall), 50, p.tick_s);
        assert!(
            below.velocity_m_s * current > 0.0,
            "below stall it follows the valve"
        );
        let mut m = paper_model(&c);
        let beyond = hold(&mut m, &inputs(&c, current, 1.2 * stall), 50, p.tick_s);
        assert!(
            beyond.velocity_m_s * current < 0.0 && beyond.flow_number * current > 0.0,
            "beyond stall the load back-drives against the valve: Va = {}, Fn = {}",
            beyond.velocity_m_s,
            beyond.flow_number
        );
    }
    // The stiff model agrees on the sign beyond stall (it has no algebraic shortcut).
    let mut r = ReferenceModel::new(p);
    let inp = inputs(&c, 5.0, 1.2 * stall_extend);
    r.reset(
        &InitialState {
            position_m: 0.025,
            p_head_pa: None,
            p_rod_pa: None,
        },
        &inp,
    );
    let mut o = r.outputs();
    for _ in 0..60 {
        o = r.step(&inp, p.tick_s);
    }
    assert!(
        o.velocity_m_s < 0.0,
        "reference back-driven: {}",
        o.velocity_m_s
    );
}

#[test]
fn branch_is_kept_when_flow_number_is_zero() {
    let c = cfg(&[]);
    let p = &c.actuators[0].params;
    let load = 1200.0;
    let (ps, pl) = (p.supply_pa, p.return_pa);
    // 1 mA: the lag's 4.6 % overshoot (zeta 0.7) on the way back to 0 stays inside the
    // 0.1 mA dead band (from 5 mA it would not, and the branch would rightly flip)
    for (current, branch) in [(-1.0, Branch::Retract), (1.0, Branch::Extend)] {
        let mut m = paper_model(&c);
        hold(&mut m, &inputs(&c, current, load), 50, p.tick_s);
        assert_eq!(m.branch(), branch);
        // current back to 0: after 100 ms the lagged current is inside the dead band
        let o = hold(&mut m, &inputs(&c, 0.0, load), 100, p.tick_s);
        assert_eq!(o.flow_number, 0.0, "inside the dead band");
        assert!(o.lagged_current_ma.abs() < p.valve_deadband_ma);
        assert_eq!(m.branch(), branch, "branch kept at Fn = 0");
        assert_eq!(o.velocity_m_s, 0.0);
        let (ph, pr) = m.solver().solve(branch, ps, pl, load + ambient_force(&c));
        assert_eq!((o.p_head_pa, o.p_rod_pa), (ph, pr));
        let other = match branch {
            Branch::Extend => Branch::Retract,
            Branch::Retract => Branch::Extend,
        };
        let (ph_other, _) = m.solver().solve(other, ps, pl, load + ambient_force(&c));
        assert!(
            (ph - ph_other).abs() > 1e5,
            "the branches are distinguishable"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Reference model: the algebraic steady state with friction in the load

/// Inverse of `flow_sqrt` (monotone) by bisection: the dP with `flow_sqrt(dP) = y`.
fn inv_flow_sqrt(y: f64, p_tr: f64) -> f64 {
    let (mut lo, mut hi) = (-1e9, 1e9);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if flow_sqrt(mid, p_tr) < y {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Steady extension without compressibility, friction and the ambient force on the rod in the
/// load: the three equations `Fn fs(Ps - PH) = AH v`, `Fn fs(PR - PL) = AR v`,
/// `PH AH - PR AR = L + p_amb (AH - AR) + B v + Fc`, solved by bisection on `v`. Returns
/// `(v, PH, PR)`.
fn steady_extension(c: &HilConfig, fnum: f64, load: f64) -> (f64, f64, f64) {
    let p = &c.actuators[0].params;
    let (ah, ar) = (p.area_head_m2, p.area_rod_m2);
    let pr_ph = |v: f64| {
        let ph = p.supply_pa - inv_flow_sqrt(ah * v / fnum, p.valve_p_tr_pa);
        let pr = p.return_pa + inv_flow_sqrt(ar * v / fnum, p.valve_p_tr_pa);
        (ph, pr)
    };
    let g = |v: f64| {
        let (ph, pr) = pr_ph(v);
        ph * ah - pr * ar - p.ambient_pa * (ah - ar) - load - p.viscous_n_s_per_m * v - p.coulomb_n
    };
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let v = 0.5 * (lo + hi);
    let (ph, pr) = pr_ph(v);
    (v, ph, pr)
}

#[test]
fn reference_steady_extension_matches_algebra_with_friction() {
    let c = cfg(&[]);
    let mut sc = scenario("open-step", &c);
    sc.duration_s = 0.1;
    let tr = run(ModelKind::Reference, &c, &sc);
    let o = at(&tr, 0.1);
    let fnum =
        c.actuators[0].params.valve_fn_per_ma * (5.0 - c.actuators[0].params.valve_deadband_ma);
    let (v, ph, pr) = steady_extension(&c, fnum, 0.0);
    eprintln!(
        "algebra: v = {v:.6} m/s, PH = {:.4} bar, PR = {:.4} bar; reference: {:.6}, {:.4}, {:.4}",
        ph * 1e-5,
        pr * 1e-5,
        o.velocity_m_s,
        o.p_head_pa * 1e-5,
        o.p_rod_pa * 1e-5
    );
    // spec section 7 figures (2026-12-15, with the ambient force on the rod)
    assert!((v - 0.09880).abs() < 0.000006, "v {v}");
    assert!((ph * 1e-5 - 18.67).abs() < 0.006, "PH {ph}");
    assert!((pr * 1e-5 - 25.48).abs() < 0.006, "PR {pr}");
    assert!(rel(o.velocity_m_s, v) < 1e-3, "velocity");
    assert!(rel(o.p_head_pa, ph) < 1e-3, "PH");
    assert!(rel(o.p_rod_pa, pr) < 1e-3, "PR");
    // and the friction-compensated simplified model lands on the same point
    let s = at(&run(ModelKind::Simplified, &c, &sc), 0.1);
    assert!(rel(s.velocity_m_s, v) < 1e-3 && rel(s.p_head_pa, ph) < 1e-3);
}

// ---------------------------------------------------------------------------------------------
// End stops

/// Dead-head tolerance at a stop, relative to Ps. With no leakage, the only flow left at a
/// stop runs through the laminar region of `flow_sqrt`, a first-order decay with time constant
/// `tau = V sqrt(p_tr) / (Kb Fn)`: 11 us on the short side, 0.13 ms on the long side at the
/// default parameters. Both models reach the stop ~0.25 s before the end of the run (e^-1900
/// of the long time constant), so what remains is rounding: 1e-9 Ps (7 mPa) is generous
/// for a value that is 1e-15 in practice and still 10^6 times below a visible error.
const DEAD_HEAD_TOL: f64 = 1e-9;

#[test]
fn both_models_dead_head_at_the_extend_stop() {
    let c = cfg(&[]);
    let sc = scenario("open-step", &c);
    let (ps, pl) = (
        c.actuators[0].params.supply_pa,
        c.actuators[0].params.return_pa,
    );
    for kind in [ModelKind::Simplified, ModelKind::Reference] {
        let tr = run(kind, &c, &sc);
        let o = tr.rows.last().unwrap().out;
        let name = kind.as_str();
        assert!(o.at_extend_stop, "{name} reaches the 50 mm stop");
        assert_eq!(o.position_m, c.actuators[0].params.stroke_m);
        assert_eq!(o.velocity_m_s, 0.0, "{name}");
        assert!(
            (o.p_head_pa - ps).abs() < DEAD_HEAD_TOL * ps,
            "{name}: PH {}",
            o.p_head_pa
        );
        assert!(
            (o.p_rod_pa - pl).abs() < DEAD_HEAD_TOL * ps,
            "{name}: PR {}",
            o.p_rod_pa
        );
        let reached = tr.rows.iter().position(|r| r.out.at_extend_stop).unwrap();
        assert!(
            tr.rows[reached].t_s < 0.3,
            "{name} reaches the stop before 0.3 s"
        );
    }
}

#[test]
fn both_models_dead_head_at_the_retract_stop() {
    let c = cfg(&[]);
    let mut sc = scenario("open-step", &c);
    sc.drive = Drive::OpenLoop {
        current_ma: Profile::Step {
            initial: 0.0,
            final_value: -5.0,
            at_s: 0.01,
        },
    };
    let (ps, pl) = (
        c.actuators[0].params.supply_pa,
        c.actuators[0].params.return_pa,
    );
    for kind in [ModelKind::Simplified, ModelKind::Reference] {
        let tr = run(kind, &c, &sc);
        let o = tr.rows.last().unwrap().out;
        let name = kind.as_str();
        assert!(o.at_retract_stop, "{name} reaches the 0 stop");
        assert_eq!(o.position_m, 0.0);
        assert_eq!(o.velocity_m_s, 0.0);
        assert!(
            (o.p_head_pa - pl).abs() < DEAD_HEAD_TOL * ps,
            "{name}: PH {}",
            o.p_head_pa
        );
        assert!(
            (o.p_rod_pa - ps).abs() < DEAD_HEAD_TOL * ps,
            "{name}: PR {}",
            o.p_rod_pa
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Convergence of the reference integrator

/// Maximum position error (m) and pressure error (Pa) of `a` against `b`, row by row.
fn max_err(a: &Trace, b: &Trace) -> (f64, f64) {
    let (mut ex, mut ep) = (0.0_f64, 0.0_f64);
    for (ra, rb) in a.rows.iter().zip(&b.rows) {
        ex = ex.max((ra.out.position_m - rb.out.position_m).abs());
        ep = ep
            .max((ra.out.p_head_pa - rb.out.p_head_pa).abs())
            .max((ra.out.p_rod_pa - rb.out.p_rod_pa).abs());
    }
    (ex, ep)
}

fn reference_at_dt(c: &HilConfig, sc: &Scenario, dt: f64, integrator: Integrator) -> Trace {
    try_reference_at_dt(c, sc, dt, integrator).unwrap_or_else(|e| panic!("{e}"))
}

fn try_reference_at_dt(
    c: &HilConfig,
    sc: &Scenario,
    dt: f64,
    integrator: Integrator,
) -> Result<Trace, ehas_hil::model::ModelInvalid> {
    let mut c = c.clone();
    c.actuators[0].params.reference_dt_s = dt;
    c.actuators[0].params.integrator = integrator;
    let mut plant = AnyPlant::new(ModelKind::Reference, &c.actuators[0].params);
    let kind = ModelKind::Reference;
    scenario::run(&mut plant, kind, kind.as_str(), &c, sc, &mut |_, _| {})
}

#[test]
fn reference_error_shrinks_as_the_step_halves() {
    // Smooth dynamics (viscous friction only, no Coulomb/breakaway event): on the transient of
    // closed-step (valve saturation, acceleration, the liquid spring, the approach to the new
    // position; 0.15 s keeps the 1 us run short in debug builds) every halving of the step
    // shrinks both the position and the pressure error against a 1 us run.
    let c = cfg(&["friction.coulomb_n=0", "friction.static_n=0"]);
    let mut sc = scenario("closed-step", &c);
    sc.duration_s = 0.15;
    let fine = reference_at_dt(&c, &sc, 1e-6, Integrator::Rk4);
    let mut last = (f64::INFINITY, f64::INFINITY);
    for dt in [40e-6, 20e-6, 10e-6, 5e-6] {
        let e = max_err(&reference_at_dt(&c, &sc, dt, Integrator::Rk4), &fine);
        eprintln!(
            "smooth, rk4 dt = {:>4.0} us: max position error {:.3e} m, max pressure error {:.3e} Pa",
            dt * 1e6,
            e.0,
            e.1
        );
        assert!(e.0 < last.0 && e.1 < last.1, "error shrinks as dt halves");
        last = e;
    }
}

#[test]
fn reference_error_with_breakaway_shrinks_with_the_step() {
    // With Coulomb friction and breakaway, the stick -> slip event is located at a substep
    // boundary, so near it the error is first order and depends on where the threshold
    // crossing falls in the substep grid: it need not shrink at every halving. Measured
    // (with the ambient force on the rod): open-step gives 6.4e-9 m at 10, 5 and 2.5 us alike
    // (the breakaway falls where those grids detect it at the same instant, the 1 us run
    // earlier), closed-step 3.2e-8 m at 40 and 20 us. Over a factor of 16 it shrinks.
    let c = cfg(&[]);
    for name in ["closed-step", "open-step"] {
        let mut sc = scenario(name, &c);
        sc.duration_s = 0.15;
        let fine = reference_at_dt(&c, &sc, 1e-6, Integrator::Rk4);
        let e: Vec<(f64, f64)> = [40e-6, 10e-6, 2.5e-6]
            .iter()
            .map(|&dt| {
                let e = max_err(&reference_at_dt(&c, &sc, dt, Integrator::Rk4), &fine);
                eprintln!(
                    "{name}, rk4 dt = {:>4.1} us: max position error {:.3e} m, max pressure error {:.3e} Pa",
                    dt * 1e6,
                    e.0,
                    e.1
                );
                e
            })
            .collect();
        assert!(
            e[1].0 < e[0].0 && e[1].1 < e[0].1,
            "{name}: error shrinks from 40 to 10 us"
        );
        assert!(
            e[2].0 < 0.25 * e[0].0 && e[2].1 < 0.25 * e[0].1,
            "{name}: error shrinks by more than 4 from 40 to 2.5 us"
        );
        // at 2.5 us the reference is far inside any validation tolerance
        assert!(e[2].0 < 1e-8 && e[2].1 < 1e-4 * c.actuators[0].params.supply_pa);
    }
}

#[test]
fn forward_euler_diverges_where_rk4_does_not() {
    let c = cfg(&[]);
    let mut sc = scenario("open-step", &c);
    sc.duration_s = 0.15;
    let ps = c.actuators[0].params.supply_pa;
    let blown = |t: &Trace| {
        t.rows.iter().any(|r| {
            let o = &r.out;
            !(o.p_head_pa.is_finite() && o.p_rod_pa.is_finite() && o.velocity_m_s.is_finite())
                || o.p_head_pa > 10.0 * ps
                || o.p_rod_pa > 10.0 * ps
        })
    };
    let fnum =
        c.actuators[0].params.valve_fn_per_ma * (5.0 - c.actuators[0].params.valve_deadband_ma);
    let (v, ph, _) = steady_extension(&c, fnum, 0.0);
    // 100 us (10 substeps per tick): Euler blows up (and the run stops there with an error
    // naming the tick and the variable), RK4 still holds the steady state
    let euler = try_reference_at_dt(&c, &sc, 100e-6, Integrator::Euler)
        .expect_err("forward Euler at 100 us diverges and is caught");
    assert_eq!(euler.model, ModelKind::Reference);
    assert!(euler.tick < sc.ticks(c.tick_s()), "{euler}");
    let rk4 = reference_at_dt(&c, &sc, 100e-6, Integrator::Rk4);
    assert!(!blown(&rk4), "RK4 at 100 us stays bounded");
    let o = at(&rk4, 0.1);
    assert!(rel(o.velocity_m_s, v) < 1e-3 && rel(o.p_head_pa, ph) < 1e-3);
    // 50 us: Euler is still bounded but already wrong (a limit cycle, velocity 15 % low at
    // 0.1 s), where RK4 is exact to 1e-3
    let euler50 = reference_at_dt(&c, &sc, 50e-6, Integrator::Euler);
    assert!(!blown(&euler50));
    assert!(rel(at(&euler50, 0.1).velocity_m_s, v) > 0.05);
    let o = at(&reference_at_dt(&c, &sc, 50e-6, Integrator::Rk4), 0.1);
    assert!(rel(o.velocity_m_s, v) < 1e-3);
    // at the default 10 us both integrators hold the steady state
    let euler10 = reference_at_dt(&c, &sc, 10e-6, Integrator::Euler);
    assert!(!blown(&euler10));
    let o = at(&euler10, 0.1);
    assert!(rel(o.velocity_m_s, v) < 1e-3 && rel(o.p_head_pa, ph) < 1e-3);
}

// ---------------------------------------------------------------------------------------------
// Simplified against reference on closed-step

#[test]
fn compensated_simplified_tracks_reference_on_closed_step() {
    let c = cfg(&[]);
    let sc = scenario("closed-step", &c);
    let reference = run(ModelKind::Reference, &c, &sc);
    let comp = run(ModelKind::Simplified, &c, &sc);
    let mut paper_cfg = c.clone();
    paper_cfg.actuators[0].params.friction_compensation = FrictionCompensation::Paper;
    let paper = run(ModelKind::Simplified, &paper_cfg, &sc);
    let m = validate::metrics(&sc, &comp, &reference);
    let mp = validate::metrics(&sc, &paper, &reference);
    eprint!(
        "{}",
        validate::table(&[("compensated", m), ("paper", mp)], &sc.thresholds.clone())
    );
    assert_eq!(m.step_m, 0.030);
    assert!(
        m.position_rms_pct <= 0.5,
        "RMS {} % of step",
        m.position_rms_pct
    );
    assert!(
        m.peak_velocity_pct.abs() <= 2.0,
        "peak v {} %",
        m.peak_velocity_pct
    );
    // the paper's form is reported beside it; it is measurably worse on both counts
    assert!(mp.position_rms_pct > m.position_rms_pct);
    assert!(mp.peak_velocity_pct.abs() > m.peak_velocity_pct.abs());
}

// ---------------------------------------------------------------------------------------------
// Determinism

fn bits(o: &PlantOutputs) -> [u64; PlantOutputs::FIELDS] {
    o.field_bits()
}

#[test]
fn two_runs_give_identical_bits() {
    // leakage on, so the simplified model's Newton solve is covered too
    let c = cfg(&["leak.internal_m3_s_pa=3e-12", "leak.external_m3_s_pa=1e-13"]);
    for name in ["closed-step", "open-step"] {
        let mut sc = scenario(name, &c);
        sc.duration_s = 0.3;
        for kind in [ModelKind::Simplified, ModelKind::Reference] {
            let a = run(kind, &c, &sc);
            let b = run(kind, &c, &sc);
            assert_eq!(a.rows.len(), b.rows.len());
            for (ra, rb) in a.rows.iter().zip(&b.rows) {
                assert_eq!(ra.t_s.to_bits(), rb.t_s.to_bits());
                assert_eq!(ra.current_ma.to_bits(), rb.current_ma.to_bits());
                assert_eq!(
                    bits(&ra.out),
                    bits(&rb.out),
                    "{name} {} at t = {}",
                    kind.as_str(),
                    ra.t_s
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Leakage

#[test]
fn internal_leakage_slows_the_piston_and_breaks_the_pressure_relation() {
    let load = 3000.0; // so that PH > PR and the leak runs head -> rod
    let healthy = cfg(&[]);
    let leaky = cfg(&["leak.internal_m3_s_pa=3e-12"]);
    let mut sc = scenario("open-step", &healthy);
    sc.duration_s = 0.1;
    sc.load_n = Profile::Constant(load);
    let p = &healthy.actuators[0].params;
    let r2 = (p.area_head_m2 / p.area_rod_m2).powi(2);
    let k1 = p.supply_pa + r2 * p.return_pa;

    let h = at(&run(ModelKind::Simplified, &healthy, &sc), 0.1);
    let l = at(&run(ModelKind::Simplified, &leaky, &sc), 0.1);
    let residual = |o: &PlantOutputs| o.p_head_pa + r2 * o.p_rod_pa - k1;
    eprintln!(
        "simplified: healthy v = {:.5} m/s residual {:.1} Pa; leaky v = {:.5} m/s residual {:.1} Pa, Qil = {:.3e} m^3/s",
        h.velocity_m_s,
        residual(&h),
        l.velocity_m_s,
        residual(&l),
        l.q_leak_internal_m3_s
    );
    assert!(
        residual(&h).abs() < 1e-6 * p.supply_pa,
        "healthy: PH + r^2 PR = K1"
    );
    assert!(l.q_leak_internal_m3_s > 0.0);
    assert!(
        l.velocity_m_s < 0.95 * h.velocity_m_s,
        "leak slows the piston: {} vs {}",
        l.velocity_m_s,
        h.velocity_m_s
    );
    assert!(
        residual(&l).abs() > 0.01 * p.supply_pa,
        "leak breaks PH + r^2 PR = K1 (residual {} Pa)",
        residual(&l)
    );

    // the stiff model's steady state with the same leak agrees
    let rl = at(&run(ModelKind::Reference, &leaky, &sc), 0.1);
    eprintln!(
        "reference leaky: v = {:.5} m/s, PH {:.3} bar (simplified {:.3}), PR {:.3} bar (simplified {:.3})",
        rl.velocity_m_s,
        rl.p_head_pa * 1e-5,
        l.p_head_pa * 1e-5,
        rl.p_rod_pa * 1e-5,
        l.p_rod_pa * 1e-5
    );
    assert!(rel(l.velocity_m_s, rl.velocity_m_s) < 5e-3, "velocity");
    assert!(
        (l.p_head_pa - rl.p_head_pa).abs() < 5e-3 * p.supply_pa,
        "PH"
    );
    assert!((l.p_rod_pa - rl.p_rod_pa).abs() < 5e-3 * p.supply_pa, "PR");
    assert!((residual(&rl) - residual(&l)).abs() < 0.1 * residual(&l).abs());
}

// ---------------------------------------------------------------------------------------------
// Ambient pressure on the rod (issue 7, item 23)

#[test]
fn ambient_pressure_in_both_chambers_exerts_no_force() {
    // Both chambers at ambient (zero gauge), valve closed, no load, no friction to hide a
    // force: the outside of the rod end sees ambient over the rod's cross-section, so the net
    // force is zero and the piston stays put. Without the p_amb (AH - AR) term the model sees
    // 40.5 N extending and the piston runs off.
    let c = cfg(&["friction.coulomb_n=0", "friction.static_n=0"]);
    let p = &c.actuators[0].params;
    assert!((ambient_force(&c) - 40.53).abs() < 0.01);
    let mut r = ReferenceModel::new(p);
    let inp = inputs(&c, 0.0, 0.0);
    r.reset(
        &InitialState {
            position_m: 0.025,
            p_head_pa: Some(p.ambient_pa),
            p_rod_pa: Some(p.ambient_pa),
        },
        &inp,
    );
    let mut max_dx = 0.0_f64;
    for _ in 0..200 {
        let o = r.step(&inp, p.tick_s);
        max_dx = max_dx.max((o.position_m - 0.025).abs());
        assert_eq!(o.p_head_pa, p.ambient_pa);
        assert_eq!(o.p_rod_pa, p.ambient_pa);
    }
    assert!(max_dx < 1e-12, "the piston moved {max_dx} m");
    // and the simplified model's zero-velocity pressures carry the ambient force
    let mut s = paper_model(&c);
    s.reset(&InitialState::at(0.025), &inp);
    let o = s.outputs();
    let force = o.p_head_pa * p.area_head_m2 - o.p_rod_pa * p.area_rod_m2;
    assert!(
        (force - ambient_force(&c)).abs() < 1e-9,
        "PH AH - PR AR = {force} N"
    );
}

// ---------------------------------------------------------------------------------------------
// Aiding load beyond the pressure floor (issue 7, item 24)

/// An aiding load (negative: it pulls the piston out) that the extending valve's algebraic
/// head pressure cannot hold: PH would be about -8 bar on gt-fuel, PR stays below Ps.
const AIDING_LOAD_N: f64 = -3000.0;

/// Steady extension with the head chamber at the floor (cavitating): the rod chamber carries
/// the load, `PR AR = p_floor AH - L - p_amb (AH - AR) - B v - Fc`, and meters the speed,
/// `Fn fs(PR - PL) = AR v`; solved by bisection on `v`. Returns `(v, PR)`.
fn cavitating_extension(c: &HilConfig, fnum: f64, load: f64) -> (f64, f64) {
    let p = &c.actuators[0].params;
    let (ah, ar) = (p.area_head_m2, p.area_rod_m2);
    let pr_of = |v: f64| {
        (p.pressure_floor_pa * ah - load - ambient_force(c) - p.viscous_n_s_per_m * v - p.coulomb_n)
            / ar
    };
    // g(v) = metered flow - AR v, decreasing in v
    let g = |v: f64| fnum * flow_sqrt(pr_of(v) - p.return_pa, p.valve_p_tr_pa) - ar * v;
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let v = 0.5 * (lo + hi);
    (v, pr_of(v))
}

#[test]
fn aiding_load_beyond_the_floor_cavitates_both_models_alike() {
    let c = cfg(&[]);
    let p = &c.actuators[0].params;
    let floor = p.pressure_floor_pa;
    // the load is beyond what the algebraic head pressure can hold
    let (ph_alg, _) = SimplifiedModel::new(p).solver().solve(
        Branch::Extend,
        p.supply_pa,
        p.return_pa,
        AIDING_LOAD_N + ambient_force(&c),
    );
    assert!(ph_alg < floor - 1e5, "PH would be {ph_alg} Pa");
    let mut sc = scenario("open-step", &c);
    sc.duration_s = 0.1;
    sc.load_n = Profile::Constant(AIDING_LOAD_N);
    let fnum = p.valve_fn_per_ma * (5.0 - p.valve_deadband_ma);
    let (v, pr) = cavitating_extension(&c, fnum, AIDING_LOAD_N);
    let s = at(&run(ModelKind::Simplified, &c, &sc), 0.1);
    let r = at(&run(ModelKind::Reference, &c, &sc), 0.1);
    eprintln!(
        "cavitating extension, L = {AIDING_LOAD_N} N: algebra v = {v:.6} m/s, PR = {:.4} bar; \
         simplified {:.6} m/s, PH {:.4} bar, PR {:.4} bar; reference {:.6} m/s, PH {:.4} bar, PR {:.4} bar",
        pr * 1e-5,
        s.velocity_m_s,
        s.p_head_pa * 1e-5,
        s.p_rod_pa * 1e-5,
        r.velocity_m_s,
        r.p_head_pa * 1e-5,
        r.p_rod_pa * 1e-5
    );
    assert!(pr < p.supply_pa && v > 0.0);
    for (name, o) in [("simplified", &s), ("reference", &r)] {
        assert!(o.at_pressure_floor, "{name}: cavitation flagged");
        assert_eq!(o.p_head_pa, floor, "{name}: head chamber at the floor");
        assert!(o.p_rod_pa >= floor);
        assert!(
            rel(o.velocity_m_s, v) < 1e-4,
            "{name}: v {}",
            o.velocity_m_s
        );
        assert!(rel(o.p_rod_pa, pr) < 1e-4, "{name}: PR {}", o.p_rod_pa);
    }
    // with no load nothing is at the floor, in any row of either model
    let mut sc0 = scenario("open-step", &c);
    sc0.duration_s = 0.1;
    for kind in [ModelKind::Simplified, ModelKind::Reference] {
        let tr = run(kind, &c, &sc0);
        assert!(tr.rows.iter().all(|row| !row.out.at_pressure_floor));
    }
}

#[test]
fn retracting_against_an_aiding_load_floors_the_rod_chamber_in_the_simplified_model() {
    // Retracting with a large positive load (it pushes the piston in, aiding the retraction):
    // the algebraic rod pressure goes below zero; the rod chamber is held at the floor and the
    // head chamber carries the load, PH AH = p_floor AR + L_eff, with the speed from the head
    // land (Eq. 25). The rod side's r^2 leverage makes that a large load on gt-fuel (beyond
    // AH K2 = 20.1 kN, PH then 3.6 Ps): a closed-form check of the model, not a rig case.
    let c = cfg(&[]);
    let p = &c.actuators[0].params;
    let load = 25_000.0;
    let mut m = paper_model(&c);
    let o = hold(&mut m, &inputs(&c, -5.0, load), 50, p.tick_s);
    assert_eq!(m.branch(), Branch::Retract);
    let l_eff = load + ambient_force(&c);
    let (_, pr_alg) = m
        .solver()
        .solve(Branch::Retract, p.supply_pa, p.return_pa, l_eff);
    assert!(pr_alg < 0.0, "PR would be {pr_alg} Pa");
    assert!(o.at_pressure_floor);
    assert_eq!(o.p_rod_pa, p.pressure_floor_pa);
    let ph = (p.area_rod_m2 * p.pressure_floor_pa + l_eff) / p.area_head_m2;
    assert!(rel(o.p_head_pa, ph) < 1e-12, "PH {} vs {ph}", o.p_head_pa);
    let fnum = p.valve_fn_per_ma * (-5.0 + p.valve_deadband_ma);
    let va = fnum * flow_sqrt(ph - p.return_pa, p.valve_p_tr_pa) / p.area_head_m2;
    assert!(
        rel(o.velocity_m_s, va) < 1e-9,
        "Va {} vs {va}",
        o.velocity_m_s
    );
}

#[test]
fn closed_valve_and_a_large_aiding_load_leave_the_piston_where_it_is() {
    // Default initial pressures with an aiding load the head chamber cannot hold: they must be
    // an equilibrium that respects the floor (head at the floor, rod carrying the load), so a
    // closed valve holds the piston. Clamping the solved head pressure at reset instead
    // leaves ~850 N unbalanced, and the piston lurches by tens of micrometres.
    for sets in [
        &[][..],
        &["friction.coulomb_n=0", "friction.static_n=0"][..],
    ] {
        let c = cfg(sets);
        let p = &c.actuators[0].params;
        let inp = inputs(&c, 0.0, AIDING_LOAD_N);
        let x0 = 0.025;
        let mut r = ReferenceModel::new(p);
        r.reset(&InitialState::at(x0), &inp);
        let o0 = r.outputs();
        assert_eq!(
            o0.p_head_pa, p.pressure_floor_pa,
            "{sets:?}: head at the floor"
        );
        assert!(o0.at_pressure_floor);
        let mut max_dx = 0.0_f64;
        for _ in 0..200 {
            let o = r.step(&inp, p.tick_s);
            max_dx = max_dx.max((o.position_m - x0).abs());
            assert!(o.at_pressure_floor, "{sets:?}: still at the floor");
        }
        assert!(
            max_dx < 1e-9,
            "{sets:?}: the piston moved {max_dx} m in 200 ms"
        );
        // the simplified model starts on the same pressures and keeps them with Fn = 0
        let mut s = SimplifiedModel::new(p);
        s.reset(&InitialState::at(x0), &inp);
        let so = s.outputs();
        assert_eq!((so.p_head_pa, so.p_rod_pa), (o0.p_head_pa, o0.p_rod_pa));
        let so = hold(&mut s, &inp, 200, p.tick_s);
        assert!(so.at_pressure_floor && so.position_m == x0);
        assert_eq!((so.p_head_pa, so.p_rod_pa), (o0.p_head_pa, o0.p_rod_pa));
    }
}

// ---------------------------------------------------------------------------------------------
// Smooth friction: zero crossings are not events (issue 7, item 25)

/// The liquid spring ringing down with the valve closed, from unequal initial chamber
/// pressures at mid-stroke: 10 ms sampled every 0.1 ms, substep `h`.
fn ring_down(c: &HilConfig, h: f64, integrator: Integrator) -> Vec<PlantOutputs> {
    let mut p = c.actuators[0].params.clone();
    p.reference_dt_s = h;
    p.integrator = integrator;
    let mut m = ReferenceModel::new(&p);
    let inp = PlantInputs::at_rest(&p);
    m.reset(
        &InitialState {
            position_m: 0.025,
            p_head_pa: Some(30e5),
            p_rod_pa: Some(30e5),
        },
        &inp,
    );
    (0..100).map(|_| m.step(&inp, 1e-4)).collect()
}

fn max_position_err(a: &[PlantOutputs], b: &[PlantOutputs]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.position_m - y.position_m).abs())
        .fold(0.0, f64::max)
}

#[test]
fn smooth_friction_converges_at_the_integrators_order_through_zero_crossings() {
    // Viscous friction only: the piston rings on the liquid spring (about 1.1 kHz, damping
    // ratio 0.14), so its velocity crosses zero about 20 times in 10 ms. Nothing can hold it,
    // so a crossing is an ordinary point of a smooth trajectory, and halving the step must
    // divide RK4's error by about 2^4 and forward Euler's by about 2. Treating each crossing
    // as a stick event (velocity zeroed, breakaway at the next substep boundary) makes it a
    // first-order event: measured before the fix, RK4's ratios were 1.4, 2.4, 3.7, 1.0.
    let c = cfg(&["friction.coulomb_n=0", "friction.static_n=0"]);
    let fine = ring_down(&c, 0.3125e-6, Integrator::Rk4);
    let crossings = fine
        .windows(2)
        .filter(|w| w[0].velocity_m_s * w[1].velocity_m_s < 0.0)
        .count();
    assert!(crossings >= 15, "{crossings} zero crossings");
    let steps = [40e-6, 20e-6, 10e-6, 5e-6, 2.5e-6];
    let rk4: Vec<f64> = steps
        .iter()
        .map(|&h| max_position_err(&ring_down(&c, h, Integrator::Rk4), &fine))
        .collect();
    for (i, h) in steps.iter().enumerate() {
        eprintln!(
            "ring-down rk4 h = {:>4.1} us: max position error {:.3e} m",
            h * 1e6,
            rk4[i]
        );
    }
    // 40 -> 20 us is not yet asymptotic (wn h = 0.29 at 40 us); every halving below is
    for w in rk4[1..].windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (12.0..20.0).contains(&ratio),
            "RK4 halving ratio {ratio:.2} (4th order: 16)"
        );
    }
    let euler: Vec<f64> = [10e-6, 5e-6, 2.5e-6]
        .iter()
        .map(|&h| max_position_err(&ring_down(&c, h, Integrator::Euler), &fine))
        .collect();
    eprintln!("ring-down euler h = 10, 5, 2.5 us: {euler:?} m");
    for w in euler.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (1.7..2.5).contains(&ratio),
            "Euler halving ratio {ratio:.2} (1st order: 2)"
        );
    }
}

/// `B / k_hyd`, s: forward Euler's stability limit for the liquid spring with the valve
/// closed and viscous friction only (`|1 + h lambda| < 1` for `M s^2 + B s + k_hyd`), with
/// `k_hyd = Kb (AH^2/VH + AR^2/VR)` at position `x`.
fn euler_limit_s(c: &HilConfig, x: f64) -> f64 {
    let p = &c.actuators[0].params;
    let vh = p.area_head_m2 * x + p.pipe_volume_m3;
    let vr = p.area_rod_m2 * (p.stroke_m - x) + p.pipe_volume_m3;
    let k = p.bulk_modulus_pa * (p.area_head_m2.powi(2) / vh + p.area_rod_m2.powi(2) / vr);
    p.viscous_n_s_per_m / k
}

#[test]
fn forward_euler_diverges_at_valve_null_with_viscous_friction_only() {
    let c = cfg(&["friction.coulomb_n=0", "friction.static_n=0"]);
    let p = &c.actuators[0].params;
    // The limit is 25 us at 10 mm, 39 us at mid-stroke, 36 us at 40 mm, 11 us at 1 mm.
    let lim = euler_limit_s(&c, 0.040);
    assert!((35e-6..37e-6).contains(&lim), "{lim}");
    // Closed valve at 40 mm after a 1 ms kick of 0.5 mA: below the limit the ringing decays,
    // above it grows.
    let ring = |h: f64| {
        let mut q = p.clone();
        q.reference_dt_s = h;
        q.integrator = Integrator::Euler;
        let mut m = ReferenceModel::new(&q);
        let inp = inputs(&c, 0.0, 0.0);
        m.reset(&InitialState::at(0.040), &inp);
        m.step(&inputs(&c, 0.5, 0.0), 1e-3);
        let v: Vec<f64> = (0..200)
            .map(|_| m.step(&inp, 1e-3).velocity_m_s.abs())
            .collect();
        let max = |s: &[f64]| s.iter().copied().fold(0.0, f64::max);
        (max(&v[..20]), max(&v[180..]))
    };
    let (e, l) = ring(0.9 * lim);
    assert!(l < 1e-3 * e, "below the limit: {e:.3e} -> {l:.3e} m/s");
    let (e, l) = ring(1.1 * lim);
    assert!(l > 1e3 * e, "above the limit: {e:.3e} -> {l:.3e} m/s");
    // closed-step at 40 us: fine while the valve is open, then the settled piston (valve in its
    // dead band at 40 mm) rings up to several times Ps by 0.5 s; RK4 at 40 us does not
    let sc = scenario("closed-step", &c);
    let peak = |t: &Trace| {
        t.rows
            .iter()
            .map(|r| r.out.p_head_pa.max(r.out.p_rod_pa))
            .fold(0.0, f64::max)
    };
    let euler = reference_at_dt(&c, &sc, 40e-6, Integrator::Euler);
    let rk4 = reference_at_dt(&c, &sc, 40e-6, Integrator::Rk4);
    eprintln!(
        "closed-step, viscous friction only, 40 us: Euler peak {:.1} bar, RK4 peak {:.2} bar",
        peak(&euler) * 1e-5,
        peak(&rk4) * 1e-5
    );
    assert!(peak(&euler) > 2.0 * p.supply_pa);
    assert!(peak(&rk4) < 0.5 * p.supply_pa);
    // with the default Coulomb and breakaway friction, sticking damps the ringing: 40 us holds
    let d = cfg(&[]);
    let euler = reference_at_dt(&d, &scenario("closed-step", &d), 40e-6, Integrator::Euler);
    assert!(peak(&euler) < 0.5 * p.supply_pa);
}
