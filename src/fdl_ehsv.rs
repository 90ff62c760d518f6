//! A second example fault detector, for the flapper-nozzle servovalve (seed 004): finds pilot
//! contamination (and, apart from it, torque-motor hysteresis growth) from closed-loop data.
//!
//! Contamination lowers the nozzle pressure gain `GPF` by `u = 1 - K_intas`; with mechanical
//! feedback the steady spool position does not change (spec 2.2), so a gain monitor sees
//! nothing. What grows is the spool's friction offset in current terms,
//! `FD_sv (KF + KW)/(ASV GPF u GM)` (spec E1, E3), and it shows at every velocity reversal of
//! the actuator: the spool crosses null (and the velocity its sign) when the effective current
//! has gone that offset past null, in the new direction. With the play of the torque motor the
//! commanded current has gone `hys` further. So at each reversal the detector records
//!
//! ```text
//! i_cmd at the sign change of the velocity   (FeedbackEntry::current_applied_ma)
//! i_e   at the same sample                   (FeedbackEntry::lagged_current_ma: the valve's
//!                                             current after the play, for this valve kind)
//! ```
//!
//! (both interpolated to the instant the velocity crossed the band, between the two samples
//! around it) and, per pair of opposite reversals, the half-widths `W_e = (i_e(-+) - i_e(+-))/2` (friction
//! offset and rate lag: contamination) and `W_h = W_cmd - W_e` (the play: hysteresis); the
//! half-difference cancels a null offset. The first `learn_pairs` pairs set the healthy
//! baselines; a contamination alarm is a mean of the last `window_pairs` `W_e` more than
//! `contamination_margin_ma` above its baseline, a hysteresis alarm the same for `W_h`. The
//! reversals need motion: a position loop following a reference that reverses (a triangle or
//! a sine, a "prognostic test command" in the thesis's words), at a rate the loop follows.
//!
//! `i_e` is a simulation-side signal (a real rig sees the command only); with `i_cmd` alone
//! the detector still finds contamination, but cannot tell it from hysteresis growth.
//! Pure and deterministic: [`ReversalDetector::update`] allocates nothing after
//! construction, reads no clock and does no I/O.

use crate::wire::frame::FeedbackEntry;

/// Settings of the [`ReversalDetector`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReversalSettings {
    /// A velocity beyond this is motion in its direction, m/s (hysteresis against chatter).
    pub velocity_band_m_s: f64,
    /// Reversal pairs that set the healthy baselines.
    pub learn_pairs: usize,
    /// Pairs averaged for a judgement (at most [`MAX_WINDOW`]).
    pub window_pairs: usize,
    /// `W_e` above its baseline by this is contamination, mA.
    pub contamination_margin_ma: f64,
    /// `W_h` above its baseline by this is hysteresis growth, mA.
    pub hysteresis_margin_ma: f64,
}

/// The defaults are set for gt-fuel-ehsv under a P loop (2000 mA/m) on a +-3 mm, 1.2 s
/// triangle: healthy, `W_e` is 0.075 mA (the sliding-friction offset 0.028 mA, the rest mostly
/// the spool's lag `tau_sv` behind the current's rate at the reversal); with 0.02 mA rms of
/// torque-motor noise one pair scatters by 0.006 mA (sd), a mean of 8 by 0.002 mA, so the
/// 0.015 mA margin is about five standard deviations of the difference from the baseline.
/// Contamination adds `0.028 (1/u - 1)` mA: found at `K_intas` 0.40 (0.33 with the noise;
/// `tests/fdl_ehsv.rs` holds the figure below 0.45), before the spool threshold doubles.
impl Default for ReversalSettings {
    fn default() -> Self {
        ReversalSettings {
            velocity_band_m_s: 1e-4,
            learn_pairs: 8,
            window_pairs: 8,
            contamination_margin_ma: 0.015,
            hysteresis_margin_ma: 0.02,
        }
    }
}

/// Largest averaging window, pairs.
pub const MAX_WINDOW: usize = 32;

/// What the detector found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValveWear {
    /// The friction offset grew: pilot contamination.
    Contamination,
    /// The play of the torque motor grew.
    Hysteresis,
}

/// A confirmed finding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WearDetection {
    /// What.
    pub kind: ValveWear,
    /// At which sample (the count of samples given to `update`, from 1).
    pub sample: u64,
    /// The judged mean half-width, mA.
    pub value_ma: f64,
    /// Its healthy baseline, mA.
    pub baseline_ma: f64,
}

/// The reversal-based wear detector of one actuator.
#[derive(Debug, Clone)]
pub struct ReversalDetector {
    s: ReversalSettings,
    samples: u64,
    /// Direction of the last motion: +1, -1, 0 (none yet).
    dir: f64,
    /// The previous sample `(velocity, i_cmd, i_e)`, for the crossing interpolation.
    prev: Option<(f64, f64, f64)>,
    /// The last reversal to negative, `(i_cmd, i_e)`, if not yet paired.
    down: Option<(f64, f64)>,
    pairs: usize,
    base: [f64; 2],
    ring: [[f64; 2]; MAX_WINDOW],
    found: [Option<WearDetection>; 2],
}

impl ReversalDetector {
    /// A detector with settings `s`.
    pub fn new(s: ReversalSettings) -> Self {
        let mut s = s;
        s.window_pairs = s.window_pairs.clamp(1, MAX_WINDOW);
        ReversalDetector {
            s,
            samples: 0,
            dir: 0.0,
            prev: None,
            down: None,
            pairs: 0,
            base: [0.0; 2],
            ring: [[0.0; 2]; MAX_WINDOW],
            found: [None; 2],
        }
    }

    /// The findings so far: contamination, hysteresis.
    pub fn found(&self, kind: ValveWear) -> Option<&WearDetection> {
        self.found[kind as usize].as_ref()
    }

    /// Reversal pairs seen.
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// The baselines `[W_e, W_h]`, mA (valid once `learn_pairs` pairs are seen).
    pub fn baselines_ma(&self) -> [f64; 2] {
        let n = self.s.learn_pairs.max(1) as f64;
        [self.base[0] / n, self.base[1] / n]
    }

    /// The mean `[W_e, W_h]` over the last window, mA.
    pub fn window_ma(&self) -> [f64; 2] {
        let n = self.s.window_pairs.min(self.pairs).max(1);
        let mut m = [0.0; 2];
        for k in 0..n {
            let r = self.ring[(self.pairs - 1 - k) % MAX_WINDOW];
            m = [m[0] + r[0], m[1] + r[1]];
        }
        [m[0] / n as f64, m[1] / n as f64]
    }

    /// One feedback entry; a new finding when this sample confirms one.
    pub fn update(&mut self, e: &FeedbackEntry) -> Option<WearDetection> {
        self.samples += 1;
        let band = self.s.velocity_band_m_s;
        let v = e.velocity_m_s;
        let here = (v, e.current_applied_ma, e.lagged_current_ma);
        let prev = self.prev.replace(here);
        let now = if v > band {
            1.0
        } else if v < -band {
            -1.0
        } else {
            return None;
        };
        if now == self.dir {
            return None;
        }
        let was = self.dir;
        self.dir = now;
        let at = crossing(prev, here, now * band);
        if was > 0.0 {
            self.down = Some(at);
            return None;
        }
        if was == 0.0 {
            return None;
        }
        let (dc, de) = self.down.take()?;
        let we = 0.5 * (at.1 - de);
        let wh = 0.5 * (at.0 - dc) - we;
        self.ring[self.pairs % MAX_WINDOW] = [we, wh];
        self.pairs += 1;
        if self.pairs <= self.s.learn_pairs {
            self.base = [self.base[0] + we, self.base[1] + wh];
            return None;
        }
        self.judge()
    }

    fn judge(&mut self) -> Option<WearDetection> {
        if self.pairs < self.s.learn_pairs + self.s.window_pairs {
            return None;
        }
        let (w, b) = (self.window_ma(), self.baselines_ma());
        let margins = [self.s.contamination_margin_ma, self.s.hysteresis_margin_ma];
        let kinds = [ValveWear::Contamination, ValveWear::Hysteresis];
        for i in 0..2 {
            if self.found[i].is_none() && w[i] > b[i] + margins[i] {
                let d = WearDetection {
                    kind: kinds[i],
                    sample: self.samples,
                    value_ma: w[i],
                    baseline_ma: b[i],
                };
                self.found[i] = Some(d);
                return Some(d);
            }
        }
        None
    }
}

/// The currents `(i_cmd, i_e)` where the velocity crossed `level`, linearly interpolated
/// between the previous sample and this one (which is beyond it); this sample's currents when
/// there is no previous sample or it is beyond the level too. Interpolating removes the
/// sampling staircase: in closed loop the current moves by `GAP * reference rate * tick`
/// per sample (0.02 mA with the test command), of the order of the healthy friction offset.
fn crossing(prev: Option<(f64, f64, f64)>, here: (f64, f64, f64), level: f64) -> (f64, f64) {
    let (v, c, e) = here;
    match prev {
        Some((v0, c0, e0)) if (v0 - level) * (v - level) < 0.0 => {
            let a = (level - v0) / (v - v0);
            (c0 + a * (c - c0), e0 + a * (e - e0))
        }
        _ => (c, e),
    }
}
