//! The plots of suite `onoff`: poppet openings, chamber pressure and position of a single
//! 50 ms extension pulse (S2) and of the 33 Hz, 40 % PWM run (S5).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::checks;
use super::sim::{self, Sample};
use crate::model::{Params, PwmCommand};
use crate::suite::SuiteError;

type Get = fn(&Sample) -> f64;

/// Writes the plots into `dir`; their paths.
pub fn plots(dir: &Path, p: &Params) -> Result<Vec<PathBuf>, SuiteError> {
    let pulse = checks::pulse_run(p, 1, 50.0);
    let d = PwmCommand {
        duty: 0.4,
        hz: 33.0,
        direction: 1,
        phase: 0.0,
    };
    let pwm = sim::run(p, 0.3, sim::pwm_from(p, 10_000_000, d));
    let a = dir.join("onoff-s2-pulse-50ms.svg");
    draw(
        &a,
        "S2: one 50 ms extension pulse from 10 ms",
        &pulse[..pulse.len() / 2],
    )?;
    let b = dir.join("onoff-s5-pwm-40pct.svg");
    draw(&b, "S5: PWM 33 Hz, 40 %, from 10 ms", &pwm)?;
    Ok(vec![a, b])
}

fn draw(path: &Path, title: &str, s: &[Sample]) -> Result<(), SuiteError> {
    let e = |x: &dyn std::fmt::Display| SuiteError::Plot(format!("{}: {x}", path.display()));
    let root = SVGBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(|x| e(&x))?;
    let panels = root.split_evenly((3, 1));
    let series: [(&str, Vec<(&str, Get)>); 3] = [
        (
            "poppet opening Kvout (-)",
            vec![("valve 1", |q| q.kv[0]), ("valve 2", |q| q.kv[1])],
        ),
        (
            "piston-side pressure P1 (bar g)",
            vec![("P1", |q| q.p1_bar)],
        ),
        (
            "position xa from mid-stroke (mm)",
            vec![("xa", |q| q.x_m * 1e3)],
        ),
    ];
    let t_end = s.last().map_or(1e-3, Sample::t_s);
    let colours = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];
    for (area, (label, lines)) in panels.iter().zip(series) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, g) in &lines {
            for q in s {
                lo = lo.min(g(q));
                hi = hi.max(g(q));
            }
        }
        let pad = ((hi - lo) * 0.08).max(1e-6);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .caption(label, ("sans-serif", 15))
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .draw()
            .map_err(|x| e(&x))?;
        for (i, (name, g)) in lines.iter().enumerate() {
            let c = colours[i % colours.len()];
            chart
                .draw_series(LineSeries::new(s.iter().map(|q| (q.t_s(), g(q))), &c))
                .map_err(|x| e(&x))?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
