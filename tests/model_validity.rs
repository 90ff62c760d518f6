//! A model that goes non-finite or leaves its physical bounds is caught (issue 7, item 1):
//! in `simulate`/`validate`, in the engine (every model of shadow mode), in the loop (halt or
//! hold) and in the plant process (report and exit code); `simulation.reference_dt_s` has a
//! lower bound and start-up refuses a reference model that cannot keep up; the check
//! allocates nothing.
//!
//! The divergent case throughout is forward Euler at 100 us (10 substeps per 1 ms tick) with
//! the valve open, which reaches 5.6e4 bar within half a second while staying finite.

mod common;

use std::path::Path;
use std::process::Command as Process;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use common::{wait_for, TestRig, V1Client, PLANT};
use ehas_hil::config::{HilConfig, ModelInvalidAction};
use ehas_hil::ipc::{CommandSource, FeedbackSink, IpcError};
use ehas_hil::model::{AnyPlant, ModelKind, PlantFaults, PlantInputs, PlantOutputs, ValidityCheck};
use ehas_hil::rt::engine::{check_step_budget, Engine, PlantMode};
use ehas_hil::rt::looper::{LoopExit, LoopSettings, RtLoop, SharedCounters};
use ehas_hil::scenario::{self, Scenario};
use ehas_hil::telemetry::HistSet;
use ehas_hil::wire::v1::{Command, Feedback, ABI_VERSION};
use ehas_hil::wire::{self, CommandFrame, FeedbackFrame, ShadowFrame};

#[path = "support/one_actuator.rs"]
mod one_actuator;
use one_actuator::OneActuator;

#[path = "support/loop_rig.rs"]
mod loop_rig;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

const EULER_100US: [&str; 2] = [
    "simulation.integrator=\"euler\"",
    "simulation.reference_dt_s=1e-4",
];

fn cfg(sets: &[&str]) -> HilConfig {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &sets).expect("config")
}

fn with(base: &[&str], more: &[&str]) -> HilConfig {
    let v: Vec<&str> = base.iter().chain(more).copied().collect();
    cfg(&v)
}

fn cmd(seq: u64, i: f64) -> Command {
    Command {
        version: ABI_VERSION,
        sequence: seq,
        send_time_ns: 1000 + seq,
        current_ma: i,
        ..Command::default()
    }
}

fn finite(o: &PlantOutputs) -> bool {
    [o.position_m, o.velocity_m_s, o.p_head_pa, o.p_rod_pa]
        .iter()
        .all(|x| x.is_finite())
}

// ---------------------------------------------------------------------------------------------
// The bounds never fire on a healthy model

#[test]
fn every_shipped_scenario_stays_valid_on_every_shipped_configuration() {
    // Both models on every scenario that loads against each configuration: no false alarm, and
    // the margin to the bounds is printed (the largest share of a bound any run used).
    let mut runs = 0;
    let mut worst: (f64, String) = (0.0, String::new());
    // the rudder servo (seed 001) apart: its bounds come from the lumped valve keys its sets
    // keep, and its compliant structure rings (spec 4: 177 mm/s peak surface speed against
    // 100 mm/s no-load), which the rigid gt-fuel models do not
    let mut worst_rudder: (f64, String) = (0.0, String::new());
    let mut configs: Vec<_> = std::fs::read_dir("hil-config")
        .expect("hil-config")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        // the scenarios here command a current: an on/off valve set (seed 003) takes valve
        // bits or PWM and has its own checks (suite onoff)
        .filter(|p| {
            let text = std::fs::read_to_string(p).unwrap_or_default();
            !text.contains("kind = \"on_off_pair\"")
        })
        .collect();
    configs.sort();
    let mut scenarios: Vec<_> = std::fs::read_dir("hil-config/scenarios")
        .expect("scenarios")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenarios.sort();
    for c in &configs {
        let Ok(cfg) = HilConfig::load(c, &[]) else {
            continue;
        };
        for s in &scenarios {
            let Ok(sc) = Scenario::load(s, &cfg) else {
                continue;
            };
            for kind in [ModelKind::Simplified, ModelKind::Reference] {
                let mut plant = AnyPlant::new(kind, &cfg.actuators[0].params);
                let trace =
                    scenario::run(&mut plant, kind, kind.as_str(), &cfg, &sc, &mut |_, _| {})
                        .unwrap_or_else(|e| panic!("{} on {}: {e}", sc.name, c.display()));
                // the share of the bounds used (against the configured envelope, a lower bound of
                // the one in force)
                let b = ValidityCheck::new(&cfg.actuators[0].params).bounds();
                let w = if cfg.actuators[0].params.rudder.is_some() {
                    &mut worst_rudder
                } else {
                    &mut worst
                };
                for r in &trace.rows {
                    let o = &r.out;
                    let v = o.velocity_m_s.abs() / b.velocity_max_m_s;
                    let p = (o.p_head_pa.abs().max(o.p_rod_pa.abs())) / b.pressure_max_pa;
                    let share = v.max(p);
                    if share > w.0 {
                        *w = (
                            share,
                            format!(
                                "{} {} on {} (velocity {v:.3}, pressure {p:.3})",
                                kind.as_str(),
                                sc.name,
                                c.display()
                            ),
                        );
                    }
                }
                runs += 1;
            }
        }
    }
    eprintln!(
        "{runs} runs; largest share of a bound used: {:.3} ({})",
        worst.0, worst.1
    );
    eprintln!(
        "rudder servo: largest share of a bound used: {:.3} ({})",
        worst_rudder.0, worst_rudder.1
    );
    assert!(runs >= 20, "only {runs} scenario runs");
    // a healthy run stays far inside (the module docs quote this margin)
    assert!(worst.0 < 0.3, "{worst:?}");
    // the rudder servo's sets ran too, and stay inside with a smaller margin
    assert!(
        worst_rudder.0 > 0.0 && worst_rudder.0 < 0.75,
        "{worst_rudder:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// simulate / validate

#[test]
fn scenario_run_stops_at_forward_euler_divergence() {
    let c = cfg(&EULER_100US);
    let sc = Scenario::load(Path::new("hil-config/scenarios/open-step.toml"), &c).expect("sc");
    let mut plant = AnyPlant::new(ModelKind::Reference, &c.actuators[0].params);
    let e = scenario::run(
        &mut plant,
        ModelKind::Reference,
        "reference",
        &c,
        &sc,
        &mut |_, _| {},
    )
    .expect_err("forward Euler at 100 us is caught");
    assert_eq!(e.model, ModelKind::Reference);
    assert!(e.tick < sc.ticks(c.tick_s()));
    assert!(
        e.value.is_nan() || e.value < e.low || e.value > e.high,
        "the value reported breaks its bound: {e}"
    );
    // the same scenario with RK4 at the same step is valid to the end
    let c = cfg(&["simulation.reference_dt_s=1e-4"]);
    let mut plant = AnyPlant::new(ModelKind::Reference, &c.actuators[0].params);
    assert!(scenario::run(
        &mut plant,
        ModelKind::Reference,
        "reference",
        &c,
        &sc,
        &mut |_, _| {}
    )
    .is_ok());
}

fn cli(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Process::new(PLANT)
        .args(args)
        .output()
        .expect("run ehas-hil");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_one_line_naming_tick_and_variable(stderr: &str) {
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line: {stderr}");
    let l = lines[0];
    assert!(l.contains("reference model invalid at tick "), "{l}");
    assert!(
        ["position_m", "velocity_m_s", "p_head_pa", "p_rod_pa"]
            .iter()
            .any(|v| l.contains(v)),
        "names the variable: {l}"
    );
    assert!(l.contains("integrator = euler"), "{l}");
}

#[test]
fn simulate_and_validate_refuse_a_diverging_model_with_one_line() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-validity-cli-{}", std::process::id()));
    let out = dir.join("trace.csv");
    let plot = dir.join("plot.svg");
    let sets = ["--set", EULER_100US[0], "--set", EULER_100US[1]];
    let mut args = vec!["simulate", "-m", "reference", "-o", out.to_str().unwrap()];
    args.extend(sets);
    let (code, _, stderr) = cli(&args);
    assert_eq!(code, Some(2), "{stderr}");
    assert_one_line_naming_tick_and_variable(&stderr);
    assert!(!out.exists(), "no trace of a diverged model is written");

    let mut args = vec!["validate", "--plot", plot.to_str().unwrap()];
    args.extend(sets);
    let (code, stdout, stderr) = cli(&args);
    assert_eq!(code, Some(2), "{stdout}{stderr}");
    assert_one_line_naming_tick_and_variable(&stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------------
// The engine: latch, count, hold the last valid state, every model of shadow mode

/// Ticks `e` with an open valve until the flag appears (at most `limit` ticks); returns the
/// tick outcomes' truths up to and including the flagged one.
fn tick_until_flag(e: &mut Engine, limit: u64) -> Vec<(PlantOutputs, Feedback)> {
    let mut seen = Vec::new();
    for k in 0..limit {
        let o = e.tick1(Some(&cmd(k + 1, 5.0)), false);
        seen.push((o.truth, o.feedback));
        if o.feedback.status & wire::FB_MODEL_INVALID != 0 {
            break;
        }
    }
    seen
}

#[test]
fn engine_catches_forward_euler_latches_counts_and_halts_by_default() {
    let c = cfg(&EULER_100US);
    assert_eq!(
        c.server.rt.on_model_invalid,
        ModelInvalidAction::Halt,
        "default"
    );
    let mut e = Engine::new(&c, PlantMode::Reference);
    let seen = tick_until_flag(&mut e, 2000);
    let (last_truth, last_fb) = seen[seen.len() - 1];
    assert_ne!(
        last_fb.status & wire::FB_MODEL_INVALID,
        0,
        "caught within 2 s"
    );
    let first = e.model_invalid().expect("latched");
    assert_eq!(
        first.tick, last_fb.tick,
        "the tick that went invalid is the one flagged"
    );
    assert_eq!(first.model, ModelKind::Reference);
    assert_eq!(e.counters().models_invalid, 1);
    assert!(e.halt_requested());
    // every earlier tick was unflagged; the flagged one publishes the last valid state
    for (_, fb) in &seen[..seen.len() - 1] {
        assert_eq!(fb.status & wire::FB_MODEL_INVALID, 0);
    }
    let before = seen[seen.len() - 2].0;
    assert_eq!(last_truth, before, "the last valid state is published");
    assert!(finite(&last_truth));
    assert_eq!(last_fb.p_head_pa, before.p_head_pa);
    assert_eq!(last_fb.position_m, before.position_m);
    let b = ValidityCheck::new(&c.actuators[0].params).bounds();
    assert!(
        last_fb.p_head_pa.abs() <= b.pressure_max_pa && last_fb.p_rod_pa.abs() <= b.pressure_max_pa
    );

    // the same run with RK4: never flagged
    let c = cfg(&["simulation.reference_dt_s=1e-4"]);
    let mut e = Engine::new(&c, PlantMode::Reference);
    let seen = tick_until_flag(&mut e, seen.len() as u64 + 200);
    assert!(seen
        .iter()
        .all(|(_, fb)| fb.status & wire::FB_MODEL_INVALID == 0));
    assert!(e.model_invalid().is_none() && !e.halt_requested());
}

#[test]
fn hold_keeps_serving_the_last_valid_state_with_the_flag_latched() {
    let c = with(&EULER_100US, &["rt.on_model_invalid=\"hold\""]);
    let mut e = Engine::new(&c, PlantMode::Reference);
    let seen = tick_until_flag(&mut e, 2000);
    let (held, _) = seen[seen.len() - 1];
    let first = e.model_invalid().expect("caught");
    assert!(!e.halt_requested(), "hold never asks the loop to stop");
    for k in 0..100 {
        // commands keep being applied (counted), the state stays held, the flag latched
        let o = e.tick1(Some(&cmd(10_000 + k, -5.0)), false);
        assert_ne!(o.feedback.status & wire::FB_MODEL_INVALID, 0);
        assert_eq!(o.truth, held);
        assert_eq!(o.feedback.current_applied_ma, -5.0);
    }
    assert_eq!(
        e.model_invalid(),
        Some(first),
        "the first value stays latched"
    );
    assert_eq!(e.counters().models_invalid, 1, "counted once");
}

#[test]
fn shadow_mode_checks_the_reference_beside_the_plant() {
    let c = with(&EULER_100US, &["rt.on_model_invalid=\"hold\""]);
    let mut e = Engine::new(&c, PlantMode::Shadow);
    let mut flagged_shadow = None;
    for k in 0..2000 {
        let o = e.tick1(Some(&cmd(k + 1, 5.0)), false);
        if o.feedback.status & wire::FB_MODEL_INVALID != 0 {
            flagged_shadow = o.shadow;
            break;
        }
    }
    let sh = flagged_shadow.expect("the shadow reference's divergence is caught");
    let first = e.model_invalid().expect("latched");
    assert_eq!(
        first.model,
        ModelKind::Reference,
        "it is the shadow that diverged"
    );
    assert!([
        sh.reference_p_head_pa,
        sh.reference_p_rod_pa,
        sh.reference_velocity_m_s
    ]
    .iter()
    .all(|x| x.is_finite()));
    // the simplified plant keeps running (it is healthy); the shadow stays held
    let mut positions = Vec::new();
    for k in 0..20 {
        let o = e.tick1(Some(&cmd(5000 + k, -5.0)), false);
        let s = o.shadow.expect("shadow");
        assert_eq!(s.reference_p_head_pa, sh.reference_p_head_pa);
        assert_ne!(o.feedback.status & wire::FB_MODEL_INVALID, 0);
        positions.push(o.truth.position_m);
    }
    assert!(
        positions[19] < positions[0],
        "the simplified plant still moves"
    );
    assert_eq!(e.counters().models_invalid, 1);
}

// ---------------------------------------------------------------------------------------------
// The loop: halt exits with LoopExit::ModelInvalid after publishing the flagged tick

struct OpenValve {
    seq: u64,
    published: Vec<Feedback>,
}

impl CommandSource for OpenValve {
    fn take_newest(&mut self) -> Result<(Option<CommandFrame>, u32), IpcError> {
        self.seq += 1;
        Ok((Some(cmd(self.seq, 5.0).to_frame()), 1))
    }
}

impl FeedbackSink for OpenValve {
    fn publish(&mut self, f: &FeedbackFrame) -> Result<(), IpcError> {
        self.published
            .push(Feedback::from_frame(&f.header, &f.entries[0]));
        Ok(())
    }
    fn publish_shadow(&mut self, _: &ShadowFrame) -> Result<(), IpcError> {
        Ok(())
    }
}

fn run_loop(c: &HilConfig, max_ticks: u64) -> (LoopExit, Engine, SharedCounters, OpenValve) {
    let mut engine = Engine::new(c, PlantMode::Reference);
    let (mut ch, _ends) = loop_rig::channels(4096);
    let settings = LoopSettings {
        max_catch_up_ticks: 10,
        ..loop_rig::settings(200_000, max_ticks)
    };
    let counters = SharedCounters::default();
    let stop = AtomicBool::new(false);
    let mut io = OpenValve {
        seq: 0,
        published: Vec::with_capacity(max_ticks as usize),
    };
    let mut lp = RtLoop::new(settings, Box::new(HistSet::new(1_000_000_000)));
    let exit = lp.run(&mut engine, &mut io, &mut ch, &counters, &stop);
    (exit, engine, counters, io)
}

#[test]
fn the_loop_halts_after_publishing_the_flagged_tick_or_holds() {
    let (exit, engine, counters, io) = run_loop(&cfg(&EULER_100US), 3000);
    assert_eq!(exit, LoopExit::ModelInvalid);
    let first = engine.model_invalid().expect("caught");
    assert_eq!(
        counters.model_invalid(),
        Some(first),
        "handed to the non-real-time side"
    );
    let last = io.published.last().expect("published");
    assert_eq!(
        last.tick, first.tick,
        "stopped right after the flagged tick"
    );
    assert_ne!(last.status & wire::FB_MODEL_INVALID, 0);
    assert!(last.p_head_pa.is_finite() && last.p_rod_pa.is_finite());
    assert_eq!(engine.ticks(), first.tick + 1);

    let c = with(&EULER_100US, &["rt.on_model_invalid=\"hold\""]);
    let n = first.tick + 50;
    let (exit, engine, counters, io) = run_loop(&c, n);
    assert_eq!(exit, LoopExit::TickLimit, "hold keeps running");
    assert_eq!(engine.ticks(), n);
    assert_eq!(counters.model_invalid().map(|e| e.tick), Some(first.tick));
    let after = &io.published[first.tick as usize..];
    assert_eq!(after.len(), 50);
    assert!(after.iter().all(|f| f.status & wire::FB_MODEL_INVALID != 0));
    assert!(after.iter().all(|f| f.p_head_pa == after[0].p_head_pa));
}

// ---------------------------------------------------------------------------------------------
// The plant process: the report names tick and variable, the exit is non-zero

#[test]
fn the_plant_halts_on_a_diverging_model_reports_tick_and_variable_and_exits_1() {
    let rig = TestRig::new("invalid-halt");
    let mut plant = rig.spawn_plant("plant", &EULER_100US, &["--model", "reference"]);
    let ctl = rig.connect("ctl-invalid");
    let mut flagged = None;
    for k in 0..20_000u64 {
        let _ = ctl.send1(&cmd(k + 1, 5.0));
        match ctl.wait1(Duration::from_millis(50)) {
            Ok(Some(fb)) if fb.status & wire::FB_MODEL_INVALID != 0 => {
                flagged = Some(fb);
                break;
            }
            Ok(Some(_)) => {}
            _ => {
                let exited = match plant.child.as_mut() {
                    Some(c) => matches!(c.try_wait(), Ok(Some(_))),
                    None => true,
                };
                if exited {
                    break;
                }
            }
        }
    }
    let code = plant.wait(Duration::from_secs(20));
    assert_eq!(code, Some(1), "halt exits 1: {}", plant.stderr_text());
    let stdout = plant.stdout_text();
    let line = stdout
        .lines()
        .find(|l| l.starts_with("MODEL INVALID: "))
        .unwrap_or_else(|| panic!("report line: {stdout}"));
    assert!(line.contains("reference model invalid at tick "), "{line}");
    assert!(line.contains("rt.on_model_invalid = \"halt\""), "{line}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rig.dir.join("plant/summary.json")).expect("summary.json"),
    )
    .expect("json");
    assert_eq!(summary["exit"], "ModelInvalid");
    assert_eq!(summary["models_invalid"], 1);
    let mi = &summary["model_invalid"];
    let tick = mi["tick"].as_u64().expect("tick");
    let var = mi["variable"].as_str().expect("variable");
    assert!(
        ["position_m", "velocity_m_s", "p_head_pa", "p_rod_pa"].contains(&var),
        "{mi}"
    );
    assert!(
        line.contains(&format!("tick {tick}: {var} = ")),
        "{line} vs {mi}"
    );
    if let Some(fb) = flagged {
        assert_eq!(fb.tick, tick, "the flagged feedback is the invalid tick's");
        assert!(fb.p_head_pa.is_finite());
    }
}

#[test]
fn the_plant_holds_on_request_and_keeps_publishing_the_flagged_state() {
    let rig = TestRig::new("invalid-hold");
    let mut plant = rig.spawn_plant(
        "plant",
        &[
            EULER_100US[0],
            EULER_100US[1],
            "rt.on_model_invalid=\"hold\"",
        ],
        // stops on its own (a SIGTERM this early could beat the plant's signal handler, item 6)
        &["--model", "reference", "--duration", "4s"],
    );
    let ctl = rig.connect("ctl-invalid-hold");
    let mut seq = 0u64;
    let first = wait_for(&ctl, Duration::from_secs(30), |fb| {
        seq += 1;
        let _ = ctl.send1(&cmd(seq, 5.0));
        fb.status & wire::FB_MODEL_INVALID != 0
    })
    .expect("the flag is published");
    // 100 ticks later: still running, still flagged, still the same finite state
    let later = wait_for(&ctl, Duration::from_secs(10), |fb| {
        fb.tick >= first.tick + 100
    })
    .expect("the plant keeps publishing");
    assert_ne!(later.status & wire::FB_MODEL_INVALID, 0, "latched");
    assert_eq!(later.p_head_pa, first.p_head_pa);
    assert!(later.p_head_pa.is_finite());
    assert_eq!(
        plant.wait(Duration::from_secs(30)),
        Some(1),
        "{}",
        plant.stderr_text()
    );
    let stdout = plant.stdout_text();
    assert!(
        stdout.contains("MODEL INVALID: ") && stdout.contains("the last valid state was held"),
        "{stdout}"
    );
}

// ---------------------------------------------------------------------------------------------
// Configuration: reference_dt_s lower bound, rt.on_model_invalid, the start-up budget

#[test]
fn reference_dt_s_below_the_bound_is_refused() {
    let err = HilConfig::load(
        Path::new("hil-config/gt-fuel.toml"),
        &["simulation.reference_dt_s=1e-9".to_string()],
    )
    .expect_err("1e6 substeps per tick are refused");
    let text = err.to_string();
    assert!(
        text.contains("simulation.reference_dt_s = 0.000000001"),
        "{text}"
    );
    assert!(
        text.contains("at most 100000 reference substeps per tick"),
        "{text}"
    );
    // the bound itself is accepted
    assert!(HilConfig::load(
        Path::new("hil-config/gt-fuel.toml"),
        &["simulation.reference_dt_s=1e-8".to_string()]
    )
    .is_ok());
}

#[test]
fn on_model_invalid_is_validated_and_round_trips() {
    let err = HilConfig::load(
        Path::new("hil-config/gt-fuel.toml"),
        &["rt.on_model_invalid=\"ignore\"".to_string()],
    )
    .expect_err("unknown action");
    assert!(err.to_string().contains("rt.on_model_invalid"), "{err}");
    let c = cfg(&["rt.on_model_invalid=\"hold\""]);
    assert_eq!(c.server.rt.on_model_invalid, ModelInvalidAction::Hold);
    let again = HilConfig::from_text("snapshot", &c.to_toml(), &[]).expect("round trip");
    assert_eq!(again.server.rt.on_model_invalid, ModelInvalidAction::Hold);
}

#[test]
fn start_up_refuses_a_reference_model_that_cannot_step_a_tick_in_its_budget() {
    // 50 000 RK4 substeps per 1 ms tick: tens of ms, far beyond the 0.5 ms budget
    let slow = cfg(&["simulation.reference_dt_s=2e-8"]);
    for mode in [PlantMode::Reference, PlantMode::Shadow] {
        let e = check_step_budget(&slow, mode).expect_err("refused");
        assert_eq!(e.substeps, 50_000);
        let text = e.to_string();
        assert!(
            text.starts_with("simulation.reference_dt_s = 2e-8: "),
            "{text}"
        );
        assert!(e.suggest > 2e-8, "{text}");
    }
    assert!(
        check_step_budget(&slow, PlantMode::Simplified).is_ok(),
        "not measured"
    );
    // the default 10 us fits (a hundred substeps)
    assert!(check_step_budget(&cfg(&[]), PlantMode::Reference).is_ok());

    // ros4 takes its steps from [simulation.ros4], so a plant of ros4 actuators over the
    // budget is told the step cap, not reference_dt_s (which ros4 does not read)
    let mut many = cfg(&[
        "simulation.integrator=\"ros4\"",
        "simulation.ros4.min_steps_per_tick=64",
        "simulation.ros4.max_steps_per_tick=64",
    ]);
    let one = many.actuators[0].clone();
    many.actuators = (0..400)
        .map(|i| {
            let mut a = one.clone();
            a.name = format!("fmv{i}");
            a
        })
        .collect();
    let e = check_step_budget(&many, PlantMode::Reference).expect_err("refused");
    assert_eq!(e.ros4_max_steps, Some(64));
    let text = e.to_string();
    assert!(
        text.starts_with("actuator.")
            && text.contains(".simulation.ros4.max_steps_per_tick = 64: "),
        "{text}"
    );
    assert!(!text.contains("reference_dt_s"), "{text}");

    // the plant refuses to start, with one line naming the key
    let (code, _, stderr) = cli(&[
        "run",
        "--model",
        "reference",
        "--set",
        "simulation.reference_dt_s=2e-8",
        "--set",
        &format!("ipc.service_prefix=\"test/budget-{}\"", std::process::id()),
        "--duration",
        "5s",
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains("simulation.reference_dt_s = 2e-8"),
        "{stderr}"
    );
}

// ---------------------------------------------------------------------------------------------
// No allocation

#[test]
fn the_check_allocates_nothing_through_divergence_hold_and_shadow() {
    for (mode, sets) in [
        (
            PlantMode::Reference,
            vec![
                EULER_100US[0],
                EULER_100US[1],
                "rt.on_model_invalid=\"hold\"",
            ],
        ),
        (
            PlantMode::Shadow,
            vec![
                EULER_100US[0],
                EULER_100US[1],
                "rt.on_model_invalid=\"hold\"",
            ],
        ),
        (PlantMode::Simplified, vec![]),
    ] {
        let c = cfg(&sets);
        let mut e = Engine::new(&c, mode);
        e.tick1(Some(&cmd(1, 5.0)), false);
        let cmds: Vec<Command> = (0..1500).map(|k| cmd(k + 2, 5.0)).collect();
        let (flagged, heap) = counting_alloc::count(|| {
            let mut flagged = 0u32;
            for c in &cmds {
                let o = e.tick1(Some(c), false);
                flagged += (o.feedback.status & wire::FB_MODEL_INVALID != 0) as u32;
            }
            flagged
        });
        assert_eq!(heap.events(), 0, "{mode:?}: {heap:?}");
        if mode != PlantMode::Simplified {
            assert!(
                flagged > 0,
                "{mode:?}: the divergence happened inside the count"
            );
        }
    }
    // the check alone
    let c = cfg(&[]);
    let mut v = ValidityCheck::new(&c.actuators[0].params);
    let mut inputs = PlantInputs::at_rest(&c.actuators[0].params);
    let (_, heap) = counting_alloc::count(|| {
        let mut bad = 0;
        for k in 0..1000 {
            inputs.load_n = k as f64;
            v.observe(&inputs, &PlantFaults::default());
            let o = PlantOutputs {
                p_head_pa: k as f64 * 1e6,
                ..PlantOutputs::default()
            };
            bad += v.check_tick(k, ModelKind::Simplified, &o).is_err() as u32;
        }
        bad
    });
    assert_eq!(heap.events(), 0);
}
