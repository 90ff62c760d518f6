//! Input profiles: constant, step, steps, ramp, sine, chirp and CSV table.

use std::path::Path;

use crate::config::{ConfigError, Reader};
use crate::table::interp;

/// A scalar signal of time.
#[derive(Debug, Clone, PartialEq)]
pub enum Profile {
    /// The same value at every instant.
    Constant(f64),
    /// `initial` before `at_s`, `final_value` from then on.
    Step {
        /// Value before the step.
        initial: f64,
        /// Value from the step on.
        final_value: f64,
        /// Time of the step, s.
        at_s: f64,
    },
    /// `initial`, then `values[i]` from `at_s[i]` on (a step sequence).
    Steps {
        /// Value before the first step.
        initial: f64,
        /// Times of the steps, s, strictly increasing.
        at_s: Vec<f64>,
        /// Value after each step.
        values: Vec<f64>,
    },
    /// `initial` until `start_s`, linear to `final_value` at `end_s`, held after.
    Ramp {
        /// Value before the ramp.
        initial: f64,
        /// Value after the ramp.
        final_value: f64,
        /// Start of the ramp, s.
        start_s: f64,
        /// End of the ramp, s.
        end_s: f64,
    },
    /// `offset + amplitude sin(2 pi f (t - start_s) + phase)` from `start_s`, `offset` before.
    Sine {
        /// Mean value.
        offset: f64,
        /// Amplitude.
        amplitude: f64,
        /// Frequency, Hz.
        freq_hz: f64,
        /// Phase at `start_s`, degrees.
        phase_deg: f64,
        /// Start time, s.
        start_s: f64,
    },
    /// Linear chirp from `f0_hz` at `start_s` to `f1_hz` at `end_s`; `offset` outside.
    Chirp {
        /// Mean value.
        offset: f64,
        /// Amplitude.
        amplitude: f64,
        /// Start frequency, Hz.
        f0_hz: f64,
        /// End frequency, Hz.
        f1_hz: f64,
        /// Start time, s.
        start_s: f64,
        /// End time, s.
        end_s: f64,
    },
    /// Piecewise-linear table (from a CSV file), held at the ends.
    Table {
        /// Times, s, strictly increasing.
        t_s: Vec<f64>,
        /// Values.
        values: Vec<f64>,
    },
}

impl Profile {
    /// The value at time `t_s`.
    pub fn value_at(&self, t_s: f64) -> f64 {
        use std::f64::consts::PI;
        match self {
            Profile::Constant(v) => *v,
            Profile::Step {
                initial,
                final_value,
                at_s,
            } => {
                if t_s >= *at_s {
                    *final_value
                } else {
                    *initial
                }
            }
            Profile::Steps {
                initial,
                at_s,
                values,
            } => {
                let mut v = *initial;
                for (t, x) in at_s.iter().zip(values) {
                    if t_s >= *t {
                        v = *x;
                    }
                }
                v
            }
            Profile::Ramp {
                initial,
                final_value,
                start_s,
                end_s,
            } => {
                if t_s <= *start_s {
                    *initial
                } else if t_s >= *end_s {
                    *final_value
                } else {
                    initial + (final_value - initial) * (t_s - start_s) / (end_s - start_s)
                }
            }
            Profile::Sine {
                offset,
                amplitude,
                freq_hz,
                phase_deg,
                start_s,
            } => {
                if t_s < *start_s {
                    *offset
                } else {
                    offset
                        + amplitude
                            * (2.0 * PI * freq_hz * (t_s - start_s) + phase_deg.to_radians()).sin()
                }
            }
            Profile::Chirp {
                offset,
                amplitude,
                f0_hz,
                f1_hz,
                start_s,
                end_s,
            } => {
                if t_s < *start_s || t_s > *end_s {
                    *offset
                } else {
                    let tau = t_s - start_s;
                    let k = (f1_hz - f0_hz) / (end_s - start_s);
                    offset + amplitude * (2.0 * PI * (f0_hz * tau + 0.5 * k * tau * tau)).sin()
                }
            }
            Profile::Table { t_s: ts, values } => interp(ts, values, t_s),
        }
    }

    /// Reads a profile from `key` of `r`: a bare number (constant) or an inline table with a
    /// `kind`. `base_dir` resolves the CSV file of a table profile.
    pub fn read(
        r: &mut Reader<'_>,
        key: &str,
        base_dir: &Path,
    ) -> Result<Option<Profile>, ConfigError> {
        let Some(raw) = r.raw(key) else {
            return Ok(None);
        };
        let toml::Value::Table(t) = raw else {
            return Self::bare(r, key, raw).map(Some);
        };
        let mut p = r.sub_reader(key, t);
        let profile = match p.choice("kind", PROFILE_KINDS)? {
            "constant" => Profile::Constant(p.f64("value")?),
            "step" => Profile::Step {
                initial: p.f64("initial")?,
                final_value: p.f64("final")?,
                at_s: p.non_negative("at_s")?,
            },
            "steps" => Self::read_steps(&mut p)?,
            "ramp" => Self::read_ramp(&mut p)?,
            "sine" => Profile::Sine {
                offset: p.f64("offset")?,
                amplitude: p.f64("amplitude")?,
                freq_hz: p.positive("freq_hz")?,
                phase_deg: p.opt_f64("phase_deg")?.unwrap_or(0.0),
                start_s: p.opt_f64("start_s")?.unwrap_or(0.0),
            },
            "chirp" => Self::read_chirp(&mut p)?,
            // "table", the last of PROFILE_KINDS
            _ => Self::read_table(&mut p, base_dir)?,
        };
        p.finish()?;
        Ok(Some(profile))
    }

    /// A profile written as a bare value: a finite number is a constant, anything else (but a
    /// table) an error.
    fn bare(r: &Reader<'_>, key: &str, raw: &toml::Value) -> Result<Profile, ConfigError> {
        let x = match raw {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => {
                let rule = format!(
                    "a profile is a number or a table with kind = {}",
                    PROFILE_KINDS.join("|")
                );
                return Err(r.invalid(key, other, rule));
            }
        };
        if !x.is_finite() {
            return Err(r.invalid(key, x, "must be a finite number (no nan or inf)"));
        }
        Ok(Profile::Constant(x))
    }

    /// `kind = "steps"`: `initial`, then one of `values` from each of `at_s` (strictly
    /// increasing) on.
    fn read_steps(p: &mut Reader<'_>) -> Result<Profile, ConfigError> {
        let initial = p.f64("initial")?;
        let at_s = p.f64_array("at_s")?;
        let values = p.f64_array("values")?;
        if at_s.len() != values.len() {
            return Err(p.invalid(
                "values",
                format!("{} values", values.len()),
                format!("needs one value per at_s entry ({})", at_s.len()),
            ));
        }
        if at_s.windows(2).any(|w| w[1] <= w[0]) {
            return Err(p.invalid("at_s", format!("{at_s:?}"), "must be strictly increasing"));
        }
        Ok(Profile::Steps {
            initial,
            at_s,
            values,
        })
    }

    /// `kind = "ramp"`: `initial` to `final` over `start_s` to `end_s`.
    fn read_ramp(p: &mut Reader<'_>) -> Result<Profile, ConfigError> {
        let initial = p.f64("initial")?;
        let final_value = p.f64("final")?;
        let (start_s, end_s) = Self::read_span(p)?;
        Ok(Profile::Ramp {
            initial,
            final_value,
            start_s,
            end_s,
        })
    }

    /// `kind = "chirp"`: `f0_hz` to `f1_hz` (both > 0) over `start_s` to `end_s`.
    fn read_chirp(p: &mut Reader<'_>) -> Result<Profile, ConfigError> {
        let offset = p.f64("offset")?;
        let amplitude = p.f64("amplitude")?;
        let f0_hz = p.positive("f0_hz")?;
        let f1_hz = p.positive("f1_hz")?;
        let (start_s, end_s) = Self::read_span(p)?;
        Ok(Profile::Chirp {
            offset,
            amplitude,
            f0_hz,
            f1_hz,
            start_s,
            end_s,
        })
    }

    /// `start_s` (>= 0) and `end_s` (> `start_s`): the span of a ramp or a chirp.
    fn read_span(p: &mut Reader<'_>) -> Result<(f64, f64), ConfigError> {
        let start_s = p.non_negative("start_s")?;
        let end_s = p.f64("end_s")?;
        if end_s <= start_s {
            return Err(p.invalid("end_s", end_s, format!("must be > start_s ({start_s})")));
        }
        Ok((start_s, end_s))
    }

    /// `kind = "table"`: `column` of the CSV `file` (relative to `base_dir`) against its
    /// `t_s`.
    fn read_table(p: &mut Reader<'_>, base_dir: &Path) -> Result<Profile, ConfigError> {
        let file = p.str("file")?;
        let column = p.str("column")?;
        let path = base_dir.join(file);
        let (t_s, values) =
            read_csv_column(&path, column).map_err(|why| p.invalid("file", file, why))?;
        Ok(Profile::Table { t_s, values })
    }
}

/// The `kind`s of a profile table, in the order errors list them.
const PROFILE_KINDS: &[&str] = &[
    "constant", "step", "steps", "ramp", "sine", "chirp", "table",
];

/// Reads the `t_s` column and `column` of a CSV file with a header row, with the `csv` crate:
/// fields may be quoted (`"load, N"` is one header name), spaces around a field are trimmed,
/// blank lines and lines starting with `#` are skipped. Returns a one-line reason on failure.
pub fn read_csv_column(path: &Path, column: &str) -> Result<(Vec<f64>, Vec<f64>), String> {
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_path(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let header = rdr
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .clone();
    if header.is_empty() {
        return Err(format!("{} is empty", path.display()));
    }
    let ti = header
        .iter()
        .position(|h| h == "t_s")
        .ok_or_else(|| format!("{} has no t_s column", path.display()))?;
    let vi = header.iter().position(|h| h == column).ok_or_else(|| {
        format!(
            "{} has no column {column:?} (has {})",
            path.display(),
            header.iter().collect::<Vec<_>>().join(", ")
        )
    })?;
    let (mut ts, mut vs) = (Vec::new(), Vec::new());
    for (n, row) in rdr.records().enumerate() {
        let row = row.map_err(|e| format!("{} data row {}: {e}", path.display(), n + 1))?;
        let get = |i: usize| -> Result<f64, String> {
            let cell = row.get(i).unwrap_or("");
            cell.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{} data row {}: {cell:?} is not a finite number",
                        path.display(),
                        n + 1
                    )
                })
        };
        let t = get(ti)?;
        if let Some(last) = ts.last() {
            if t <= *last {
                return Err(format!(
                    "{} data row {}: t_s {t} is not after {last}",
                    path.display(),
                    n + 1
                ));
            }
        }
        ts.push(t);
        vs.push(get(vi)?);
    }
    if ts.is_empty() {
        return Err(format!("{} has no data rows", path.display()));
    }
    Ok((ts, vs))
}

#[cfg(test)]
mod tests {
    use super::{read_csv_column, Profile};

    /// A CSV file in a fresh temporary directory, removed with it when dropped.
    struct CsvFile {
        dir: std::path::PathBuf,
        path: std::path::PathBuf,
    }

    impl Drop for CsvFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }

    impl std::ops::Deref for CsvFile {
        type Target = std::path::Path;
        fn deref(&self) -> &std::path::Path {
            &self.path
        }
    }

    /// A CSV file of `text` named `name`.
    fn csv_file(name: &str, text: &str) -> CsvFile {
        let dir = std::env::temp_dir().join(format!("ehas-profile-{}-{name}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let path = dir.join(format!("{name}.csv"));
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        CsvFile { dir, path }
    }

    #[test]
    fn table_columns_are_read_as_csv_with_quotes_comments_and_blank_lines() {
        let p = csv_file(
            "quoted",
            "# a comment line\n\n\"t_s\",\"load, N\",\"say \"\"hi\"\"\"\n0.0, 1.5, 7\n\n0.5,\"2.5\",8\n# done\n1.0,-3,9\n",
        );
        // a quoted header name holding a comma is one column (splitting on ',' broke it)
        let (t, v) = read_csv_column(&p, "load, N").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(t, [0.0, 0.5, 1.0]);
        assert_eq!(v, [1.5, 2.5, -3.0]);
        // an escaped quote inside a quoted name
        let (_, w) = read_csv_column(&p, "say \"hi\"").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(w, [7.0, 8.0, 9.0]);
        let e = read_csv_column(&p, "load").expect_err("no such column");
        assert!(
            e.contains("has no column \"load\"") && e.contains("load, N"),
            "{e}"
        );
    }

    #[test]
    fn bad_tables_give_one_line_reasons() {
        let cases = [
            ("empty", "", "is empty"),
            ("comments", "# only\n\n", "is empty"),
            ("no-time", "x,y\n1,2\n", "has no t_s column"),
            ("no-rows", "t_s,y\n", "has no data rows"),
            (
                "nan",
                "t_s,y\n0,1\n1,NaN\n",
                "data row 2: \"NaN\" is not a finite number",
            ),
            (
                "short",
                "t_s,y\n0,1\n1\n",
                "data row 2: \"\" is not a finite number",
            ),
            (
                "back",
                "t_s,y\n0,1\n0,2\n",
                "data row 2: t_s 0 is not after 0",
            ),
        ];
        for (name, text, want) in cases {
            let p = csv_file(name, text);
            let e = read_csv_column(&p, "y").expect_err(name);
            assert!(e.contains(want) && !e.contains('\n'), "{name}: {e}");
        }
    }

    #[test]
    fn profile_values() {
        let s = Profile::Step {
            initial: 0.0,
            final_value: 5.0,
            at_s: 0.01,
        };
        assert_eq!(s.value_at(0.0099), 0.0);
        assert_eq!(s.value_at(0.01), 5.0);
        let r = Profile::Ramp {
            initial: 1.0,
            final_value: 3.0,
            start_s: 1.0,
            end_s: 2.0,
        };
        assert_eq!(r.value_at(1.5), 2.0);
        assert_eq!(r.value_at(5.0), 3.0);
        let st = Profile::Steps {
            initial: 0.0,
            at_s: vec![1.0, 2.0],
            values: vec![10.0, 20.0],
        };
        assert_eq!(
            (st.value_at(0.5), st.value_at(1.5), st.value_at(2.5)),
            (0.0, 10.0, 20.0)
        );
        let c = Profile::Chirp {
            offset: 1.0,
            amplitude: 2.0,
            f0_hz: 1.0,
            f1_hz: 10.0,
            start_s: 0.0,
            end_s: 1.0,
        };
        assert_eq!(c.value_at(0.0), 1.0);
        assert_eq!(c.value_at(2.0), 1.0);
        let sn = Profile::Sine {
            offset: 0.0,
            amplitude: 1.0,
            freq_hz: 1.0,
            phase_deg: 0.0,
            start_s: 0.0,
        };
        assert!((sn.value_at(0.25) - 1.0).abs() < 1e-12);
    }
}
