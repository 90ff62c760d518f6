//! The soak's two child processes: spawned with their logs, kept in a [`Guard`] that kills
//! an orphan, and stopped in order: the plant first, then the controller (the other order
//! would leave the plant a silence at the end of its run, which its watchdog takes for a
//! stalled controller).

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use super::report::recording_trouble;
use super::{read_report, SoakError, SoakOptions};
use crate::ipc::client::FeedbackWait;
use crate::server::RunReport;

/// A child process that is killed and reaped when the guard drops, so that a soak that
/// fails half-way leaves no plant or controller running.
pub(super) struct Guard(pub(super) Option<Child>);
impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// How much longer than the soak the controller may run on its own, should the soak fail to
/// stop it (the soak normally stops it right after the plant).
const CONTROLLER_GRACE: Duration = Duration::from_secs(60);

/// Sends SIGTERM to `child` and waits (up to 30 s) for it to exit.
fn stop_child(child: &mut Child, what: &str) -> Result<std::process::ExitStatus, SoakError> {
    // SAFETY: kill(2) on our own child, which has not been reaped yet.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let t = Instant::now();
    loop {
        if let Some(st) = child
            .try_wait()
            .map_err(|e| SoakError::Process(format!("{what}: {e}")))?
        {
            return Ok(st);
        }
        if t.elapsed() > Duration::from_secs(30) {
            return Err(SoakError::Process(format!(
                "the {what} did not stop within 30 s of SIGTERM"
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn log_file(path: &Path) -> Result<std::fs::File, SoakError> {
    std::fs::File::create(path).map_err(|e| SoakError::Report {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Starts the plant (`ehas-hil run`), its output in `<out>/plant*`.
pub(super) fn spawn_plant(
    opts: &SoakOptions,
    exe: &Path,
    sets: &[String],
) -> Result<Guard, SoakError> {
    let mut plant = Command::new(exe);
    plant
        .arg("run")
        .arg("--config")
        .arg(&opts.config)
        .args(sets)
        .arg("--model")
        .arg(opts.mode.as_str())
        .arg("--out")
        .arg(opts.out.join("plant"))
        .args(&opts.plant_args)
        .stdin(Stdio::null())
        .stdout(log_file(&opts.out.join("plant.log"))?)
        .stderr(log_file(&opts.out.join("plant.err"))?);
    Ok(Guard(Some(plant.spawn().map_err(|e| {
        SoakError::Process(format!("starting the plant: {e}"))
    })?)))
}

/// Starts the example controller on the repeating scenario, its output in `<out>/controller*`.
pub(super) fn spawn_controller(
    opts: &SoakOptions,
    exe: &Path,
    sets: &[String],
) -> Result<Guard, SoakError> {
    let mut ctl = Command::new(exe);
    ctl.arg("controller")
        .arg("--config")
        .arg(&opts.config)
        .args(sets)
        .arg("--scenario")
        .arg(&opts.scenario)
        .args(
            opts.actuator_scenarios
                .iter()
                .flat_map(|a| ["--actuator-scenario", a.as_str()]),
        )
        .arg("--repeat")
        // a safety net only: the soak stops the controller itself, after the plant (see below)
        .arg("--duration-s")
        .arg(format!(
            "{}",
            opts.duration.as_secs_f64() + CONTROLLER_GRACE.as_secs_f64()
        ))
        .arg("--out")
        .arg(opts.out.join("controller"))
        .args(wait_args(opts.controller_wait));
    if opts.trace {
        ctl.arg("--trace")
            .arg(opts.out.join("controller/trace.csv"));
        let _ = std::fs::create_dir_all(opts.out.join("controller"));
    }
    ctl.stdin(Stdio::null())
        .stdout(log_file(&opts.out.join("controller.log"))?)
        .stderr(log_file(&opts.out.join("controller.err"))?);
    Ok(Guard(Some(ctl.spawn().map_err(|e| {
        SoakError::Process(format!("starting the controller: {e}"))
    })?)))
}

/// The controller's arguments for `wait`: `--wait event`, or `--wait poll --poll-interval-us N`.
fn wait_args(wait: FeedbackWait) -> Vec<String> {
    let mut v = vec!["--wait".to_string(), wait.name().to_string()];
    if let FeedbackWait::Poll { interval } = wait {
        v.extend([
            "--poll-interval-us".to_string(),
            interval.as_micros().to_string(),
        ]);
    }
    v
}

/// Stops the plant (its final report written), then the controller (which writes its report
/// on SIGTERM), unless it ended already with `ctl_ended_early`; `out` is the soak's folder.
pub(super) fn stop_both(
    out: &Path,
    plant: &mut Guard,
    ctl: &mut Guard,
    ctl_ended_early: Option<std::process::ExitStatus>,
) -> Result<(), SoakError> {
    // stop the plant the way an operator would, and let it write its final report
    if let Some(p) = plant.0.as_mut() {
        let st = stop_child(p, "plant")?;
        plant.0 = None;
        // exit 1 with a report whose recording failed or dropped records: the checks below
        // report it (the soak fails on a failed recording)
        let recording_trouble = st.code() == Some(1)
            && read_report::<RunReport>(&out.join("plant/summary.json"))
                .map(|p| recording_trouble(p.recording.as_ref()))
                .unwrap_or(false);
        if !st.success() && !recording_trouble {
            return Err(SoakError::Process(format!("the plant exited with {st}")));
        }
    }
    // then the controller, which writes its report on SIGTERM
    let ctl_status = match (ctl_ended_early, ctl.0.as_mut()) {
        (Some(st), _) => st,
        (None, Some(c)) => stop_child(c, "controller")?,
        (None, None) => {
            return Err(SoakError::Process(
                "the controller disappeared before it was stopped".into(),
            ))
        }
    };
    ctl.0 = None;
    if !ctl_status.success() {
        let err = std::fs::read_to_string(out.join("controller.err")).unwrap_or_default();
        return Err(SoakError::Process(format!(
            "the controller exited with {ctl_status}: {}",
            err.lines().last().unwrap_or("")
        )));
    }
    Ok(())
}
