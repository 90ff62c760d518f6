//! The rudder suite's plot: R2's surface position and load pressure for the three fluids.

use std::path::Path;

use super::sim::Rec;
use crate::suite::plot::{stacked_panels, Panel, Series};
use crate::suite::SuiteError;

/// Draws `traces` (label, records) into `path` (SVG): xm and PL against time.
pub fn r2(path: &Path, traces: &[(String, Vec<Rec>)]) -> Result<(), SuiteError> {
    let of = |get: fn(&Rec) -> f64| -> Vec<Series> {
        traces
            .iter()
            .map(|(name, rec)| (name.clone(), rec.iter().map(|x| (x.t_s, get(x))).collect()))
            .collect()
    };
    let panels = [
        Panel::over_time("R2: surface position xm (mm)", of(|x| x.xm * 1e3)),
        Panel::over_time("R2: load pressure PL (MPa)", of(|x| x.pl * 1e-6)),
    ];
    stacked_panels(path, None, &panels)
}
