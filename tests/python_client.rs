//! A foreign client drives the ABI: Python with iceoryx2==0.10.0 from PyPI commands the plant
//! and reads its feedback. The test provisions a virtualenv under target/ from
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

fn python() -> PathBuf {
    let venv = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("py-venv");
    let py = venv.join("bin/python3");
    let ok = |py: &PathBuf| {
        Command::new(py)
            .args(["-c", "import iceoryx2, sys; sys.exit(0 if iceoryx2 else 1)"])
            .status()
            .map(|s| s.success())
            .unwrap_or(false)
    };
    if !ok(&py) {
        let st = Command::new("python3")
            .arg("-m")
            .arg("venv")
            .arg(&venv)
            .status()
            .expect("python3 -m venv");
        assert!(st.success(), "creating {}", venv.display());
        let out = Command::new(&py)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "-r",
                "tools/requirements.txt",
            ])
            .output()
            .expect("pip");
        assert!(
            out.status.success(),
            "pip install -r tools/requirements.txt failed (PyPI reachable?):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            ok(&py),
            "iceoryx2 still not importable in {}",
            venv.display()
        );
    }
    py
}

#[test]
fn python_client_commands_the_plant_and_reads_feedback() {
    let _serial = one_at_a_time();
    let py = python();
    let rig = TestRig::new("python");
    let _plant = rig.spawn_plant("plant", &[], &[]);
    let out = Command::new(&py)
        .args([
            "tools/py_client.py",
            "--prefix",
            &rig.prefix,
            "--iox-config",
            "hil-config/iceoryx2.toml",
        ])
        .args(["--current-ma", "3.0", "--ticks", "300"])
        .output()
        .expect("run py_client");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "py_client failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).expect("json summary");
    assert_eq!(r["feedback_received"], 300, "{r}");
    assert_eq!(r["echoes_ok"], true, "{r}");
    assert!(r["max_sequence_echoed"].as_u64().unwrap_or(0) >= 290, "{r}");
    assert_eq!(r["feedback_version"], 1);
    // 3 mA extends the piston (about 60 mm/s): it moved, from its initial 25 mm
    let (p0, p1) = (
        r["first_position_m"].as_f64().unwrap_or(0.0),
        r["last_position_m"].as_f64().unwrap_or(0.0),
    );
    assert!((p0 - 0.025).abs() < 0.001 && p1 > p0 + 0.005, "{r}");
    // the NaN command was rejected and counted, never applied
    let before = r["rejected_before"].as_u64().expect("rejected_before");
    assert_eq!(r["rejected_after"].as_u64(), Some(before + 1), "{r}");
    assert_eq!(r["rejected_flag_seen"], true, "{r}");
    assert_eq!(r["last_current_applied_ma"], 3.0);
}

/// The Python snippet of docs/abi.md ("A Python client") as written there: its code block,
/// run against a live plant with the rig's prefix, closes its P loop to 40 mm.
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
    let _plant = rig.spawn_plant("plant", &[], &[]);
    let out = Command::new(&py)
        .arg(&script)
        .arg(&rig.prefix)
        .env("PYTHONPATH", "tools")
        .output()
        .expect("run the snippet");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "the snippet failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // "tick N: position 39.95 mm, status 0x0, echoed sequence 499"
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
    assert!((field("position") - 40.0).abs() < 1.0, "{stdout}");
    assert!(field("echoed sequence") >= 400.0, "{stdout}");
}
