//! The soak's and the demo's plots: the latency histograms (`latency.svg`, from the `.hgrm`
//! files) and the demo's response (`response.svg`, from the trace).

use std::path::Path;

use plotters::prelude::*;

/// Reads `(percentile, value_us)` points from a `.hgrm` percentile distribution.
pub fn read_hgrm(path: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let v: f64 = it.next()?.parse().ok()?;
            let p: f64 = it.next()?.parse().ok()?;
            Some((p, v))
        })
        .collect()
}

/// Writes `latency.svg`: latency against percentile (log scale of 1/(1-p)), as the usual
/// HdrHistogram plotters draw it, for wake-up, compute, response, command age and the round
/// trip.
pub fn plot_latency(out: &Path) -> Result<(), String> {
    let series = [
        ("wake-up lateness", out.join("plant/wakeup_latency.hgrm")),
        ("compute", out.join("plant/compute.hgrm")),
        ("response", out.join("plant/response.hgrm")),
        ("command age", out.join("plant/command_age.hgrm")),
        (
            "controller round trip",
            out.join("controller/round_trip.hgrm"),
        ),
    ];
    let data: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(n, p)| {
            (
                *n,
                read_hgrm(p)
                    .into_iter()
                    .filter(|(q, _)| *q < 1.0)
                    .map(|(q, v)| (1.0 / (1.0 - q), v.max(0.1)))
                    .collect(),
            )
        })
        .collect();
    let xmax = data
        .iter()
        .flat_map(|(_, d)| d.iter().map(|p| p.0))
        .fold(10.0, f64::max);
    let ymax = data
        .iter()
        .flat_map(|(_, d)| d.iter().map(|p| p.1))
        .fold(10.0, f64::max);
    let path = out.join("latency.svg");
    let root = SVGBackend::new(&path, (1000, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption("ehas-hil soak: latency by percentile", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((1.0..xmax * 1.5).log_scale(), (0.1..ymax * 2.0).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("percentile, as 1/(1-p): 10 = 90 %, 100 = 99 %, 1000 = 99.9 %")
        .y_desc("latency (us)")
        .draw()
        .map_err(|e| e.to_string())?;
    let colours = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
    ];
    for (i, (name, pts)) in data.iter().enumerate() {
        let col = colours[i % colours.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// The time axis of `response.svg`, s: up to the latest time in the trace (not its last row,
/// which need not be the latest), at least 1 ms.
pub fn response_span_s(rows: &[[f64; 5]]) -> f64 {
    rows.iter()
        .map(|r| r[0])
        .filter(|t| t.is_finite())
        .fold(1e-3, f64::max)
}

/// The rows of the controller's CSV trace (`t_s, reference, position, velocity, current`;
/// header skipped), read with the `csv` crate. A row that is not five numbers is skipped (a
/// trace cut short by a stop ends in a partial row).
pub fn read_trace_rows(trace_csv: &Path) -> Result<Vec<[f64; 5]>, String> {
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(trace_csv)
        .map_err(|e| format!("{}: {e}", trace_csv.display()))?;
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let Ok(rec) = rec else { continue };
        let v: Vec<f64> = rec.iter().filter_map(|c| c.parse().ok()).collect();
        if let [t, r, x, v, i] = v[..] {
            rows.push([t, r, x, v, i]);
        }
    }
    Ok(rows)
}

/// Writes `response.svg` from the controller's trace: reference and position, and current.
pub fn plot_response(
    trace_csv: &Path,
    out_svg: &Path,
    title: &str,
) -> Result<Vec<[f64; 5]>, String> {
    let rows = read_trace_rows(trace_csv)?;
    let t_end = response_span_s(&rows);
    let root = SVGBackend::new(out_svg, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let (top, bottom) = root.split_vertically(450);
    let ymax = rows.iter().map(|r| r[1].max(r[2])).fold(0.0, f64::max) * 1e3 * 1.1 + 1.0;
    let mut c1 = ChartBuilder::on(&top)
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .caption("position (mm)", ("sans-serif", 16))
        .build_cartesian_2d(0.0..t_end, 0.0..ymax)
        .map_err(|e| e.to_string())?;
    c1.configure_mesh()
        .x_desc("plant time (s)")
        .draw()
        .map_err(|e| e.to_string())?;
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    c1.draw_series(LineSeries::new(
        rows.iter().map(|r| (r[0], r[1] * 1e3)),
        orange.stroke_width(2),
    ))
    .map_err(|e| e.to_string())?
    .label("reference")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], orange.stroke_width(2)));
    c1.draw_series(LineSeries::new(
        rows.iter().map(|r| (r[0], r[2] * 1e3)),
        blue.stroke_width(2),
    ))
    .map_err(|e| e.to_string())?
    .label("LVDT position")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(2)));
    c1.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    let (imin, imax) = rows
        .iter()
        .fold((0.0f64, 0.0f64), |(a, b), r| (a.min(r[4]), b.max(r[4])));
    let mut c2 = ChartBuilder::on(&bottom)
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .caption("controller current (mA)", ("sans-serif", 16))
        .build_cartesian_2d(0.0..t_end, (imin - 1.0)..(imax + 1.0))
        .map_err(|e| e.to_string())?;
    c2.configure_mesh()
        .x_desc("plant time (s)")
        .draw()
        .map_err(|e| e.to_string())?;
    c2.draw_series(LineSeries::new(
        rows.iter().map(|r| (r[0], r[4])),
        RGBColor(44, 160, 44).stroke_width(2),
    ))
    .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(rows)
}
