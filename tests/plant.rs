//! A plant of several actuators (issue 8 items 2 and 3): each actuator is its own plant in one
//! tick, bit for bit; a bad command entry is rejected for its actuator only; shadow mode and
//! faults reach one actuator by name; the rig's configuration errors are one line naming the
//! file, the key, the value and the rule; the start-up budget refuses a plant that cannot fit.

use std::path::{Path, PathBuf};

use ehas_hil::config::{ConfigError, HilConfig};
use ehas_hil::faults::FaultSchedule;
use ehas_hil::rt::engine::{check_step_budget, Engine, PlantMode, Received, Rejection};
use ehas_hil::wire::{self, CommandFrame, MAX_ACTUATORS};

const RIG: &str = "hil-config/rigs/three-actuators.toml";

fn rig(sets: &[&str]) -> HilConfig {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    HilConfig::load(Path::new(RIG), &sets).expect("the three-actuator rig loads")
}

/// A command sample for `n` actuators whose entry `i` at tick `k` is a different current for
/// every actuator and tick (a closed-loop-like sweep), plus a load on the second.
fn sample(n: usize, k: u64) -> CommandFrame {
    let mut c = CommandFrame::default();
    c.header.count = n as u32;
    c.header.sequence = k + 1;
    c.header.send_time_ns = 1000 + k;
    for (i, e) in c.entries[..n].iter_mut().enumerate() {
        e.current_ma = 6.0 * ((k as f64) * 0.013 + i as f64).sin();
        e.load_n = if i == 1 { 200.0 } else { 0.0 };
    }
    c
}

/// Entry `i` of `c` as the one-entry sample of a one-actuator plant.
fn alone(c: &CommandFrame, i: usize) -> CommandFrame {
    let mut one = *c;
    one.header.count = 1;
    one.entries = [wire::CommandEntry::default(); MAX_ACTUATORS];
    one.entries[0] = c.entries[i];
    one
}

#[test]
fn the_rig_has_three_different_actuators_in_order() {
    let c = rig(&[]);
    assert_eq!(c.actuator_names(), ["fmv", "vsv", "rudder"]);
    let p: Vec<_> = c.actuators.iter().map(|a| &a.params).collect();
    assert_ne!(p[0].area_head_m2, p[1].area_head_m2, "vsv is larger");
    assert_eq!(p[0].name, p[1].name, "both gt-fuel style");
    assert!(p[2].name.starts_with("rudder"), "{}", p[2].name);
    assert_eq!(c.actuators[1].initial_position_m, 0.04);
    let e = Engine::new(&c, PlantMode::Simplified);
    let d = e.description();
    assert_eq!(d.count, 3);
    assert_eq!(d.index_of("vsv"), Some(1));
    assert_eq!(d.index_of("rudder"), Some(2));
    assert_eq!(d.actuators[0].valve_kind, wire::VALVE_PROPORTIONAL);
    assert_eq!(d.actuators[0].mode, wire::MODE_SIMPLIFIED);
    assert_eq!(d.tick_ns, 1_000_000);
}

#[test]
fn each_actuator_of_three_matches_its_own_one_actuator_run_bit_for_bit() {
    for mode in [
        PlantMode::Simplified,
        PlantMode::Reference,
        PlantMode::Shadow,
    ] {
        let c = rig(&[]);
        let mut plant = Engine::new(&c, mode);
        let mut alone_engines: Vec<Engine> =
            (0..3).map(|i| Engine::new(&c.single(i), mode)).collect();
        let ticks = if mode == PlantMode::Simplified {
            3000
        } else {
            300
        };
        for k in 0..ticks {
            // a sample every other tick, so the held command and the watchdog run too
            let cmd = (k % 2 == 0).then(|| sample(3, k));
            let out = plant.tick(cmd.as_ref(), false).clone();
            for (i, e) in alone_engines.iter_mut().enumerate() {
                let one = cmd.as_ref().map(|c| alone(c, i));
                let o = e.tick(one.as_ref(), false);
                assert_eq!(
                    out.feedback.entries[i], o.feedback.entries[0],
                    "{mode:?} tick {k}: actuator {i}'s feedback entry"
                );
                assert_eq!(out.actuators[i], o.actuators[0], "{mode:?} tick {k}: {i}");
                if let (Some(a), Some(b)) = (&out.shadow, &o.shadow) {
                    assert_eq!(a.entries[i], b.entries[0], "{mode:?} tick {k}: shadow {i}");
                }
            }
        }
        // the run moved every actuator (the comparison is not of three resting pistons)
        let end = plant.outcome();
        for i in 0..3 {
            let x0 = c.actuators[i].initial_position_m;
            assert!(
                (end.actuators[i].truth.position_m - x0).abs() > 1e-4,
                "{mode:?}: actuator {i} moved"
            );
        }
    }
}

#[test]
fn nan_in_entry_two_of_three_rejects_only_that_actuator() {
    let c = rig(&[]);
    let mut e = Engine::new(&c, PlantMode::Simplified);
    let good = sample(3, 0);
    e.tick(Some(&good), false);
    let mut bad = sample(3, 1);
    bad.entries[1].current_ma = f64::NAN;
    let out = e.tick(Some(&bad), false).clone();
    assert_eq!(out.received, Received::Rejected(Rejection::NotFinite));
    assert_eq!(out.actuators[0].received, Received::Applied);
    assert_eq!(
        out.actuators[1].received,
        Received::Rejected(Rejection::NotFinite)
    );
    assert_eq!(out.actuators[2].received, Received::Applied);
    let fb = &out.feedback;
    assert_eq!(fb.entries[0].status & wire::FB_COMMAND_REJECTED, 0);
    assert_ne!(fb.entries[1].status & wire::FB_COMMAND_REJECTED, 0);
    assert_eq!(fb.entries[2].status & wire::FB_COMMAND_REJECTED, 0);
    assert_ne!(
        fb.header.status & wire::FB_COMMAND_REJECTED,
        0,
        "the plant's OR"
    );
    // the others took the new sample, the rejected one kept its last valid entry
    assert_eq!(
        out.actuators[0].inputs.current_ma,
        bad.entries[0].current_ma
    );
    assert_eq!(
        out.actuators[2].inputs.current_ma,
        bad.entries[2].current_ma
    );
    assert_eq!(
        out.actuators[1].inputs.current_ma,
        good.entries[1].current_ma
    );
    assert_eq!(
        [0, 1, 2].map(|i| fb.entries[i].commands_rejected),
        [0, 1, 0]
    );
    assert_eq!(fb.header.command_sequence, 2, "the sample was applied");

    // commands for the on/off valve, and unknown flags, are refused by a proportional valve
    for flags in [wire::CMD_VALVE_BITS, wire::CMD_PWM, 1 << 9] {
        let mut s = sample(3, 2);
        s.entries[2].flags = flags;
        let out = e.tick(Some(&s), false);
        let why = if flags == 1 << 9 {
            Rejection::Flags
        } else {
            Rejection::ValveKind
        };
        assert_eq!(
            out.actuators[2].received,
            Received::Rejected(why),
            "{flags:#x}"
        );
        assert_eq!(out.actuators[0].received, Received::Applied);
        assert_eq!(out.actuators[1].received, Received::Applied);
    }

    // sample-level faults refuse the whole sample, for every actuator
    let mut v = sample(3, 3);
    v.header.version = 1;
    let mut n = sample(3, 4);
    n.header.count = 4;
    for (s, why) in [(v, Rejection::Version), (n, Rejection::Count)] {
        let out = e.tick(Some(&s), false);
        assert_eq!(out.received, Received::Rejected(why));
        assert!(out
            .actuators
            .iter()
            .all(|a| a.received == Received::Rejected(why)));
        assert!(out
            .feedback
            .active()
            .iter()
            .all(|f| f.status & wire::FB_COMMAND_REJECTED != 0));
    }

    // a sample covering only the first actuator leaves the others uncommanded
    let mut part = sample(3, 5);
    part.header.count = 1;
    let out = e.tick(Some(&part), false);
    assert_eq!(out.actuators[0].received, Received::Applied);
    assert_eq!(out.actuators[1].received, Received::Nothing);
    assert_eq!(out.actuators[2].received, Received::Nothing);
}

#[test]
fn shadow_mode_on_one_actuator_of_three() {
    let c = rig(&["actuator.vsv.mode=\"shadow\""]);
    // set in the file the same way
    let text = std::fs::read_to_string(RIG).expect("rig").replacen(
        "name = \"vsv\"\n",
        "name = \"vsv\"\nmode = \"shadow\"\n",
        1,
    );
    let dir = scratch("shadow-one");
    std::fs::write(
        dir.join("rig.toml"),
        text.replace(
            "../",
            &format!("{}/hil-config/", env!("CARGO_MANIFEST_DIR")),
        ),
    )
    .expect("write");
    let from_file = HilConfig::load(&dir.join("rig.toml"), &[]).expect("rig with a mode");
    assert_eq!(from_file.actuators[1].mode, Some(PlantMode::Shadow));
    assert_eq!(c.actuators[1].mode, Some(PlantMode::Shadow));
    assert_eq!(c.actuators[0].mode, None);

    let mut e = Engine::new(&c, PlantMode::Simplified);
    let d = e.description();
    assert_eq!(
        [0, 1, 2].map(|i| d.actuators[i].mode),
        [
            wire::MODE_SIMPLIFIED,
            wire::MODE_SHADOW,
            wire::MODE_SIMPLIFIED
        ]
    );
    assert!(e.has_shadow());
    let mut vsv_alone = Engine::new(&c.single(1), PlantMode::Simplified);
    for k in 0..200 {
        let s = sample(3, k);
        let out = e.tick(Some(&s), false).clone();
        let sh = out.shadow.expect("the shadow service is published");
        assert_eq!(sh.count, 3);
        assert_eq!(sh.shadow_mask, 0b010, "only vsv is in shadow mode");
        assert_eq!(sh.tick, k);
        assert_eq!(sh.entries[0], wire::ShadowEntry::default());
        assert_eq!(sh.entries[2], wire::ShadowEntry::default());
        let o = vsv_alone.tick(Some(&alone(&s, 1)), false);
        let mine = o.shadow.expect("shadow").entries[0];
        assert_eq!(sh.entries[1], mine, "tick {k}: vsv's shadow is its own");
        assert_eq!(
            sh.entries[1].simplified_position_m,
            out.actuators[1].truth.position_m
        );
    }
    // and a plant started in shadow mode keeps its explicitly simplified actuators simplified
    let c = rig(&["actuator.fmv.mode=\"simplified\""]);
    let e = Engine::new(&c, PlantMode::Shadow);
    assert_eq!(e.outcome().shadow.map(|s| s.shadow_mask), Some(0b110));
}

#[test]
fn a_fault_targeting_one_actuator_by_name_changes_only_that_one() {
    let c = rig(&[]);
    let text = "[[fault]]\nactuator = \"vsv\"\nkind = \"bias\"\ntarget = \"lvdt\"\nat_tick = 50\nmagnitude = 0.002\n\
                [[fault]]\nactuator = \"rudder\"\nkind = \"internal_leakage\"\nat_tick = 100\nmagnitude = 1e-11\n";
    let sched = FaultSchedule::from_toml_str("faults", text, c.tick_s()).expect("schedule");
    sched
        .check_targets("faults", &c.actuator_names())
        .expect("targets exist");
    let mut healthy = Engine::new(&c, PlantMode::Simplified);
    let mut faulty = Engine::with_faults(&c, PlantMode::Simplified, &sched);
    for k in 0..400 {
        let s = sample(3, k);
        let a = healthy.tick(Some(&s), false).clone();
        let b = faulty.tick(Some(&s), false).clone();
        // fmv: untouched
        assert_eq!(
            a.feedback.entries[0], b.feedback.entries[0],
            "tick {k}: fmv"
        );
        // vsv: the sensor reads 2 mm more from tick 50, its truth is untouched
        assert_eq!(
            a.actuators[1].truth, b.actuators[1].truth,
            "tick {k}: vsv truth"
        );
        if k >= 50 {
            let d = b.feedback.entries[1].position_m - a.feedback.entries[1].position_m;
            assert!((d - 0.002).abs() < 1e-12, "tick {k}: vsv bias {d}");
            assert_ne!(b.feedback.entries[1].fault_mask, 0);
        } else {
            assert_eq!(a.feedback.entries[1], b.feedback.entries[1]);
        }
        // rudder: a plant fault from tick 100 (its truth changes), not before
        if k < 100 {
            assert_eq!(a.actuators[2], b.actuators[2], "tick {k}: rudder");
        } else {
            assert_ne!(b.feedback.entries[2].fault_mask, 0, "tick {k}");
        }
    }
    assert_ne!(
        healthy.outcome().actuators[2].truth,
        faulty.outcome().actuators[2].truth,
        "the leak changed the rudder's physics"
    );

    // on a plant of several actuators every event must name one, and one that exists
    let anonymous = FaultSchedule::from_toml_str(
        "anon.toml",
        "[[fault]]\nkind = \"bias\"\ntarget = \"lvdt\"\nat_tick = 0\nmagnitude = 0.001\n",
        c.tick_s(),
    )
    .expect("parses");
    let e = anonymous
        .check_targets("anon.toml", &c.actuator_names())
        .expect_err("several actuators: name one");
    one_line(&e, "anon.toml", "fault[0].actuator", None);
    let unknown = FaultSchedule::from_toml_str(
        "ghost.toml",
        "[[fault]]\nactuator = \"ghost\"\nkind = \"bias\"\ntarget = \"lvdt\"\nat_tick = 0\nmagnitude = 0.001\n",
        c.tick_s(),
    )
    .expect("parses");
    let e = unknown
        .check_targets("ghost.toml", &c.actuator_names())
        .expect_err("no such actuator");
    one_line(&e, "ghost.toml", "fault[0].actuator", Some("\"ghost\""));
    // one actuator: the name is optional
    let gt = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).expect("gt-fuel");
    anonymous
        .check_targets("anon.toml", &gt.actuator_names())
        .expect("optional on one actuator");
    // and the schedule round-trips with its targets
    let again = FaultSchedule::from_toml_str("again", &sched.to_toml(), c.tick_s()).expect("rt");
    assert_eq!(again, sched);
}

// ---------------------------------------------------------------------------------------------
// Configuration

fn scratch(tag: &str) -> PathBuf {
    let d = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-plant-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// Writes a rig file whose parameter paths are absolute (to the shipped sets).
fn rig_file(dir: &Path, body: &str) -> PathBuf {
    let set = |n: &str| format!("{}/hil-config/{n}", env!("CARGO_MANIFEST_DIR"));
    let text = body
        .replace("GT", &set("gt-fuel.toml"))
        .replace("RUDDER", &set("rudder-skydrol-ld4.toml"));
    let p = dir.join("rig.toml");
    std::fs::write(&p, text).expect("write rig");
    p
}

/// The error is one line naming `file`, `key` and (if given) `value`.
fn one_line(e: &ConfigError, file: &str, key: &str, value: Option<&str>) {
    let t = e.to_string();
    assert!(!t.contains('\n'), "one line: {t}");
    assert!(t.contains(file), "names the file {file}: {t}");
    assert!(t.contains(key), "names the key {key}: {t}");
    if let Some(v) = value {
        assert!(t.contains(v), "names the value {v}: {t}");
    }
}

fn load_err(dir: &Path, body: &str, sets: &[&str]) -> (ConfigError, String) {
    let p = rig_file(dir, body);
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let e = HilConfig::load(&p, &sets).expect_err("refused");
    (e, p.display().to_string())
}

#[test]
fn rig_configuration_errors_are_one_line_naming_file_key_value_and_rule() {
    let dir = scratch("config");
    let two = |a: &str, b: &str| {
        format!(
            "name = \"r\"\n[[actuator]]\nname = \"{a}\"\nparameters = \"GT\"\n[[actuator]]\nname = \"{b}\"\nparameters = \"RUDDER\"\n"
        )
    };
    // duplicate names
    let (e, f) = load_err(&dir, &two("fmv", "fmv"), &[]);
    one_line(&e, &f, "actuator[1].name", Some("\"fmv\""));
    assert!(e.to_string().contains("duplicate"), "{e}");
    // empty, too long, bad characters
    for (name, rule) in [
        ("", "empty"),
        (&"x".repeat(33)[..], "at most 32 bytes"),
        ("fuel valve", "A-Z a-z 0-9 _ -"),
        ("vsv.1", "A-Z a-z 0-9 _ -"),
    ] {
        let (e, f) = load_err(&dir, &two("fmv", name), &[]);
        one_line(&e, &f, "actuator[1].name", Some(&format!("{name:?}")));
        assert!(e.to_string().contains(rule), "{rule}: {e}");
    }
    // 32 bytes is fine
    let ok = rig_file(&dir, &two("fmv", &"y".repeat(32)));
    assert!(HilConfig::load(&ok, &[]).is_ok());
    // an unknown mode
    let body =
        "name = \"r\"\n[[actuator]]\nname = \"fmv\"\nparameters = \"GT\"\nmode = \"turbo\"\n";
    let (e, f) = load_err(&dir, body, &[]);
    one_line(&e, &f, "actuator[0].mode", Some("\"turbo\""));
    assert!(
        e.to_string().contains("simplified, reference, shadow"),
        "{e}"
    );
    // an unknown key in an actuator table
    let body = "name = \"r\"\n[[actuator]]\nname = \"fmv\"\nparameters = \"GT\"\nvalves = 2\n";
    let (e, f) = load_err(&dir, body, &[]);
    one_line(&e, &f, "actuator[0].valves", None);
    // more than MAX_ACTUATORS
    let mut body = String::from("name = \"r\"\n");
    for i in 0..=MAX_ACTUATORS {
        body.push_str(&format!(
            "[[actuator]]\nname = \"a{i}\"\nparameters = \"GT\"\n"
        ));
    }
    let (e, f) = load_err(&dir, &body, &[]);
    one_line(&e, &f, "actuator", Some("65 actuators"));
    assert!(e.to_string().contains("at most 64"), "{e}");
    // exactly MAX_ACTUATORS loads
    let mut body = String::from("name = \"r\"\n");
    for i in 0..MAX_ACTUATORS {
        body.push_str(&format!(
            "[[actuator]]\nname = \"a{i}\"\nparameters = \"GT\"\n"
        ));
    }
    let p = rig_file(&dir, &body);
    assert_eq!(
        HilConfig::load(&p, &[]).expect("64 fit").actuators.len(),
        64
    );
    // unequal ticks
    let body = format!(
        "{}[actuator.simulation]\ntick_s = 0.002\nreference_dt_s = 1e-5\n",
        two("fmv", "rudder")
    );
    let (e, f) = load_err(&dir, &body, &[]);
    one_line(&e, &f, "actuator.rudder.simulation.tick_s", Some("0.002"));
    assert!(e.to_string().contains("one clock"), "{e}");
    // the same through --set
    let (e, f) = load_err(
        &dir,
        &two("fmv", "rudder"),
        &["actuator.fmv.simulation.tick_s=0.0005"],
    );
    one_line(&e, &f, "simulation.tick_s", Some("0.001"));
    // a missing parameter file
    let body = "name = \"r\"\n[[actuator]]\nname = \"fmv\"\nparameters = \"nowhere.toml\"\n";
    let (e, f) = load_err(&dir, body, &[]);
    one_line(&e, &f, "actuator[0].parameters", Some("\"nowhere.toml\""));
    // a bad value in a parameter override names the actuator and the key
    let body = format!("{}[actuator.valve]\nzeta = -1.0\n", two("fmv", "vsv"));
    let (e, f) = load_err(&dir, &body, &[]);
    one_line(&e, &f, "valve.zeta", Some("-1"));
    assert!(e.to_string().contains("actuator vsv"), "{e}");
    // --set to an actuator that does not exist, and a plant key without the actuator
    let (e, _) = load_err(&dir, &two("fmv", "vsv"), &["actuator.ghost.valve.zeta=0.8"]);
    assert!(
        e.to_string().contains("ghost") && e.to_string().contains("fmv, vsv"),
        "{e}"
    );
    let (e, _) = load_err(&dir, &two("fmv", "vsv"), &["valve.zeta=0.8"]);
    assert!(e.to_string().contains("actuator.fmv.valve.zeta"), "{e}");
    // a server key under an actuator is refused, not checked against its parameter set and
    // dropped: the rig's server sections are the plant's
    for (set, section, own) in [
        ("actuator.vsv.rt.priority=5", "rt", "rt.priority=5"),
        (
            "actuator.fmv.watchdog.timeout_s=0.08",
            "watchdog",
            "watchdog.timeout_s=0.08",
        ),
    ] {
        let (e, _) = load_err(&dir, &two("fmv", "vsv"), &[set]);
        let e = e.to_string();
        assert!(
            e.contains(set)
                && e.contains(&format!("[{section}] is a section of the rig"))
                && e.ends_with(&format!("set {own}")),
            "{e}"
        );
    }
}

#[test]
fn set_reaches_one_actuator_and_a_rig_round_trips_self_contained() {
    let c = rig(&["actuator.vsv.valve.zeta=0.8", "rt.priority=70"]);
    assert_eq!(c.actuators[1].params.valve_zeta, 0.8);
    assert_eq!(c.actuators[0].params.valve_zeta, 0.7, "fmv keeps its own");
    assert_eq!(c.server.rt.priority, 70);
    // the text alone loads again, without the parameter files, to the same configuration
    let text = c.to_toml();
    let again = HilConfig::from_text("<recorded configuration>", &text, &[]).expect("reloads");
    assert_eq!(again.actuators, c.actuators);
    assert_eq!(again.server, c.server);
    assert_eq!(again.name, c.name);
    assert_eq!(again.to_toml(), text);
    // a one-actuator plant: the plain parameter file as before, and its key without a prefix
    let gt = HilConfig::load(
        Path::new("hil-config/gt-fuel.toml"),
        &["valve.zeta=0.6".to_string()],
    )
    .expect("gt-fuel");
    assert_eq!(gt.actuators.len(), 1);
    assert_eq!(gt.actuators[0].name, "gt-fuel");
    assert_eq!(gt.actuators[0].params.valve_zeta, 0.6);
    assert!(gt.to_toml().starts_with("name = \"gt-fuel\""));
    let same = HilConfig::load(
        Path::new("hil-config/gt-fuel.toml"),
        &["actuator.gt-fuel.valve.zeta=0.6".to_string()],
    )
    .expect("gt-fuel by its actuator name");
    assert_eq!(same.actuators, gt.actuators);
}

#[test]
fn a_plant_over_its_budget_is_refused_with_one_line_naming_every_actuator() {
    // three reference actuators at 0.1 us substeps: ten thousand RK4 substeps each per 1 ms
    // tick, about 1.6 ms each even in an optimised build on a fast machine (1 us substeps, about
    // 160 us each optimised, fitted the budget in a release build)
    let sets = [
        "actuator.fmv.simulation.reference_dt_s=1e-7",
        "actuator.vsv.simulation.reference_dt_s=1e-7",
        "actuator.rudder.simulation.reference_dt_s=1e-7",
    ];
    let c = rig(&sets);
    let e = check_step_budget(&c, PlantMode::Reference).expect_err("over budget");
    assert_eq!(e.costs.len(), 3);
    assert!(e.tick_us > e.budget_us, "{e}");
    let sum: f64 = e.costs.iter().map(|(_, us)| us).sum();
    assert!(
        (sum - e.tick_us).abs() < 1e-6,
        "the plant's cost is the sum: {e}"
    );
    let t = e.to_string();
    assert!(!t.contains('\n'), "{t}");
    for n in ["fmv", "vsv", "rudder"] {
        assert!(t.contains(n), "names {n}: {t}");
    }
    assert!(t.contains("simulation.reference_dt_s = 1e-7"), "{t}");
    assert!(t.contains("budget of 500 us"), "{t}");
    // the same rig at its default 10 us substeps, simplified: fits
    assert!(check_step_budget(&rig(&[]), PlantMode::Simplified).is_ok());

    // the plant refuses to start, with one line naming the file
    let mut args = vec!["run".to_string(), "-c".into(), RIG.into(), "--model".into()];
    args.push("reference".into());
    for s in sets {
        args.push("--set".into());
        args.push(s.into());
    }
    args.push("--set".into());
    args.push(format!(
        "ipc.service_prefix=\"test/plant-budget-{}\"",
        std::process::id()
    ));
    args.extend(["--duration".into(), "5s".into()]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ehas-hil"))
        .args(&args)
        .output()
        .expect("run");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains(RIG) && lines[0].contains("rudder"),
        "{stderr}"
    );
}
