//! The suite's plot: spool, flapper, jack (and the current) against time.

use std::path::Path;

use plotters::prelude::*;

use super::thesis::Sample;
use super::SuiteError;

/// Four panels: spool XS (mm), flapper XF (um), jack XJ (mm), current (mA).
pub(super) fn spool_flapper_jack(
    path: &Path,
    title: &str,
    tr: &[Sample],
) -> Result<(), SuiteError> {
    let err = |e: &dyn std::fmt::Display| SuiteError::Plot(format!("{}: {e}", path.display()));
    let root = SVGBackend::new(path, (1000, 1100)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| err(&e))?;
    type Get = fn(&Sample) -> f64;
    let panels: [(&str, Get); 4] = [
        ("spool XS (mm)", |s| s.xs * 1e3),
        ("flapper XF (um)", |s| s.xf * 1e6),
        ("jack XJ (mm)", |s| s.xj * 1e3),
        ("current (mA)", |s| s.i),
    ];
    let t_end = tr.last().map(|s| s.t).unwrap_or(1e-3).max(1e-3);
    for (area, (label, get)) in root.split_evenly((4, 1)).iter().zip(panels) {
        let (lo, hi) = tr
            .iter()
            .map(get)
            .fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
        let pad = ((hi - lo) * 0.05).max(1e-9);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(label)
            .draw()
            .map_err(|e| err(&e))?;
        let step = (tr.len() / 4000).max(1);
        chart
            .draw_series(LineSeries::new(
                tr.iter().step_by(step).map(|s| (s.t, get(s))),
                &BLUE,
            ))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
