//! The suites' line plots: panels stacked one above the other, each with its caption, its x
//! axis label and its named series, drawn into one SVG. Every suite's traces go through
//! [`stacked_panels`], so the plots look alike and the plotting code is in one place.

use std::path::Path;

use plotters::prelude::*;

use super::SuiteError;

/// A named series of `(x, y)` points.
pub(crate) type Series = (String, Vec<(f64, f64)>);

/// One panel: its caption, the x axis label and the series drawn in it.
pub(crate) struct Panel {
    /// Caption above the panel (the quantity and its unit).
    pub caption: String,
    /// The x axis label.
    pub x_desc: &'static str,
    /// The series, each in its own colour and named in the legend.
    pub series: Vec<Series>,
}

impl Panel {
    /// A panel against time in seconds.
    pub fn over_time(caption: impl Into<String>, series: Vec<Series>) -> Panel {
        Panel {
            caption: caption.into(),
            x_desc: "t (s)",
            series,
        }
    }
}

/// The series' colours, in order (matplotlib's first six).
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(214, 39, 40),
    RGBColor(140, 86, 75),
];

/// Height of one panel, pixels.
const PANEL_HEIGHT_PX: u32 = 380;

/// Draws `panels` one above the other into `path` (SVG), under `title` if given. Each panel's
/// axes span its own points (the y axis padded by 5 %; an empty or flat set spans 0..1).
pub(crate) fn stacked_panels(
    path: &Path,
    title: Option<&str>,
    panels: &[Panel],
) -> Result<(), SuiteError> {
    let e = |x: &dyn std::fmt::Display| SuiteError::Plot(format!("{}: {x}", path.display()));
    let height =
        PANEL_HEIGHT_PX * panels.len().max(1) as u32 + if title.is_some() { 40 } else { 0 };
    let root = SVGBackend::new(path, (1000, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = match title {
        Some(t) => root.titled(t, ("sans-serif", 20)).map_err(|x| e(&x))?,
        None => root,
    };
    for (area, panel) in root
        .split_evenly((panels.len().max(1), 1))
        .iter()
        .zip(panels)
    {
        draw_panel(area, panel).map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))
}

/// The span of `values`, 0..1 when empty, flat or not finite.
fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if lo.is_finite() && hi.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (0.0, 1.0)
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let pts = || panel.series.iter().flat_map(|(_, v)| v.iter());
    let (x0, x1) = span(pts().map(|p| p.0));
    let (y0, y1) = span(pts().map(|p| p.1));
    let pad = 0.05 * (y1 - y0);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .caption(&panel.caption, ("sans-serif", 16))
        .x_label_area_size(32)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))?;
    chart.configure_mesh().x_desc(panel.x_desc).draw()?;
    for (i, (name, v)) in panel.series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(v.iter().copied(), c))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn span_falls_back_to_the_unit_interval() {
        assert_eq!(span([1.0, 3.0, 2.0].into_iter()), (1.0, 3.0));
        assert_eq!(span(std::iter::empty()), (0.0, 1.0));
        assert_eq!(span([2.0, 2.0].into_iter()), (0.0, 1.0));
        assert_eq!(span([f64::NAN, f64::INFINITY].into_iter()), (0.0, 1.0));
    }

    #[test]
    fn panels_are_drawn_with_their_captions_and_legends() {
        let dir = std::env::temp_dir().join(format!("ehas-suite-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("p.svg");
        let line = |n: &str, k: f64| {
            (
                n.to_string(),
                (0..50).map(|i| (i as f64, k * i as f64)).collect(),
            )
        };
        let panels = [
            Panel::over_time("first (mm)", vec![line("a", 1.0), line("b", 2.0)]),
            Panel::over_time("second (bar)", vec![line("c", -1.0)]),
        ];
        stacked_panels(&path, Some("the title"), &panels).expect("drawn");
        let svg = std::fs::read_to_string(&path).expect("svg");
        for s in [
            "the title",
            "first (mm)",
            "second (bar)",
            "a",
            "b",
            "c",
            "t (s)",
        ] {
            // plotters writes each text on a line of its own
            assert!(svg.lines().any(|l| l.trim() == s), "{s} missing");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
