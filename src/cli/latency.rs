//! `ehas-hil latency plot`: latency against time from a run's interval log
//! (`<out>/latency.hlog`, HdrHistogram's interval-log format): one panel per metric, its
//! p50, p99 and maximum in every report interval (log scale, us), and a table of the same
//! on stdout.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use plotters::prelude::*;

use ehas_hil::telemetry::interval_log::{interval_series, read_interval_log_file, tags};
use ehas_hil::telemetry::IntervalPoint;

use super::common::{check_output, EXIT_OK};

/// The metrics plotted when none is named: what a device under test feels.
const DEFAULT_METRICS: [&str; 5] = [
    "wakeup_latency",
    "compute",
    "response",
    "command_age",
    "period",
];

#[derive(Args, Debug)]
pub struct LatencyArgs {
    #[command(subcommand)]
    cmd: LatencyCmd,
}

#[derive(Subcommand, Debug)]
enum LatencyCmd {
    /// Draw p50, p99 and max per report interval against time, one panel per metric, from an
    /// interval log (`latency.hlog` in the output directory of `run --out` or `soak`).
    Plot(PlotArgs),
}

#[derive(Args, Debug)]
struct PlotArgs {
    /// The interval log (HdrHistogram format, values in ns).
    log: PathBuf,
    /// Output SVG (default: the log's name with `.svg`).
    #[arg(long, short = 'o')]
    out: Option<PathBuf>,
    /// A metric (the log's tag) to plot, repeatable; default: wakeup_latency, compute,
    /// response, command_age and period, those the log holds samples of.
    #[arg(long = "metric", value_name = "NAME")]
    metrics: Vec<String>,
    /// Overwrite an existing output file.
    #[arg(long)]
    force: bool,
}

/// Runs `latency`.
pub fn run(a: LatencyArgs) -> Result<i32> {
    match a.cmd {
        LatencyCmd::Plot(p) => plot(p),
    }
}

fn plot(a: PlotArgs) -> Result<i32> {
    let intervals = read_interval_log_file(&a.log)?;
    let present = tags(&intervals);
    let chosen: Vec<String> = if a.metrics.is_empty() {
        DEFAULT_METRICS
            .iter()
            .filter(|m| !interval_series(&intervals, m).is_empty())
            .map(|m| m.to_string())
            .collect()
    } else {
        for m in &a.metrics {
            if !present.contains(m) {
                bail!(
                    "{}: no metric {m:?} in this log (it has {})",
                    a.log.display(),
                    present.join(", ")
                );
            }
        }
        a.metrics.clone()
    };
    if chosen.is_empty() {
        bail!(
            "{}: no interval holds samples of {}",
            a.log.display(),
            DEFAULT_METRICS.join(", ")
        );
    }
    let series: Vec<(String, Vec<IntervalPoint>)> = chosen
        .iter()
        .map(|m| (m.clone(), interval_series(&intervals, m)))
        .collect();
    let out = a.out.clone().unwrap_or_else(|| a.log.with_extension("svg"));
    check_output(&out, &a.log, a.force)?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    print!("{}", table(&series));
    draw(&out, &a.log, &series).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    println!("plot -> {}", out.display());
    Ok(EXIT_OK)
}

/// The per-metric table: intervals with samples, samples, median p50, worst p99 and worst
/// max (with the end time of that interval).
fn table(series: &[(String, Vec<IntervalPoint>)]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<16} {:>9} {:>12} {:>12} {:>14} {:>12} {:>10}",
        "metric (us)", "intervals", "samples", "median p50", "worst p99", "worst max", "at (s)"
    );
    for (name, pts) in series {
        let samples: u64 = pts.iter().map(|p| p.count).sum();
        let mut p50: Vec<f64> = pts.iter().map(|p| p.p50_us).collect();
        p50.sort_by(f64::total_cmp);
        let med = p50.get(p50.len() / 2).copied().unwrap_or(0.0);
        let p99 = pts.iter().map(|p| p.p99_us).fold(0.0, f64::max);
        let worst = pts.iter().max_by(|a, b| a.max_us.total_cmp(&b.max_us));
        let _ = writeln!(
            s,
            "{name:<16} {:>9} {samples:>12} {med:>12.1} {p99:>14.1} {:>12.1} {:>10.3}",
            pts.len(),
            worst.map(|p| p.max_us).unwrap_or(0.0),
            worst.map(|p| p.end_s).unwrap_or(0.0),
        );
    }
    s
}

fn draw(
    out: &Path,
    log: &Path,
    series: &[(String, Vec<IntervalPoint>)],
) -> Result<(), Box<dyn std::error::Error>> {
    let panel_h = 260u32;
    let root = SVGBackend::new(out, (1000, 40 + panel_h * series.len() as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!(
        "latency per report interval: {}",
        log.file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default()
    );
    let root = root.titled(&title, ("sans-serif", 20))?;
    let t_end = series
        .iter()
        .flat_map(|(_, p)| p.iter().map(|p| p.end_s))
        .fold(1e-3, f64::max)
        * 1.12; // room on the right for the legend
    let panels = root.split_evenly((series.len(), 1));
    let colours = [
        ("p50", RGBColor(31, 119, 180)),
        ("p99", RGBColor(255, 127, 14)),
        ("max", RGBColor(214, 39, 40)),
    ];
    for ((name, pts), area) in series.iter().zip(panels.iter()) {
        let lo = pts.iter().map(|p| p.p50_us).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(|p| p.max_us).fold(0.0, f64::max);
        // whole decades, so the log scale's grid reads cleanly
        let lo = if lo.is_finite() && lo > 0.01 {
            lo
        } else {
            0.01
        };
        let lo = 10f64.powf(lo.log10().floor());
        let hi = 10f64.powf(hi.max(lo * 10.0).log10().ceil());
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .caption(format!("{name} (us, log scale)"), ("sans-serif", 16))
            .build_cartesian_2d(0.0..t_end, (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("time since the start of serving (s)")
            .y_desc("us")
            .y_label_formatter(&|v| format!("{v}"))
            .draw()?;
        for (label, colour) in colours {
            let value = |p: &IntervalPoint| match label {
                "p50" => p.p50_us,
                "p99" => p.p99_us,
                _ => p.max_us,
            };
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.end_s, value(p).max(lo))),
                    colour.stroke_width(2),
                ))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
