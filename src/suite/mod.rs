//! Validation suites: a system's specified scenarios, each figure checked against the spec's
//! value and tolerance (`ehas-hil validate --suite NAME`).
//!
//! A suite is a function that runs its scenarios and returns a [`SuiteReport`]: one [`Check`]
//! per figure (ours, the spec's value, how it is judged, where the spec's value comes from),
//! the plots it drew and free-form notes. [`SUITES`] lists them; adding a suite is a file in
//! this folder and one line there. [`table`] prints a report, and a suite passes when no
//! check fails ([`SuiteReport::passed`]); figures judged [`Judge::Report`] are shown beside the
//! spec's but not judged (where the spec or the paper leaves the inputs open).

pub mod ehsv;
pub mod gt_fuel;
pub mod moc;
mod moc_cycles;
pub mod onoff;
mod plot;
pub mod rudder;

use std::path::PathBuf;

use crate::config::ConfigError;

/// How a suite runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteOptions {
    /// Where plots and CSV files go (created if missing).
    pub out_dir: PathBuf,
    /// Shorter runs where a suite has them (the tests use this); the checks stay the same.
    pub quick: bool,
}

/// How a figure is judged.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Judge {
    /// Within `abs` of `spec` (same unit as the figure).
    Within {
        /// The spec's value.
        spec: f64,
        /// The allowed absolute difference.
        abs: f64,
    },
    /// Within `rel` (a fraction: 0.01 = 1 %) of `spec`.
    Relative {
        /// The spec's value.
        spec: f64,
        /// The allowed relative difference.
        rel: f64,
    },
    /// At most this value.
    AtMost(f64),
    /// At least this value.
    AtLeast(f64),
    /// A qualitative statement: holds or not (the figure is 1 or 0).
    Holds(bool),
    /// Reported beside the spec's value (if any), not judged.
    Report {
        /// The spec's or the paper's value, if it gives one.
        spec: Option<f64>,
    },
}

/// One figure of a scenario, judged against the spec.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Check {
    /// The scenario (e.g. `E3`, `open-step`).
    pub scenario: String,
    /// What is measured (e.g. `steady velocity`).
    pub quantity: String,
    /// Its unit as printed (e.g. `m/s`, `bar`, `-`).
    pub unit: String,
    /// Our figure.
    pub ours: f64,
    /// How it is judged.
    pub judge: Judge,
    /// Where the spec's value comes from (e.g. `spec 6 E3, derived`).
    pub source: String,
}

impl Check {
    /// A check with no source yet (see [`Check::source`]).
    pub fn new(scenario: &str, quantity: &str, unit: &str, ours: f64, judge: Judge) -> Self {
        Check {
            scenario: scenario.to_string(),
            quantity: quantity.to_string(),
            unit: unit.to_string(),
            ours,
            judge,
            source: String::new(),
        }
    }

    /// The same check with its source named.
    pub fn source(mut self, source: &str) -> Self {
        self.source = source.to_string();
        self
    }

    /// Pass (`Some(true)`), fail (`Some(false)`), or not judged (`None`, [`Judge::Report`]).
    /// A non-finite figure fails every judged check.
    pub fn passed(&self) -> Option<bool> {
        let x = self.ours;
        let ok = match self.judge {
            Judge::Within { spec, abs } => (x - spec).abs() <= abs,
            Judge::Relative { spec, rel } => (x - spec).abs() <= rel * spec.abs(),
            Judge::AtMost(limit) => x <= limit,
            Judge::AtLeast(limit) => x >= limit,
            Judge::Holds(h) => return Some(h),
            Judge::Report { .. } => return None,
        };
        Some(ok && x.is_finite())
    }

    /// The spec's value, if the judge has one.
    pub fn spec_value(&self) -> Option<f64> {
        match self.judge {
            Judge::Within { spec, .. } | Judge::Relative { spec, .. } => Some(spec),
            Judge::AtMost(v) | Judge::AtLeast(v) => Some(v),
            Judge::Holds(_) => None,
            Judge::Report { spec } => spec,
        }
    }

    /// The tolerance as printed (`+-0.001`, `+-1 %`, `<= 5`, `>= 2`, `holds`, `report`).
    pub fn tolerance_text(&self) -> String {
        match self.judge {
            Judge::Within { abs, .. } => format!("+-{}", short_number(abs)),
            Judge::Relative { rel, .. } => format!("+-{} %", short_number(rel * 100.0)),
            Judge::AtMost(v) => format!("<= {}", short_number(v)),
            Judge::AtLeast(v) => format!(">= {}", short_number(v)),
            Judge::Holds(_) => "holds".into(),
            Judge::Report { .. } => "report".into(),
        }
    }
}

/// A tolerance as a person writes it: rounded to 12 significant digits (so `0.3 * 100` prints
/// `30`, not `30.000000000000004`), and in exponent form when that is much shorter (`1e-12`, not
/// `0.000000000001`).
fn short_number(v: f64) -> String {
    let rounded: f64 = format!("{v:.11e}").parse().unwrap_or(v);
    let plain = format!("{rounded}");
    let exp = format!("{rounded:e}");
    if exp.len() + 3 < plain.len() {
        exp
    } else {
        plain
    }
}

/// What a suite found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SuiteReport {
    /// The suite's name (as in [`SUITES`]).
    pub suite: String,
    /// A one-line title.
    pub title: String,
    /// Every figure, in the order of the spec's scenarios.
    pub checks: Vec<Check>,
    /// The plots written.
    pub plots: Vec<PathBuf>,
    /// Remarks a reader needs beside the table (assumptions, what is not judged and why).
    pub notes: Vec<String>,
}

impl SuiteReport {
    /// An empty report of suite `suite`.
    pub fn new(suite: &str, title: &str) -> Self {
        SuiteReport {
            suite: suite.to_string(),
            title: title.to_string(),
            checks: Vec::new(),
            plots: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// The checks that failed.
    pub fn failures(&self) -> Vec<&Check> {
        self.checks
            .iter()
            .filter(|c| c.passed() == Some(false))
            .collect()
    }

    /// No check failed (and there is at least one judged check).
    pub fn passed(&self) -> bool {
        self.failures().is_empty() && self.checks.iter().any(|c| c.passed().is_some())
    }
}

/// Why a suite could not run to its end (a failed check is not an error: it is in the report).
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    /// A parameter set or scenario of the suite did not load.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A plot could not be written.
    #[error("plot: {0}")]
    Plot(String),
    /// A model went invalid or could not be built.
    #[error("model: {0}")]
    Model(String),
    /// The output folder could not be written.
    #[error("output: {0}")]
    Io(#[from] std::io::Error),
}

/// A suite in the registry.
#[derive(Debug, Clone, Copy)]
pub struct SuiteEntry {
    /// Its name on the command line.
    pub name: &'static str,
    /// A one-line description.
    pub title: &'static str,
    /// Runs it.
    pub run: fn(&SuiteOptions) -> Result<SuiteReport, SuiteError>,
}

/// Every suite, by name.
pub const SUITES: &[SuiteEntry] = &[
    SuiteEntry {
        name: "gt-fuel",
        title: "the gt-fuel EHAS (ehas-model.md section 7): open-step figures of both models",
        run: gt_fuel::run,
    },
    SuiteEntry {
        name: "ehsv",
        title: "the flapper-nozzle servovalve of seed 004: E1-E9 of its spec",
        run: ehsv::run,
    },
    SuiteEntry {
        name: "moc",
        title: "lines carrying pressure waves (seed 000): MOC analytic checks, M1-M7, convergence to the lumped reference",
        run: moc::run,
    },
    SuiteEntry {
        name: "rudder",
        title: "the hydro-mechanical rudder servo (seed 001, spec 001-rudder-servo.md section 7)",
        run: rudder::run,
    },
    SuiteEntry {
        name: "onoff",
        title: "the on/off solenoid valve actuator with in-plant PWM (seed 003): S1-S7 of its spec",
        run: onoff::run,
    },
];

/// The suite named `name`.
pub fn find(name: &str) -> Option<&'static SuiteEntry> {
    SUITES.iter().find(|s| s.name == name)
}

/// The names of every suite, comma-separated (for error messages).
pub fn names() -> String {
    SUITES.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
}

/// A figure printed with 5 significant digits (plain for moderate magnitudes).
fn fig(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if (-3..6).contains(&mag) {
        let decimals = (4 - mag).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.4e}")
    }
}

/// The report as a text table: scenario, quantity, ours, spec, tolerance, verdict, source;
/// then the plots, the notes and a summary line.
pub fn table(r: &SuiteReport) -> String {
    let mut rows: Vec<[String; 7]> = vec![[
        "scenario".into(),
        "quantity".into(),
        "ours".into(),
        "spec".into(),
        "tolerance".into(),
        "verdict".into(),
        "source".into(),
    ]];
    for c in &r.checks {
        let verdict = match c.passed() {
            Some(true) => "PASS",
            Some(false) => "FAIL",
            None => "report",
        };
        let unit = if c.unit.is_empty() || c.unit == "-" {
            String::new()
        } else {
            format!(" {}", c.unit)
        };
        rows.push([
            c.scenario.clone(),
            c.quantity.clone(),
            format!("{}{unit}", fig(c.ours)),
            c.spec_value()
                .map(|v| v.to_string())
                .unwrap_or_else(|| "-".into()),
            c.tolerance_text(),
            verdict.into(),
            c.source.clone(),
        ]);
    }
    let mut widths = [0usize; 7];
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut s = format!("suite {}: {}\n", r.suite, r.title);
    for row in &rows {
        let cells: Vec<String> = row
            .iter()
            .zip(widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect();
        s.push_str(cells.join("  ").trim_end());
        s.push('\n');
    }
    for p in &r.plots {
        s.push_str(&format!("plot: {}\n", p.display()));
    }
    for n in &r.notes {
        s.push_str(&format!("note: {n}\n"));
    }
    let judged = r.checks.iter().filter(|c| c.passed().is_some()).count();
    let failed = r.failures().len();
    s.push_str(&format!(
        "{}: {} of {judged} judged checks passed, {} reported\n",
        if r.passed() { "PASS" } else { "FAIL" },
        judged - failed,
        r.checks.len() - judged
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn judges_each_kind() {
        let c = |ours, judge| Check::new("s", "q", "-", ours, judge);
        assert_eq!(
            c(
                1.05,
                Judge::Within {
                    spec: 1.0,
                    abs: 0.1
                }
            )
            .passed(),
            Some(true)
        );
        assert_eq!(
            c(
                1.2,
                Judge::Within {
                    spec: 1.0,
                    abs: 0.1
                }
            )
            .passed(),
            Some(false)
        );
        assert_eq!(
            c(
                0.99,
                Judge::Relative {
                    spec: 1.0,
                    rel: 0.02
                }
            )
            .passed(),
            Some(true)
        );
        assert_eq!(
            c(
                -1.1,
                Judge::Relative {
                    spec: -1.0,
                    rel: 0.05
                }
            )
            .passed(),
            Some(false)
        );
        assert_eq!(c(3.0, Judge::AtMost(3.0)).passed(), Some(true));
        assert_eq!(c(2.0, Judge::AtLeast(3.0)).passed(), Some(false));
        assert_eq!(c(f64::NAN, Judge::AtMost(3.0)).passed(), Some(false));
        assert_eq!(c(0.0, Judge::Holds(true)).passed(), Some(true));
        assert_eq!(c(9.0, Judge::Report { spec: None }).passed(), None);
    }

    #[test]
    fn tolerances_print_short() {
        let c = |judge| Check::new("s", "q", "-", 0.0, judge).tolerance_text();
        assert_eq!(
            c(Judge::Within {
                spec: 0.0,
                abs: 1e-12
            }),
            "+-1e-12"
        );
        assert_eq!(
            c(Judge::Within {
                spec: 0.0,
                abs: 0.001
            }),
            "+-0.001"
        );
        assert_eq!(
            c(Judge::Relative {
                spec: 1.0,
                rel: 0.003
            }),
            "+-0.3 %"
        );
        assert_eq!(
            c(Judge::Relative {
                spec: 1.0,
                rel: 0.07
            }),
            "+-7 %"
        );
        assert_eq!(c(Judge::AtMost(2.5e-7)), "<= 2.5e-7");
        assert_eq!(c(Judge::AtLeast(150.0)), ">= 150");
    }

    #[test]
    fn a_report_with_a_failure_fails_and_says_so() {
        let mut r = SuiteReport::new("x", "test");
        r.checks
            .push(Check::new("A", "a", "m", 1.0, Judge::AtMost(2.0)).source("spec"));
        assert!(r.passed());
        r.checks
            .push(Check::new("B", "b", "m", 3.0, Judge::AtMost(2.0)));
        assert!(!r.passed());
        let t = table(&r);
        assert!(t.contains("FAIL: 1 of 2 judged checks passed"), "{t}");
        assert!(
            t.lines().any(|l| l.starts_with("B ") && l.contains("FAIL")),
            "{t}"
        );
        // only reported figures: nothing judged, not a pass
        let mut only = SuiteReport::new("y", "t");
        only.checks
            .push(Check::new("A", "a", "m", 1.0, Judge::Report { spec: None }));
        assert!(!only.passed());
    }

    #[test]
    fn suite_names_are_unique() {
        for (i, a) in SUITES.iter().enumerate() {
            assert!(
                SUITES[i + 1..].iter().all(|b| b.name != a.name),
                "{}",
                a.name
            );
        }
    }
}
