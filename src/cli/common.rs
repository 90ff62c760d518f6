//! What several subcommands share: configuration loading with `--set`, the checks on output
//! files (never over the input, never over an existing file unless `--force`), durations.

use std::fs::File;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Args;

use ehas_hil::config::HilConfig;

/// Exit code: success (for `validate`/`soak`: every threshold met; for `replay
/// --resimulate`: identical, or a what-if).
pub const EXIT_OK: i32 = 0;
/// Exit code: the command ran but its result is a failure (a threshold exceeded, a
/// re-simulation DIFFERENT, a damaged recording, records dropped, the model invalid, the
/// plant refusing a fault schedule).
pub const EXIT_FAILED: i32 = 1;
/// Exit code: an error (bad arguments or configuration, I/O); `main` prints it.
pub const EXIT_ERROR: i32 = 2;

// Options shared by every command that loads a configuration.
#[derive(Args, Debug, Clone)]
pub struct ConfigArgs {
    /// Parameter set (a plant of one actuator) or rig (several named actuators), TOML.
    #[arg(long, short = 'c', default_value = "hil-config/gt-fuel.toml")]
    pub config: PathBuf,
    /// Override a configuration key, e.g. `--set valve.zeta=0.5` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// Loads the configuration file and applies the `--set` overrides.
pub fn load(cfg: &ConfigArgs) -> Result<HilConfig> {
    Ok(HilConfig::load(&cfg.config, &cfg.sets)?)
}

/// The configuration options of `simulate` and `validate`: the parameter set defaults to the
/// one the scenario names (`parameter_set`); an explicit `-c` wins.
#[derive(Args, Debug, Clone)]
pub struct ScenarioConfigArgs {
    /// Parameter set or rig (TOML). Default: the scenario's `parameter_set`, else
    /// hil-config/gt-fuel.toml. An explicit -c wins over the scenario's set.
    #[arg(long, short = 'c')]
    pub config: Option<PathBuf>,
    /// Override a configuration key, e.g. `--set valve.zeta=0.5` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// Loads the parameter set for a scenario (`-c` if given, else the scenario's own) and says
/// on stdout which one and why.
pub fn load_for_scenario(cfg: &ScenarioConfigArgs, scenario: &Path) -> Result<HilConfig> {
    let (c, chosen) =
        ehas_hil::scenario::load_parameter_set(scenario, cfg.config.as_deref(), &cfg.sets)?;
    println!("{}", chosen.describe());
    Ok(c)
}

/// Whether `a` and `b` name the same file (same device and inode, links followed).
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Refuses an output file that is the input, or that exists already (unless `force`). A
/// character device (`/dev/stdout`, `/dev/null`) is always accepted.
pub fn check_output(out: &Path, input: &Path, force: bool) -> Result<()> {
    if same_file(out, input) {
        bail!(
            "{}: that is the input recording {}; it is never overwritten",
            out.display(),
            input.display()
        );
    }
    match std::fs::metadata(out) {
        Ok(m) if m.file_type().is_char_device() => Ok(()),
        Ok(_) if !force => bail!(
            "{}: exists already (not overwritten; remove it, choose another name or pass --force)",
            out.display()
        ),
        _ => Ok(()),
    }
}

/// Opens an output file after [`check_output`]: created new, or truncated with `force`.
pub fn create_output(out: &Path, input: &Path, force: bool) -> Result<File> {
    check_output(out, input, force)?;
    let is_device = std::fs::metadata(out)
        .map(|m| m.file_type().is_char_device())
        .unwrap_or(false);
    let mut o = std::fs::OpenOptions::new();
    o.write(true);
    if is_device {
        // as it is
    } else if force {
        o.create(true).truncate(true);
    } else {
        o.create_new(true);
    }
    o.open(out)
        .with_context(|| format!("creating {}", out.display()))
}

/// The longest duration any command accepts (30 days).
const MAX_DURATION: Duration = Duration::from_secs(30 * 86_400);

/// Parses a command-line duration: a bare number of seconds (`90`, `2.5`), as always, or a
/// humantime duration (`250ms`, `30s`, `10m`, `1h30m`, `1.5h`, `2h 5m`). It must be > 0 and at
/// most 30 days; an error names the value.
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let t = s.trim();
    let d = match t.parse::<f64>() {
        // a bare number: seconds (what was accepted before units were)
        Ok(v) if v.is_finite() && v > 0.0 && v <= MAX_DURATION.as_secs_f64() => {
            Duration::from_secs_f64(v)
        }
        Ok(_) => return Err(format!("{s:?}: a duration must be > 0 and at most 30 days")),
        Err(_) => humantime::parse_duration(t).map_err(|e| {
            format!("{s:?} is not a duration: {e} (examples: 90, 250ms, 30s, 10m, 1h30m)")
        })?,
    };
    if d.is_zero() || d > MAX_DURATION {
        return Err(format!("{s:?}: a duration must be > 0 and at most 30 days"));
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::parse_duration;
    use std::time::Duration;

    #[test]
    fn durations_in_seconds_and_with_units() {
        let ok = |s: &str| parse_duration(s).unwrap_or_else(|e| panic!("{s}: {e}"));
        // what was accepted before stays accepted
        assert_eq!(ok("90"), Duration::from_secs(90));
        assert_eq!(ok(" 2.5 "), Duration::from_millis(2500));
        assert_eq!(ok("500ms"), Duration::from_millis(500));
        assert_eq!(ok("30s"), Duration::from_secs(30));
        assert_eq!(ok("0.5s"), Duration::from_millis(500));
        assert_eq!(ok("10m"), Duration::from_secs(600));
        assert_eq!(ok("2h"), Duration::from_secs(7200));
        // combined units (humantime)
        assert_eq!(ok("1h30m"), Duration::from_secs(5400));
        assert_eq!(ok("1h 30m"), Duration::from_secs(5400));
        assert_eq!(ok("250ms"), Duration::from_millis(250));
        assert_eq!(ok("1m30s"), Duration::from_secs(90));
        assert_eq!(ok("30d"), Duration::from_secs(30 * 86_400));
    }

    #[test]
    fn bad_durations_name_the_value() {
        for bad in [
            "",
            "ten",
            "5 parsecs",
            "1h30",
            "-3",
            "0",
            "0s",
            "31d",
            "NaN",
            "inf",
        ] {
            let e = parse_duration(bad).expect_err(bad);
            assert!(e.contains(&format!("{bad:?}")), "{bad}: {e}");
        }
    }
}
