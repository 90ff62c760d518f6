//! Helpers for the integration tests that run the plant as a separate process.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::{IoxController, StatusWatcher};
use ehas_hil::wire::v1::Feedback;

/// The plant binary.
pub const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");
/// The example controller binary.
pub const CONTROLLER: &str = env!("CARGO_BIN_EXE_ehas-hil-controller");

/// A unique service prefix and scratch directory for one test.
pub struct TestRig {
    pub name: String,
    pub prefix: String,
    pub dir: PathBuf,
}

impl TestRig {
    pub fn new(name: &str) -> TestRig {
        let prefix = format!("test/{name}-{}", std::process::id());
        // under the system temp dir, not target/tmp: socket paths are built under it
        // (sd_notify's, an iceoryx2 root of its own) and must stay under 108 bytes however
        // deep the checkout is; the rig removes it when it is dropped
        let dir = std::env::temp_dir().join(format!("ehas-hil-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        TestRig {
            name: name.into(),
            prefix,
            dir,
        }
    }

    /// The `--set` arguments every process of this rig gets.
    pub fn sets(&self) -> Vec<String> {
        vec![format!("ipc.service_prefix=\"{}\"", self.prefix)]
    }

    pub fn config(&self, extra: &[&str]) -> HilConfig {
        self.try_config(extra).expect("config")
    }

    /// [`TestRig::config`], with its error.
    pub fn try_config(&self, extra: &[&str]) -> Result<HilConfig, ehas_hil::config::ConfigError> {
        let mut sets = self.sets();
        sets.extend(extra.iter().map(|s| s.to_string()));
        HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &sets)
    }

    fn set_args(&self, extra: &[&str]) -> Vec<String> {
        let mut v = Vec::new();
        for s in self
            .sets()
            .iter()
            .map(String::as_str)
            .chain(extra.iter().copied())
        {
            v.push("--set".to_string());
            v.push(s.to_string());
        }
        v
    }

    /// Starts the plant (`run`) with extra `--set`s and arguments; output goes to files.
    pub fn spawn_plant(&self, tag: &str, extra_sets: &[&str], args: &[&str]) -> Proc {
        let out = self.dir.join(tag);
        let mut cmd = Command::new(PLANT);
        cmd.arg("run")
            .args(self.set_args(extra_sets))
            .arg("--out")
            .arg(&out)
            .args(args);
        Proc::spawn(cmd, &self.dir, tag)
    }

    /// Starts any other command of the plant binary (`scope`, ...) with this rig's prefix
    /// given as `--prefix`; output goes to files.
    pub fn spawn_plant_cmd(&self, tag: &str, sub: &str, args: &[&str]) -> Proc {
        let mut cmd = Command::new(PLANT);
        cmd.arg(sub).arg("--prefix").arg(&self.prefix).args(args);
        Proc::spawn(cmd, &self.dir, tag)
    }

    /// Starts the example controller.
    pub fn spawn_controller(&self, tag: &str, args: &[&str]) -> Proc {
        let mut cmd = Command::new(CONTROLLER);
        cmd.args(self.set_args(&[]))
            .arg("--node-name")
            .arg(format!("ctl-{tag}"))
            .arg("--out")
            .arg(self.dir.join(tag))
            .args(args);
        Proc::spawn(cmd, &self.dir, tag)
    }

    /// A controller-side connection from the test itself (to watch feedback, send commands).
    pub fn connect(&self, who: &str) -> IoxController {
        IoxController::connect(&self.config(&[]), who, Duration::from_secs(20))
            .expect("connect to plant")
    }
}

impl Drop for TestRig {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
        // its plants are gone (a test's processes are dropped before its rig), killed ones
        // too, whose lock files would otherwise stay in iceoryx2's folder, one per prefix
        if let Some(iox) = self
            .try_config(&[])
            .ok()
            .and_then(|c| ehas_hil::ipc::iox::iceoryx2_config(&c).ok())
        {
            let root = PathBuf::from(iox.global.root_path().to_string());
            let _ =
                std::fs::remove_file(ehas_hil::ipc::iox::PlantLock::path_of(&root, &self.prefix));
        }
    }
}

/// A child process that is killed when dropped.
pub struct Proc {
    pub child: Option<Child>,
    pub stdout: PathBuf,
    pub stderr: PathBuf,
}

impl Proc {
    fn spawn(mut cmd: Command, dir: &Path, tag: &str) -> Proc {
        let stdout = dir.join(format!("{tag}.stdout"));
        let stderr = dir.join(format!("{tag}.stderr"));
        cmd.stdin(Stdio::null())
            .stdout(std::fs::File::create(&stdout).expect("stdout file"))
            .stderr(std::fs::File::create(&stderr).expect("stderr file"));
        let child = cmd.spawn().expect("spawn");
        Proc {
            child: Some(child),
            stdout,
            stderr,
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().map(|c| c.id() as i32).unwrap_or(0)
    }

    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe {
            libc::kill(self.pid(), sig);
        }
    }

    /// Waits for exit (bounded); returns the exit status code, or None on a signal death.
    pub fn wait(&mut self, timeout: Duration) -> Option<i32> {
        let start = Instant::now();
        let child = self.child.as_mut().expect("child");
        loop {
            if let Some(st) = child.try_wait().expect("try_wait") {
                self.child = None;
                return st.code();
            }
            if start.elapsed() > timeout {
                panic!(
                    "process did not exit within {timeout:?}; stderr:\n{}",
                    self.stderr_text()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn stdout_text(&self) -> String {
        std::fs::read_to_string(&self.stdout).unwrap_or_default()
    }

    pub fn stderr_text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Reads the plant's status every 20 ms until a sample satisfies `pred` or `timeout` passes;
/// returns that sample.
pub fn status_until(
    w: &StatusWatcher,
    timeout: Duration,
    pred: impl Fn(&ehas_hil::wire::Status) -> bool,
) -> Option<ehas_hil::wire::Status> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Ok(Some(s)) = w.newest() {
            if pred(&s) {
                return Some(s);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// Reads feedback until `pred` holds or `timeout` passes; returns the matching sample, as
/// ABI 1's fields of the first actuator (the one-actuator tests' view).
pub fn wait_for(
    ctl: &IoxController,
    timeout: Duration,
    mut pred: impl FnMut(&Feedback) -> bool,
) -> Option<Feedback> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Ok(Some(frame)) = ctl.wait_feedback(Duration::from_millis(100)) {
            let fb = Feedback::from_frame(&frame.header, &frame.entries[0]);
            if pred(&fb) {
                return Some(fb);
            }
        }
    }
    None
}

/// A one-actuator client in ABI 1's terms over the ABI 2 connection: v1 commands go out as
/// one-entry samples, the first actuator's feedback comes back as the v1 feedback.
pub trait V1Client {
    /// Sends a v1 command.
    fn send1(&self, c: &ehas_hil::wire::v1::Command) -> Result<(), ehas_hil::ipc::IpcError>;
    /// [`IoxController::wait_feedback`], seen as the v1 feedback.
    fn wait1(&self, timeout: Duration) -> Result<Option<Feedback>, ehas_hil::ipc::IpcError>;
}

impl V1Client for IoxController {
    fn send1(&self, c: &ehas_hil::wire::v1::Command) -> Result<(), ehas_hil::ipc::IpcError> {
        self.send(&c.to_frame())
    }
    fn wait1(&self, timeout: Duration) -> Result<Option<Feedback>, ehas_hil::ipc::IpcError> {
        Ok(self
            .wait_feedback(timeout)?
            .map(|f| Feedback::from_frame(&f.header, &f.entries[0])))
    }
}

/// The interpreter of the virtualenv `name` under the tests' target directory, made on first
/// use with `requirements` (a file under tools/) installed from PyPI; afterwards the Python
/// statement `imports` must run in it. One copy for every test that drives a real Python
/// client or tool (python_client.rs, mcap_export.rs, scope.rs).
pub fn python_venv(name: &str, requirements: &str, imports: &str) -> PathBuf {
    let venv = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let py = venv.join("bin/python3");
    let ok = |py: &PathBuf| {
        Command::new(py)
            .args(["-c", imports])
            .status()
            .map(|s| s.success())
            .unwrap_or(false)
    };
    if ok(&py) {
        return py;
    }
    let st = Command::new("python3")
        .args(["-m", "venv"])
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
        ])
        .args(["-r", requirements])
        .output()
        .expect("pip");
    assert!(
        out.status.success(),
        "pip install -r {requirements} failed (PyPI reachable?):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(ok(&py), "`{imports}` fails in {}", venv.display());
    py
}

/// The `--set` overrides that take this machine's timing out of a soak's verdict (overruns,
/// late wake-ups, wake-up and round-trip p99, tracking): the soak tests check the plumbing,
/// not the host.
pub const LOOSE_SOAK_LIMITS: [&str; 5] = [
    "soak.max_compute_overruns=1000000",
    "soak.max_late_wakeup_pct=100",
    "soak.max_wakeup_p99_us=1e9",
    "soak.max_round_trip_p99_us=1e9",
    "soak.max_tracking_rms_mm=1000",
];

/// Adds [`LOOSE_SOAK_LIMITS`] to a soak command.
pub fn loosen_soak(cmd: &mut Command) -> &mut Command {
    for l in LOOSE_SOAK_LIMITS {
        cmd.args(["--set", l]);
    }
    cmd
}

/// Runs a soak command to its end, asserts that it exits 0 (its output in the message, `tag`
/// first), and returns its stdout and stderr as one text and `soak.json` of `out_dir`.
pub fn soak_passes(tag: &str, cmd: &mut Command, out_dir: &Path) -> (String, serde_json::Value) {
    let out = cmd.output().expect("soak runs");
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.status.code(), Some(0), "{tag}: {text}");
    let json = std::fs::read_to_string(out_dir.join("soak.json")).expect("soak.json");
    let r: serde_json::Value = serde_json::from_str(&json).expect("soak.json is JSON");
    (text, r)
}

/// The C compiler of the tests that build C (`$CC`, else `cc`), or None when there is none.
pub fn c_compiler() -> Option<PathBuf> {
    let cc = PathBuf::from(std::env::var_os("CC").unwrap_or_else(|| "cc".into()));
    Command::new(&cc)
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|_| cc)
}

/// Compiles the C file `src` into `exe` with `cc` and `flags`, and fails the test with the
/// compiler's messages if it does not compile.
pub fn compile_c(cc: &Path, flags: &[&str], src: &Path, exe: &Path) {
    let out = Command::new(cc)
        .args(flags)
        .arg("-o")
        .arg(exe)
        .arg(src)
        .output()
        .expect("the C compiler runs");
    assert!(
        out.status.success(),
        "{} does not compile: {}",
        src.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}
