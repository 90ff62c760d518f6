//! A foreign client drives ABI 3: Python with iceoryx2==0.10.0 from PyPI reads the plant's
//! description, resolves one actuator of three by name, commands it (a lever input too, which
//! its proportional valve ignores) and reads its feedback, ABI 3's fields included. The test provisions a virtualenv under target/ from
//! tools/requirements.txt when it is missing (PyPI must be reachable the first time).

mod common;

use std::path::PathBuf;
use std::process::Command;

use common::TestRig;

/// The tests of this file run one at a time: one provisions the venv while the other waits,
/// and two plants and two Python clients at once on a 2-core machine make the clients miss
/// ticks (py_client.py then misses the one feedback that carries `FB_COMMAND_REJECTED`).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The virtualenv with iceoryx2 (tools/requirements.txt).
fn python() -> PathBuf {
    common::python_venv(
        "py-venv",
        "tools/requirements.txt",
        "import iceoryx2, sys; sys.exit(0 if iceoryx2 else 1)",
    )
}

/// The example rig: fmv (index 0), vsv (index 1), rudder (index 2).
const RIG: &str = "hil-config/rigs/three-actuators.toml";

/// Runs `tools/py_client.py` with `args` against the plant of `rig`; its JSON summary, or the
/// exit code and output when it fails.
fn py_client(
    py: &PathBuf,
    rig: &TestRig,
    args: &[&str],
) -> Result<serde_json::Value, (i32, String)> {
    let out = Command::new(py)
        .args([
            "tools/py_client.py",
            "--prefix",
            &rig.prefix,
            "--iox-config",
            "hil-config/iceoryx2.toml",
        ])
        .args(args)
        .output()
        .expect("run py_client");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    if !out.status.success() {
        return Err((
            out.status.code().unwrap_or(-1),
            format!("{stdout}\n{stderr}"),
        ));
    }
    serde_json::from_str(stdout.trim()).map_err(|e| (0, format!("{e}: {stdout}\n{stderr}")))
}

/// The client resolves `vsv` by name from the description and commands it alone: entries
/// before it go out as zeros (fmv is commanded to 0 mA), the one after it (rudder) is not
/// commanded; a NaN in vsv's entry is rejected for vsv only.
#[test]
fn python_client_drives_one_actuator_of_three_by_name() {
    let _serial = one_at_a_time();
    let py = python();
    let rig = TestRig::new("python");
    let _plant = rig.spawn_plant("plant", &[], &["-c", RIG]);
    let r = py_client(
        &py,
        &rig,
        &[
            "--actuator",
            "vsv",
            "--observe-others",
            "--current-ma",
            "3.0",
            "--lever-input-m",
            "0.002",
            "--ticks",
            "300",
        ],
    )
    .unwrap_or_else(|(code, out)| panic!("py_client failed ({code}):\n{out}"));
    assert_eq!(
        r["plant_actuators"],
        serde_json::json!(["fmv", "vsv", "rudder"]),
        "{r}"
    );
    assert_eq!(r["index"], 1, "{r}");
    assert_eq!(r["tick_ns"], 1_000_000, "{r}");
    assert_eq!(r["feedback_received"], 300, "{r}");
    assert_eq!(r["echoes_ok"], true, "{r}");
    assert!(r["max_sequence_echoed"].as_u64().unwrap_or(0) >= 290, "{r}");
    assert_eq!(r["feedback_version"], ehas_hil::wire::ABI_VERSION, "{r}");
    assert_eq!(r["abi_version"], 3, "{r}");
    assert_eq!(
        r["type_names"],
        serde_json::json!(["ehas_hil::CommandFrame_v3", "ehas_hil::FeedbackFrame_v3"]),
        "{r}"
    );
    assert_eq!(r["entry_bytes"], serde_json::json!([80, 128]), "{r}");
    // ABI 3's feedback fields, read through the mirror: no fault on this run, so the rod
    // position is the LVDT's; 3 mA opens the proportional valve part way, on one opening
    assert_eq!(r["last_rod_position_m"], r["last_position_m"], "{r}");
    let opening = r["last_valve_opening_1"].as_f64().unwrap_or(0.0);
    assert!(opening > 0.0 && opening <= 1.0, "{r}");
    assert_eq!(r["last_valve_opening_2"], 0.0, "{r}");
    assert_eq!(r["last_reserved2"], 0, "{r}");
    assert_eq!(r["feedback_count"], 3, "{r}");
    // 3 mA extends vsv from its initial 40 mm (the rig's actuator.initial.position_m)
    let (p0, p1) = (
        r["first_position_m"].as_f64().unwrap_or(0.0),
        r["last_position_m"].as_f64().unwrap_or(0.0),
    );
    assert!((p0 - 0.040).abs() < 0.001 && p1 > p0 + 0.005, "{r}");
    assert_eq!(r["last_current_applied_ma"], 3.0, "{r}");
    // the NaN entry was rejected and counted for vsv, never applied
    let before = r["rejected_before"].as_u64().expect("rejected_before");
    assert_eq!(r["rejected_after"].as_u64(), Some(before + 1), "{r}");
    assert_eq!(r["rejected_flag_seen"], true, "{r}");
    // fmv, before vsv, was commanded by the zeros of its entry (0 mA, no rejection, no
    // watchdog); rudder, after it, was never commanded
    let fmv = &r["others"]["fmv"];
    assert_eq!(fmv["current_applied_ma"], 0.0, "{r}");
    assert_eq!(fmv["commands_rejected"], 0, "{r}");
    let fmv_status = fmv["status"].as_u64().expect("status");
    assert_eq!(fmv_status & (STALE | NO_COMMAND_YET | REJECTED), 0, "{r}");
    let rudder = &r["others"]["rudder"];
    assert_eq!(rudder["commands_rejected"], 0, "{r}");
    let rudder_status = rudder["status"].as_u64().expect("status");
    assert_ne!(rudder_status & NO_COMMAND_YET, 0, "{r}");
    // a name the plant does not have: exit 2, naming the ones it has
    let (code, out) = py_client(&py, &rig, &["--actuator", "hpt", "--ticks", "1"])
        .expect_err("an unknown actuator");
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("'hpt'") && out.contains("'rudder'"), "{out}");
}

const STALE: u64 = ehas_hil::wire::FB_STALE_COMMAND as u64;
const NO_COMMAND_YET: u64 = ehas_hil::wire::FB_NO_COMMAND_YET as u64;
const REJECTED: u64 = ehas_hil::wire::FB_COMMAND_REJECTED as u64;

/// The Python snippet of docs/abi.md ("A Python client") as written there: its code block,
/// run against a live plant of three actuators with the rig's prefix and the name `vsv`,
/// closes its P loop on vsv to 30 mm (from 40).
#[test]
fn the_python_snippet_of_the_abi_doc_runs() {
    let doc = std::fs::read_to_string("docs/abi.md").expect("docs/abi.md");
    let at = doc
        .find("### A Python client")
        .expect("docs/abi.md has the section \"A Python client\"");
    let block = &doc[at..];
    let start = block.find("```python\n").expect("a python block") + "```python\n".len();
    let code = &block[start..start + block[start..].find("\n```").expect("block end")];
    let _serial = one_at_a_time();
    let py = python();
    let rig = TestRig::new("python-doc");
    let script = rig.dir.join("client.py");
    std::fs::write(&script, code).expect("write the snippet");
    let _plant = rig.spawn_plant("plant", &[], &["-c", RIG]);
    let out = Command::new(&py)
        .arg(&script)
        .arg(&rig.prefix)
        .arg("vsv")
        .env("PYTHONPATH", "tools")
        .output()
        .expect("run the snippet");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "the snippet failed:\n{stdout}\n{stderr}"
    );
    // the rig's iceoryx2 file is iceoryx2's global configuration too: no fallback on defaults
    assert!(!stderr.contains("No config file was loaded"), "{stderr}");
    // "vsv (index 1) tick N: position 30.02 mm, status 0x0, echoed sequence 499"
    assert!(stdout.starts_with("vsv (index 1) tick "), "{stdout}");
    let field = |name: &str| -> f64 {
        let rest = &stdout[stdout
            .find(name)
            .unwrap_or_else(|| panic!("{name} in {stdout}"))
            + name.len()..];
        let num: String = rest
            .trim_start()
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        num.parse()
            .unwrap_or_else(|_| panic!("{name} value in {stdout}"))
    };
    assert!((field("position") - 30.0).abs() < 1.0, "{stdout}");
    assert!(field("echoed sequence") >= 400.0, "{stdout}");
}

/// With no plant on its prefix (the default `ehas/gt-fuel` while a rig serves
/// `ehas/three-actuators`, say), the client says so in one line naming the prefix after its
/// timeout, instead of a Python traceback ending in `DoesNotExist`.
#[test]
fn python_client_without_a_plant_says_so_in_one_line() {
    let _one = one_at_a_time();
    let py = python();
    let prefix = format!("ehas-test/no-plant-{}", std::process::id());
    let out = Command::new(&py)
        .args([
            "tools/py_client.py",
            "--prefix",
            &prefix,
            "--timeout-s",
            "0.3",
        ])
        .args([
            "--iox-config",
            "hil-config/iceoryx2.toml",
            "--actuator",
            "vsv",
        ])
        .output()
        .expect("run py_client");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains(&format!("no plant serves {prefix}/description")),
        "{stderr}"
    );
    assert!(!stderr.contains("Traceback"), "{stderr}");
}
