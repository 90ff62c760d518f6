//! The plots of suite `onoff`: poppet openings, chamber pressure and position of a single
//! 50 ms extension pulse (S2) and of the 33 Hz, 40 % PWM run (S5).

use std::path::{Path, PathBuf};

use super::checks;
use super::sim::{self, Sample};
use crate::model::{Params, PwmCommand};
use crate::suite::plot::{stacked_panels, Panel, Series};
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
    let of = |name: &str, get: Get| -> Series {
        (
            name.to_string(),
            s.iter().map(|q| (q.t_s(), get(q))).collect(),
        )
    };
    let panels = [
        Panel::over_time(
            "poppet opening Kvout (-)",
            vec![of("valve 1", |q| q.kv[0]), of("valve 2", |q| q.kv[1])],
        ),
        Panel::over_time(
            "piston-side pressure P1 (bar g)",
            vec![of("P1", |q| q.p1_bar)],
        ),
        Panel::over_time(
            "position xa from mid-stroke (mm)",
            vec![of("xa", |q| q.x_m * 1e3)],
        ),
    ];
    stacked_panels(path, Some(title), &panels)
}
