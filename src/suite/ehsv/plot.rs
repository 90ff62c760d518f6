//! The suite's plot: spool, flapper, jack (and the current) against time.

use std::path::Path;

use super::thesis::Sample;
use super::SuiteError;
use crate::suite::plot::{stacked_panels, Panel};

/// Four panels: spool XS (mm), flapper XF (um), jack XJ (mm), current (mA).
pub(super) fn spool_flapper_jack(
    path: &Path,
    title: &str,
    tr: &[Sample],
) -> Result<(), SuiteError> {
    // at most about 4000 points a line
    let step = (tr.len() / 4000).max(1);
    let panel = |caption: &str, name: &str, get: fn(&Sample) -> f64| {
        let v = tr.iter().step_by(step).map(|s| (s.t, get(s))).collect();
        Panel::over_time(caption, vec![(name.to_string(), v)])
    };
    let panels = [
        panel("spool XS (mm)", "XS", |s| s.xs * 1e3),
        panel("flapper XF (um)", "XF", |s| s.xf * 1e6),
        panel("jack XJ (mm)", "XJ", |s| s.xj * 1e3),
        panel("current (mA)", "i", |s| s.i),
    ];
    stacked_panels(path, Some(title), &panels)
}
