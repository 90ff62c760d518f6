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
    /// Parameter set (TOML).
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
    /// Parameter set (TOML). Default: the scenario's `parameter_set`, else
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

/// Parses `500ms`, `30s`, `10m`, `2h` or a bare number of seconds.
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let (num, mult) = if let Some(n) = s.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = s.strip_suffix('s') {
        (n, 1.0)
    } else if let Some(n) = s.strip_suffix('m') {
        (n, 60.0)
    } else if let Some(n) = s.strip_suffix('h') {
        (n, 3600.0)
    } else {
        (s, 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a duration (examples: 500ms, 30s, 10m, 1h)"))?;
    if !v.is_finite() || v <= 0.0 || v * mult > 30.0 * 86400.0 {
        return Err(format!("{s:?}: a duration must be > 0 and at most 30 days"));
    }
    Ok(Duration::from_secs_f64(v * mult))
}
