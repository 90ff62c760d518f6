//! The stiff reference model's `ros4` integrator (issue 13 point 1) against a tight solution:
//! RK4 at 1 us, computed here, on every shipped gt-fuel scenario and on dead-headed holds at
//! both stops. Errors are compared outside one tick after each event (a stop impact, a
//! stick or slip switch, a step of the current, load or supply, as either run sees it).
//!
//! The convergence table of `docs/performance.md` ("The stiff model") is printed by
//! `cargo test --release --test stiff_integrator -- --ignored --nocapture convergence_table`.

use std::path::PathBuf;

use ehas_hil::config::HilConfig;
use ehas_hil::model::{Integrator, PlantOutputs, Ros4Settings};
use ehas_hil::scenario::{self, Drive, Profile, Scenario, Trace};

#[path = "common/reference_run.rs"]
mod reference_run;
use reference_run::{Run, Stepping};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cfg() -> HilConfig {
    HilConfig::load(&root().join("hil-config/gt-fuel.toml"), &[]).expect("gt-fuel loads")
}

/// The position (um) and pressure (bar) tolerances of issue 13.
const MAX_POSITION_ERR_M: f64 = 1e-6;
const MAX_PRESSURE_ERR_PA: f64 = 0.05e5;

/// RK4's step: the accuracy reference.
const RK4_DT_S: f64 = 1e-5;

/// Every shipped scenario written for gt-fuel.
fn shipped_scenarios(c: &HilConfig) -> Vec<Scenario> {
    let dir = root().join("hil-config/scenarios");
    let mut out = Vec::new();
    for path in scenario::scenario_files(&dir).expect("scenario folder") {
        let sc = Scenario::load(&path, c).unwrap_or_else(|e| panic!("{e}"));
        let for_gt_fuel = sc
            .parameter_set
            .as_ref()
            .is_none_or(|p| p.file_name().is_some_and(|n| n == "gt-fuel.toml"));
        if for_gt_fuel {
            out.push(sc);
        }
    }
    assert!(out.len() >= 8, "found {} gt-fuel scenarios", out.len());
    out
}

/// An open-loop run from rest at `x0_m` with the current stepping through `steps`
/// (`(time, mA)`), `duration_s` long.
fn open_loop(
    c: &HilConfig,
    name: &str,
    x0_m: f64,
    steps: &[(f64, f64)],
    duration_s: f64,
) -> Scenario {
    let mut sc = Scenario::load(&root().join("hil-config/scenarios/open-step.toml"), c)
        .expect("open-step loads");
    sc.name = name.to_string();
    sc.initial.position_m = x0_m;
    sc.duration_s = duration_s;
    sc.drive = Drive::OpenLoop {
        current_ma: Profile::Steps {
            initial: 0.0,
            at_s: steps.iter().map(|s| s.0).collect(),
            values: steps.iter().map(|s| s.1).collect(),
        },
    };
    sc
}

/// Dead-headed holds at both stops: driven into the stop, held there against the supply,
/// the current stepped while dead-headed, then driven away (breakaway from the stop).
fn dead_headed(c: &HilConfig) -> Vec<Scenario> {
    vec![
        open_loop(
            c,
            "dead-headed retract",
            0.002,
            &[(0.01, -5.0), (0.08, -12.0), (0.14, -0.5), (0.2, 3.0)],
            0.25,
        ),
        open_loop(
            c,
            "dead-headed extend",
            0.048,
            &[(0.01, 5.0), (0.08, 12.0), (0.14, 0.5), (0.2, -3.0)],
            0.25,
        ),
        open_loop(
            c,
            "breakaway from the retract stop",
            0.0,
            &[(0.01, 2.0)],
            0.1,
        ),
    ]
}

/// RK4 at `dt_s` through `sc`, every tick stepped as ticks of `dt_s` (so a stick, slip or stop
/// switch inside a tick is seen).
fn rk4(c: &HilConfig, sc: &Scenario, dt_s: f64) -> Run {
    run(
        c,
        sc,
        Integrator::Rk4,
        dt_s,
        Ros4Settings::default(),
        Stepping::Fine,
    )
}

/// `ros4` with the step control `r` through `sc`, its located events counted.
fn ros4(c: &HilConfig, sc: &Scenario, r: Ros4Settings) -> Run {
    run(c, sc, Integrator::Ros4, RK4_DT_S, r, Stepping::Tick)
}

/// Runs the reference model with `integrator` at `dt_s` (`ros4`: with the step control
/// `r`) through `sc` ([`reference_run::run`]: the inputs and the controller of
/// [`scenario::run`]), stepped as `stepping` says.
fn run(
    c: &HilConfig,
    sc: &Scenario,
    integrator: Integrator,
    dt_s: f64,
    r: Ros4Settings,
    stepping: Stepping,
) -> Run {
    let mut p = c.actuators[0].params.clone();
    p.reference_dt_s = dt_s;
    p.integrator = integrator;
    p.ros4 = r;
    reference_run::run(c, sc, &p, stepping)
}

/// Whether an input stepped at the start of the tick ending at row `k` (the current by more
/// than 0.5 mA, the load by more than 10 N, the supply by more than 0.1 bar).
fn input_step(t: &Trace, k: usize) -> bool {
    let r = &t.rows;
    let before = if k >= 2 {
        r[k - 2].current_ma
    } else {
        r[0].current_ma
    };
    let (a, b) = (&r[k - 1].out, &r[k].out);
    (r[k - 1].current_ma - before).abs() > 0.5
        || (a.load_n - b.load_n).abs() > 10.0
        || (a.supply_pa - b.supply_pa).abs() > 1e4
}

/// Max position (m) and pressure (Pa) difference of `a` from `tight`, leaving out the tick of
/// each event (of either run) and the tick after it.
fn errors_outside_events(a: &Run, tight: &Run) -> (f64, f64) {
    let n = a.trace.rows.len().min(tight.trace.rows.len());
    let mut skip = vec![false; n];
    for k in 1..n {
        let ev = a.events[k]
            || tight.events[k]
            || input_step(&a.trace, k)
            || input_step(&tight.trace, k);
        if ev {
            skip[k] = true;
            if k + 1 < n {
                skip[k + 1] = true;
            }
        }
    }
    let (mut ex, mut ep) = (0.0_f64, 0.0_f64);
    for k in (0..n).filter(|&k| !skip[k]) {
        let (x, y) = (&a.trace.rows[k].out, &tight.trace.rows[k].out);
        ex = ex.max((x.position_m - y.position_m).abs());
        ep = ep
            .max((x.p_head_pa - y.p_head_pa).abs())
            .max((x.p_rod_pa - y.p_rod_pa).abs());
    }
    (ex, ep)
}

fn all_cases(c: &HilConfig) -> Vec<Scenario> {
    let mut v = shipped_scenarios(c);
    v.extend(dead_headed(c));
    v
}

/// The adaptive step count at its defaults and the fixed 12 steps, each against the same
/// 1 us RK4 (computed once per case).
#[test]
fn ros4_adaptive_and_fixed_12_match_a_1_us_rk4_on_every_shipped_scenario_and_dead_headed() {
    check_accuracy(&[Ros4Settings::default(), Ros4Settings::fixed(12)]);
}

/// `ros4` with each step control of `settings` within 1 um and 0.05 bar of a 1 us RK4 on
/// every case, outside events, and within its bound of steps per tick.
fn check_accuracy(settings: &[Ros4Settings]) {
    let c = cfg();
    let mut failures = Vec::new();
    for sc in all_cases(&c) {
        let tight = rk4(&c, &sc, 1e-6);
        for s in settings {
            let r = ros4(&c, &sc, *s);
            let (ex, ep) = errors_outside_events(&r, &tight);
            let (mean, max) = r.steps_mean_max();
            let what = format!(
                "{} ({}..={} steps)",
                sc.name, s.min_steps_per_tick, s.max_steps_per_tick
            );
            eprintln!(
                "{what:<44} position {:8.4} um  pressure {:8.5} bar  steps per tick {mean:.2} mean {max} max",
                ex * 1e6,
                ep * 1e-5
            );
            let cap = s.max_steps_per_tick + 2 * 4;
            assert!(max <= cap, "{what}: {max} steps in a tick, over {cap}");
            if ex > MAX_POSITION_ERR_M || ep > MAX_PRESSURE_ERR_PA {
                failures.push(format!("{what}: {:.4} um, {:.5} bar", ex * 1e6, ep * 1e-5));
            }
        }
    }
    assert!(failures.is_empty(), "beyond 1 um / 0.05 bar: {failures:?}");
}

/// The step controls of the convergence table: the fixed counts, then the adaptive one at
/// tolerances scaled from the default.
fn table_settings() -> Vec<(String, Ros4Settings)> {
    let mut v: Vec<(String, Ros4Settings)> = [4u32, 8, 12, 16]
        .iter()
        .map(|&n| (format!("fixed {n}"), Ros4Settings::fixed(n)))
        .collect();
    // the tolerances scaled at the first cap (12), then the default (cap 16)
    for k in [4.0, 1.0, 0.25] {
        let d = Ros4Settings::default();
        let r = Ros4Settings {
            position_tol_m: d.position_tol_m * k,
            pressure_tol_pa: d.pressure_tol_pa * k,
            velocity_tol_m_s: d.velocity_tol_m_s * k,
            max_steps_per_tick: 12,
            ..d
        };
        v.push((format!("adaptive tol x{k}, max 12"), r));
    }
    v.push((
        "adaptive tol x1, max 16 (default)".to_string(),
        Ros4Settings::default(),
    ));
    v
}

/// Prints the convergence table: `ros4` at fixed step counts and adaptive at several
/// tolerances against the 10 us RK4 (and the 10 us RK4 itself against a 1 us one), per
/// scenario, with the mean and the most steps per tick.
#[test]
#[ignore = "prints the convergence table of docs/performance.md (run in release)"]
fn convergence_table() {
    let c = cfg();
    let settings = table_settings();
    print!("| scenario | rk4 10 us vs rk4 1 us |");
    for (name, _) in &settings {
        print!(" ros4 {name} |");
    }
    println!();
    println!("|---|---|{}", "---|".repeat(settings.len()));
    // the two cases that were not monotone at fixed counts, each once more without the kink
    // suspected: chirp without the valve's dead band, load-step with the floor far below
    let mut cases: Vec<(Scenario, HilConfig)> = all_cases(&c)
        .into_iter()
        .map(|sc| (sc, c.clone()))
        .collect();
    for (name, change) in [
        ("chirp", "chirp, no dead band"),
        ("load-step", "load-step, floor 1 Pa"),
    ] {
        let mut cc = c.clone();
        let p = &mut cc.actuators[0].params;
        if name == "chirp" {
            p.valve_deadband_ma = 0.0;
        } else {
            p.pressure_floor_pa = 1.0;
        }
        let mut sc = cases
            .iter()
            .find(|(s, _)| s.name == name)
            .expect(name)
            .0
            .clone();
        sc.name = change.to_string();
        cases.push((sc, cc));
    }
    for (sc, c) in &cases {
        let tight = rk4(c, sc, 1e-6);
        let reference = rk4(c, sc, RK4_DT_S);
        let (ex, ep) = errors_outside_events(&reference, &tight);
        print!("| {} | {:.3} um {:.4} bar |", sc.name, ex * 1e6, ep * 1e-5);
        for (_, r) in &settings {
            let run = ros4(c, sc, *r);
            let (ex, ep) = errors_outside_events(&run, &reference);
            let (mean, max) = run.steps_mean_max();
            print!(
                " {:.3} um {:.4} bar, {mean:.1}/{max} |",
                ex * 1e6,
                ep * 1e-5
            );
        }
        println!();
    }
}

#[test]
fn ros4_is_deterministic_through_events() {
    // two runs of the same inputs give the same bits, through stop impacts, dead-heading,
    // stick-slip (chirp's creeping reversals) and breakaways
    let c = cfg();
    let mut cases = dead_headed(&c);
    let mut chirp = Scenario::load(&root().join("hil-config/scenarios/chirp.toml"), &c).unwrap();
    chirp.duration_s = 0.3;
    cases.push(chirp);
    for sc in cases {
        let a = ros4(&c, &sc, Ros4Settings::default());
        let b = ros4(&c, &sc, Ros4Settings::default());
        assert!(
            a.steps.iter().any(|&n| n != a.steps[0]),
            "{}: the step count never changed",
            sc.name
        );
        assert!(a.events.iter().any(|&e| e), "{}: no event located", sc.name);
        for (ra, rb) in a.trace.rows.iter().zip(&b.trace.rows) {
            let bits = |o: &PlantOutputs| {
                [o.position_m, o.velocity_m_s, o.p_head_pa, o.p_rod_pa].map(f64::to_bits)
            };
            assert_eq!(bits(&ra.out), bits(&rb.out), "{} at {} s", sc.name, ra.t_s);
        }
    }
}

#[test]
fn ros4_is_stable_dead_headed_at_steps_far_beyond_rk4s_limit() {
    // dead-headed at either stop at full current, RK4's limit there is about 30 us: at the
    // shipped 100 us the pressures settle on the supply and the return; at one step per tick
    // (1 ms) they stay bounded between the return and the supply (no growing mode)
    let c = cfg();
    let p = &c.actuators[0].params;
    for (x0, i) in [(0.0005, -12.0), (0.0495, 12.0)] {
        let sc = open_loop(&c, "hold", x0, &[(0.0, i)], 0.2);
        let r = ros4(&c, &sc, Ros4Settings::default());
        let last = &r.trace.rows.last().expect("rows").out;
        let (high, low) = if i > 0.0 {
            (last.p_head_pa, last.p_rod_pa)
        } else {
            (last.p_rod_pa, last.p_head_pa)
        };
        assert!(
            (high - p.supply_pa).abs() < 100.0,
            "{x0}: {high} vs Ps {}",
            p.supply_pa
        );
        assert!(
            (low - p.return_pa).abs() < 100.0,
            "{x0}: {low} vs PL {}",
            p.return_pa
        );
        let r = ros4(&c, &sc, Ros4Settings::fixed(1));
        for row in &r.trace.rows[50..] {
            for pa in [row.out.p_head_pa, row.out.p_rod_pa] {
                let inside = pa > p.return_pa - 1e3 && pa < p.supply_pa + 1e3;
                assert!(inside, "{x0}, 1 ms steps: {pa} Pa at {} s", row.t_s);
            }
        }
    }
}

#[test]
fn ros4_is_refused_where_the_reference_form_has_no_jacobian_for_it() {
    // the on/off pair and the rudder servo step their own reference forms (RK4 or Euler): a
    // configuration asking them for ros4 is a load error naming the key and the value
    for file in ["onoff-pwm.toml", "rudder-servo-skydrol-ld4.toml"] {
        let set = ["simulation.integrator=\"ros4\"".to_string()];
        let err = match HilConfig::load(&root().join("hil-config").join(file), &set) {
            Ok(_) => panic!("{file}: ros4 accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains("simulation.integrator") && err.contains("ros4"),
            "{file}: {err}"
        );
    }
    // and gt-fuel takes it
    assert!(HilConfig::load(
        &root().join("hil-config/gt-fuel.toml"),
        &["simulation.integrator=\"ros4\"".to_string()]
    )
    .is_ok());
}

#[test]
fn ros4_settings_are_read_and_each_bad_value_names_its_key() {
    let load = |set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        HilConfig::load(&root().join("hil-config/gt-fuel.toml"), &set)
    };
    let c = load(&[
        "simulation.integrator=\"ros4\"",
        "simulation.ros4.max_steps_per_tick=20",
        "simulation.ros4.pressure_tol_pa=50.0",
    ])
    .expect("ros4 settings load");
    let p = &c.actuators[0].params;
    assert_eq!(p.ros4.max_steps_per_tick, 20);
    assert_eq!(p.ros4.pressure_tol_pa, 50.0);
    assert_eq!(
        p.ros4.min_steps_per_tick, 2,
        "an absent key keeps its default"
    );
    for (key, value) in [
        ("max_steps_per_tick", "0"),
        ("max_steps_per_tick", "65"),
        ("min_steps_per_tick", "2.5"),
        ("min_steps_per_tick", "17"),
        ("position_tol_m", "0.0"),
        ("pressure_tol_pa", "-1.0"),
        ("velocity_tol_m_s", "0.0"),
    ] {
        let set = format!("simulation.ros4.{key}={value}");
        let err = match load(&[&set]) {
            Ok(_) => panic!("{set} accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains(&format!("simulation.ros4.{key}")),
            "{set}: {err}"
        );
    }
    let err = match load(&["simulation.ros4.tolerance=1.0"]) {
        Ok(_) => panic!("an unknown ros4 key accepted"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("tolerance"), "{err}");
}

#[test]
fn rk4_set_on_a_file_that_selects_ros4_keeps_rk4s_step() {
    // ros4's step has keys of its own: the file's reference_dt_s stays RK4's 10 us, so
    // switching back to RK4 on the command line runs it at a stable step
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-ros4-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let text = std::fs::read_to_string(root().join("hil-config/gt-fuel.toml")).expect("read");
    let text = text.replacen("integrator = \"rk4\"", "integrator = \"ros4\"", 1);
    assert!(text.contains("integrator = \"ros4\""));
    let file = dir.join("gt-fuel.toml");
    std::fs::write(&file, text).expect("write");
    std::fs::copy(
        root().join("hil-config/iceoryx2.toml"),
        dir.join("iceoryx2.toml"),
    )
    .expect("copy the iceoryx2 settings beside it");
    let ros4 = HilConfig::load(&file, &[]).expect("the ros4 file loads");
    assert_eq!(ros4.actuators[0].params.integrator, Integrator::Ros4);
    let set = ["simulation.integrator=\"rk4\"".to_string()];
    let rk4 = HilConfig::load(&file, &set).expect("rk4 on it loads");
    let p = &rk4.actuators[0].params;
    assert_eq!(p.integrator, Integrator::Rk4);
    assert_eq!(p.reference_dt_s, RK4_DT_S);
    std::fs::remove_dir_all(&dir).ok();
}
