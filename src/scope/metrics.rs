//! `/metrics`: the scope's [`Snapshot`] in the Prometheus text exposition format (version
//! 0.0.4): `# HELP` and `# TYPE` before each family, counters named `*_total`, times in
//! seconds, label values escaped. The plant's counters come from its newest status sample
//! (so they step about once a second, when the plant publishes it); the per-actuator fault
//! mask and rejected-command count from the newest feedback sample.

use std::fmt::Write;

use super::link::Snapshot;
use crate::wire::Status;

/// The content type of the text format.
pub const CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

/// One metric family being written.
struct Family<'a> {
    out: &'a mut String,
}

impl Family<'_> {
    fn sample(&mut self, name: &str, labels: &[(&str, &str)], value: f64) {
        self.sample_text(name, labels, &format_value(value));
    }

    fn sample_text(&mut self, name: &str, labels: &[(&str, &str)], value: &str) {
        self.out.push_str(name);
        if !labels.is_empty() {
            self.out.push('{');
            for (i, (k, v)) in labels.iter().enumerate() {
                if i > 0 {
                    self.out.push(',');
                }
                let _ = write!(self.out, "{k}=\"{}\"", escape_label(v));
            }
            self.out.push('}');
        }
        let _ = writeln!(self.out, " {value}");
    }
}

fn family<'a>(out: &'a mut String, name: &str, kind: &str, help: &str) -> Family<'a> {
    let _ = writeln!(out, "# HELP {name} {help}");
    let _ = writeln!(out, "# TYPE {name} {kind}");
    Family { out }
}

/// A label value with `\`, `"` and newlines escaped.
pub fn escape_label(v: &str) -> String {
    v.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// Nanoseconds as an exact decimal number of seconds (`1500` -> `0.0000015`).
pub fn ns_as_seconds(ns: u64) -> String {
    let frac = format!("{:09}", ns % 1_000_000_000);
    let frac = frac.trim_end_matches('0');
    if frac.is_empty() {
        format!("{}", ns / 1_000_000_000)
    } else {
        format!("{}.{frac}", ns / 1_000_000_000)
    }
}

/// A sample value: integers without a fraction, the rest in Rust's shortest round-trip form.
fn format_value(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "+Inf" } else { "-Inf" }.into()
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

/// The counters of the status sample: (metric name, help, value).
fn status_counters(s: &Status) -> Vec<(&'static str, &'static str, u64)> {
    vec![
        (
            "ehas_hil_ticks_total",
            "Ticks executed by the plant.",
            s.ticks,
        ),
        (
            "ehas_hil_commands_applied_total",
            "Valid command samples applied.",
            s.commands_received,
        ),
        (
            "ehas_hil_commands_rejected_total",
            "Command samples rejected.",
            s.commands_rejected,
        ),
        (
            "ehas_hil_watchdog_trips_total",
            "Watchdog trips (no valid command within the timeout).",
            s.watchdog_trips,
        ),
        (
            "ehas_hil_records_dropped_total",
            "Telemetry records dropped.",
            s.records_dropped,
        ),
        (
            "ehas_hil_fault_changes_applied_total",
            "Fault schedule changes applied while running.",
            s.fault_changes_applied,
        ),
        (
            "ehas_hil_fault_changes_rejected_total",
            "Fault schedule changes rejected.",
            s.fault_changes_rejected,
        ),
    ]
}

/// Renders the text format.
pub fn render(s: &Snapshot) -> String {
    let mut out = String::new();
    family(
        &mut out,
        "ehas_hil_plant_up",
        "gauge",
        "1 while the scope receives the plant's feedback, 0 otherwise.",
    )
    .sample("ehas_hil_plant_up", &[], f64::from(u8::from(s.connected)));
    family(
        &mut out,
        "ehas_hil_scope_connections_total",
        "counter",
        "Connections the scope made to a plant (a restarted plant is one more).",
    )
    .sample(
        "ehas_hil_scope_connections_total",
        &[],
        s.connections as f64,
    );
    if let Some(st) = &s.status {
        status_metrics(&mut out, st);
    }
    if let Some(f) = &s.feedback {
        actuator_metrics(&mut out, s, f);
    }
    out
}

fn status_metrics(out: &mut String, st: &Status) {
    for (name, help, v) in status_counters(st) {
        family(out, name, "counter", help).sample(name, &[], v as f64);
    }
    let name = "ehas_hil_deadline_misses_total";
    let mut f = family(out, name, "counter", "Missed cycles by cause.");
    for (cause, v) in [
        ("late_wakeup", st.misses_late_wakeup),
        ("compute_overrun", st.misses_compute_overrun),
        ("late_response", st.misses_late_response),
    ] {
        f.sample(name, &[("cause", cause)], v as f64);
    }
    let name = "ehas_hil_latency_seconds";
    let mut f = family(
        out,
        name,
        "gauge",
        "The plant's timing histograms since start, by metric (wakeup lateness, compute \
         time, response time) and statistic (p99, max), as in its status sample.",
    );
    for (metric, p99, max) in [
        ("wakeup", st.wakeup_p99_ns, st.wakeup_max_ns),
        ("compute", st.compute_p99_ns, st.compute_max_ns),
        ("response", st.response_p99_ns, st.response_max_ns),
    ] {
        f.sample_text(
            name,
            &[("metric", metric), ("stat", "p99")],
            &ns_as_seconds(p99),
        );
        f.sample_text(
            name,
            &[("metric", metric), ("stat", "max")],
            &ns_as_seconds(max),
        );
    }
}

fn actuator_metrics(out: &mut String, s: &Snapshot, fb: &crate::wire::FeedbackFrame) {
    let names = s.actuator_names();
    let label = |i: usize| names.get(i).cloned().unwrap_or_else(|| i.to_string());
    let name = "ehas_hil_fault_mask";
    let mut f = family(
        out,
        name,
        "gauge",
        "Active fault bits of each actuator (FeedbackEntry.fault_mask).",
    );
    for (i, e) in fb.active().iter().enumerate() {
        f.sample(name, &[("actuator", &label(i))], e.fault_mask as f64);
    }
    let name = "ehas_hil_actuator_commands_rejected_total";
    let mut f = family(
        out,
        name,
        "counter",
        "Command entries of each actuator rejected since the plant started.",
    );
    for (i, e) in fb.active().iter().enumerate() {
        f.sample(name, &[("actuator", &label(i))], e.commands_rejected as f64);
    }
    let name = "ehas_hil_feedback_tick";
    family(out, name, "gauge", "Tick of the newest feedback sample.").sample(
        name,
        &[],
        fb.header.tick as f64,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_escaped_and_values_exact() {
        assert_eq!(escape_label("a\"b\\c\nd"), "a\\\"b\\\\c\\nd");
        assert_eq!(format_value(3.0), "3");
        assert_eq!(format_value(1.5e-6), "0.0000015");
        assert_eq!(format_value(f64::NAN), "NaN");
        assert_eq!(ns_as_seconds(3_074_047), "0.003074047");
        assert_eq!(ns_as_seconds(2_000_000_000), "2");
        assert_eq!(ns_as_seconds(1_000_000_500), "1.0000005");
    }

    #[test]
    fn a_snapshot_without_plant_says_down() {
        let text = render(&Snapshot::default());
        assert!(text.contains("\nehas_hil_plant_up 0\n"), "{text}");
        assert!(!text.contains("ehas_hil_ticks_total"), "{text}");
    }
}
