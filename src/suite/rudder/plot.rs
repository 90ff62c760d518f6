//! The rudder suite's plot: R2's surface position and load pressure for the three fluids.

use std::path::Path;

use plotters::prelude::*;

use super::sim::Rec;

/// Draws `traces` (label, records) into `path` (SVG): xm and PL against time.
pub fn r2(path: &Path, traces: &[(String, Vec<Rec>)]) -> Result<(), String> {
    let e = |x: &dyn std::fmt::Display| format!("{}: {x}", path.display());
    let root = SVGBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let panels = root.split_evenly((2, 1));
    type Get = fn(&Rec) -> f64;
    let specs: [(&str, Get); 2] = [
        ("R2: surface position xm (mm)", |x| x.xm * 1e3),
        ("R2: load pressure PL (MPa)", |x| x.pl * 1e-6),
    ];
    let colours = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(214, 39, 40),
        RGBColor(140, 86, 75),
    ];
    let t_end = traces
        .iter()
        .filter_map(|(_, r)| r.last())
        .map(|x| x.t_s)
        .fold(1e-3, f64::max);
    for (area, (label, get)) in panels.iter().zip(specs) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, rec) in traces {
            for x in rec {
                lo = lo.min(get(x));
                hi = hi.max(get(x));
            }
        }
        if !(lo.is_finite() && hi > lo) {
            (lo, hi) = (0.0, 1.0);
        }
        let pad = 0.05 * (hi - lo);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .caption(label, ("sans-serif", 16))
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .draw()
            .map_err(|x| e(&x))?;
        for (i, (name, rec)) in traces.iter().enumerate() {
            let c = colours[i % colours.len()];
            chart
                .draw_series(LineSeries::new(rec.iter().map(|x| (x.t_s, get(x))), c))
                .map_err(|x| e(&x))?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))
}
