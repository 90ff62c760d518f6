//! An example fault-detection logic (FDL) over the plant's feedback stream: what the rig is for.
//!
//! The detector uses the simplified model's pressure relation (spec section 4). With
//! `r = AH/AR`, in steady motion of a healthy actuator the valve's two lands pass the same
//! volume rate ratio as the piston areas, which gives, whatever the load and the friction,
//!
//! ```text
//! extending (Fn > 0):  PH + r^2 PR = K1 = Ps + r^2 PL
//! retracting (Fn < 0): PH + r^2 PR = K2 = r^2 Ps + PL
//! ```
//!
//! The residual `PH + r^2 PR - K` is computed from the measured chamber pressures (the
//! transducers, `Feedback::p_head_pa` / `p_rod_pa`) and the measured supply and return
//! pressures (`Feedback::supply_pa` / `return_pa`, the rig's supply and return sensors). A
//! cross-piston (internal) leak adds a flow the relation does not account for and moves the
//! residual (negative at no load, positive against a large opposing load: docs/recording.md "Fault injection"). The
//! force balance `PH AH - PR AR = L + friction` is not moved by a leak (the pressures still
//! carry the load); its residual is reported alongside, as a consistency hint (a pressure
//! transducer fault moves both, a leak only the first).
//!
//! Supply loss is a measured supply more than a threshold below the expected supply (by default
//! the configured nominal; a controller that knows its pump speed sets the expected value with
//! [`Detector::set_expected_supply_pa`]). Because the pressure residual uses the measured
//! supply, a pure supply drop does not move it (tests/fdl.rs checks that).
//!
//! Gating: a sample is judged only when the valve is clearly open (`|lagged current|` beyond
//! the dead band by a margin; its sign is the branch), the piston is not at a stop, no chamber
//! is held at the pressure floor (`FB_CAVITATION`: the pressure relation does not hold there,
//! an aiding load beyond what the fluid can hold is no leak), and the
//! gate has been open, on the same branch, for a settling time (the stiff plant's pressure
//! transient after the valve opens, reverses or leaves a stop). A violation must then persist
//! for `persistence_s`, measured in plant ticks (`Feedback::tick`), not in samples: a client
//! that misses samples decides at the same tick, or at the first sample it sees after it.
//!
//! Pure and deterministic: [`Detector::update`] allocates nothing, reads no clock and does no
//! I/O; the same samples give the same detections.

use crate::model::simplified::{Branch, PressureSolver};
use crate::model::Params;
use crate::wire::v1::Feedback;
use crate::wire::{FB_AT_EXTEND_STOP, FB_AT_RETRACT_STOP, FB_CAVITATION};

/// Thresholds, persistence and gating of the [`Detector`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FdlSettings {
    /// `|PH + r^2 PR - K|` above this is a violation of the pressure relation, Pa.
    pub residual_threshold_pa: f64,
    /// A violation (of either kind) must last this long to be confirmed, s (counted in ticks).
    pub persistence_s: f64,
    /// Measured supply more than this below the expected supply is a violation, Pa.
    pub supply_drop_threshold_pa: f64,
    /// Samples are judged only when `|lagged current|` exceeds the dead band by this, mA.
    pub min_current_beyond_deadband_ma: f64,
    /// After the gate opens (valve leaves its dead band, the branch reverses, the piston leaves
    /// a stop), samples are ignored for at least this long, s.
    pub settle_s: f64,
    /// ... and until the effective valve current (beyond the dead band) integrated since the
    /// gate opened reaches this, mA s. The chamber pressures of a real (compressible) actuator
    /// settle onto the relation with a time constant `(V/Kb) / (dQ/dP)`, inversely
    /// proportional to the valve opening: a fixed charge waits a fixed number of time
    /// constants at any opening (40 ms at 1.4 mA, 5 ms at 12 mA with 0.056 mA s).
    pub settle_charge_ma_s: f64,
    /// The relation holds in steady motion only: the settling restarts when the effective
    /// valve current moves by more than this fraction of its value at the last (re)start, -.
    pub restart_current_fraction: f64,
    /// ... or the load by more than this, N ...
    pub restart_load_n: f64,
    /// ... or the supply or the return pressure by more than this, Pa.
    pub restart_pressure_pa: f64,
}

impl Default for FdlSettings {
    /// Defaults for gt-fuel-like actuators (docs/recording.md "Example fault detector" gives the measurements behind them).
    fn default() -> Self {
        FdlSettings {
            residual_threshold_pa: 0.45e5,
            persistence_s: 0.02,
            supply_drop_threshold_pa: 1.0e6,
            min_current_beyond_deadband_ma: 0.2,
            settle_s: 0.005,
            settle_charge_ma_s: 0.06,
            restart_current_fraction: 0.35,
            restart_load_n: 200.0,
            restart_pressure_pa: 2.0e5,
        }
    }
}

/// What the detector reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DetectedFault {
    /// The pressure relation is violated while the valve is open: internal (cross-piston)
    /// leakage (or anything else that breaks the flow continuity: see docs/recording.md "Example fault detector").
    InternalLeakage,
    /// The measured supply pressure is below the expected supply.
    SupplyLoss,
}

impl DetectedFault {
    /// snake_case name (as in the JSON output of `ehas-hil-fdl`).
    pub fn as_str(self) -> &'static str {
        match self {
            DetectedFault::InternalLeakage => "internal_leakage",
            DetectedFault::SupplyLoss => "supply_loss",
        }
    }
}

/// A confirmed detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// What was detected.
    pub kind: DetectedFault,
    /// The feedback tick at which it was confirmed.
    pub tick: u64,
    /// The residual at confirmation: `PH + r^2 PR - K`, Pa (internal leakage), or measured
    /// minus expected supply, Pa (supply loss; negative).
    pub residual_pa: f64,
    /// The force-balance residual `PH AH - PR AR - L` at confirmation, N (friction and inertia
    /// included: not zero for a healthy plant; informative).
    pub force_residual_n: f64,
    /// The tick of the first violating sample of the confirmed run.
    pub onset_tick: u64,
}

const PLACEHOLDER: Detection = Detection {
    kind: DetectedFault::InternalLeakage,
    tick: 0,
    residual_pa: 0.0,
    force_residual_n: 0.0,
    onset_tick: 0,
};

/// The open gate of the pressure-relation check.
#[derive(Debug, Clone, Copy)]
struct Gate {
    branch: Branch,
    opened: u64,
    last_tick: u64,
    charge_ma_s: f64,
    // operating point at the last (re)start
    current_ma: f64,
    load_n: f64,
    supply_pa: f64,
    return_pa: f64,
}

impl Gate {
    fn start(branch: Branch, tick: u64, j: &Judged, fb: &Feedback) -> Gate {
        Gate {
            branch,
            opened: tick,
            last_tick: tick,
            charge_ma_s: 0.0,
            current_ma: j.effective_current_ma,
            load_n: fb.load_n,
            supply_pa: fb.supply_pa,
            return_pa: fb.return_pa,
        }
    }

    /// Whether the operating point moved too far from the one at the last (re)start.
    fn moved(&self, j: &Judged, fb: &Feedback, s: &FdlSettings) -> bool {
        (j.effective_current_ma - self.current_ma).abs()
            > s.restart_current_fraction * self.current_ma
            || (fb.load_n - self.load_n).abs() > s.restart_load_n
            || (fb.supply_pa - self.supply_pa).abs() > s.restart_pressure_pa
            || (fb.return_pa - self.return_pa).abs() > s.restart_pressure_pa
    }
}

/// Persistence of one condition, in ticks.
#[derive(Debug, Clone, Copy, Default)]
struct Run {
    onset: Option<u64>,
    done: bool,
}

impl Run {
    /// Feeds one judged sample; returns the onset tick when the run is confirmed now.
    fn feed(&mut self, tick: u64, violating: bool, persistence_ticks: u64) -> Option<u64> {
        if self.done {
            return None;
        }
        if !violating {
            self.onset = None;
            return None;
        }
        let onset = *self.onset.get_or_insert(tick);
        if tick.saturating_sub(onset) >= persistence_ticks {
            self.done = true;
            return Some(onset);
        }
        None
    }
}

/// The residual of one sample, if the gate lets it be judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judged {
    /// The branch (sign of the lagged current).
    pub branch: Branch,
    /// `PH + r^2 PR - K`, Pa.
    pub residual_pa: f64,
    /// `PH AH - PR AR - L`, N.
    pub force_residual_n: f64,
    /// Effective valve current beyond the dead band, mA (positive).
    pub effective_current_ma: f64,
}

/// The detector: feed it every feedback sample in tick order.
#[derive(Debug, Clone)]
pub struct Detector {
    settings: FdlSettings,
    solver: PressureSolver,
    deadband_ma: f64,
    i_max_ma: f64,
    expected_supply_pa: f64,
    persistence_ticks: u64,
    settle_ticks: u64,
    // state
    last_tick: Option<u64>,
    /// The open gate: branch, tick it opened, last tick seen, charge since (None: closed).
    gate: Option<Gate>,
    last_judged: Option<(Judged, bool)>,
    tick_s: f64,
    leak: Run,
    supply: Run,
    found: [Detection; 2],
    n_found: usize,
    samples: u64,
    gaps: u64,
    out_of_order: u64,
}

/// Ticks in `s` seconds at `tick_s` (rounded; never negative).
fn ticks_of(s: f64, tick_s: f64) -> u64 {
    if tick_s > 0.0 && s.is_finite() && s > 0.0 {
        (s / tick_s).round() as u64
    } else {
        0
    }
}

impl Detector {
    /// A detector for an actuator with `params` (areas, dead band, nominal supply), ticking
    /// every `tick_s` seconds (the plant's `simulation.tick_s`).
    pub fn new(params: &Params, settings: FdlSettings, tick_s: f64) -> Self {
        Detector {
            settings,
            solver: PressureSolver::new(params.area_head_m2, params.area_rod_m2),
            deadband_ma: params.valve_deadband_ma,
            i_max_ma: params.valve_i_max_ma,
            expected_supply_pa: params.supply_pa,
            persistence_ticks: ticks_of(settings.persistence_s, tick_s),
            settle_ticks: ticks_of(settings.settle_s, tick_s),
            last_tick: None,
            gate: None,
            last_judged: None,
            tick_s,
            leak: Run::default(),
            supply: Run::default(),
            found: [PLACEHOLDER; 2],
            n_found: 0,
            samples: 0,
            gaps: 0,
            out_of_order: 0,
        }
    }

    /// The settings in force.
    pub fn settings(&self) -> &FdlSettings {
        &self.settings
    }

    /// The persistence in ticks.
    pub fn persistence_ticks(&self) -> u64 {
        self.persistence_ticks
    }

    /// Sets the supply pressure expected now (for example from the pump curve at the known
    /// pump speed), Pa. Default: the configured nominal `params.supply_pa`.
    pub fn set_expected_supply_pa(&mut self, pa: f64) {
        self.expected_supply_pa = pa;
    }

    /// The residuals of a sample if the gate would judge it (dead band, stops, cavitation; the settling
    /// time is not applied here). Stateless.
    pub fn judge(&self, fb: &Feedback) -> Option<Judged> {
        if fb.status & (FB_AT_EXTEND_STOP | FB_AT_RETRACT_STOP | FB_CAVITATION) != 0 {
            return None;
        }
        let margin = self.deadband_ma + self.settings.min_current_beyond_deadband_ma;
        let il = fb.lagged_current_ma;
        let branch = if il > margin {
            Branch::Extend
        } else if il < -margin {
            Branch::Retract
        } else {
            return None; // dead band, NaN included
        };
        let vals = [
            fb.p_head_pa,
            fb.p_rod_pa,
            fb.supply_pa,
            fb.return_pa,
            fb.load_n,
        ];
        if vals.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let (residual_pa, force_residual_n) = self.solver.residuals(
            branch,
            fb.supply_pa,
            fb.return_pa,
            fb.load_n,
            fb.p_head_pa,
            fb.p_rod_pa,
        );
        Some(Judged {
            branch,
            residual_pa,
            force_residual_n,
            effective_current_ma: (il.abs() - self.deadband_ma).min(self.i_max_ma),
        })
    }

    /// Feeds one feedback sample (in tick order; gaps allowed). Returns a detection the first
    /// time one is confirmed (each kind is reported once; if both are confirmed by the same
    /// sample, supply loss is returned and both are in [`Detector::detections`]).
    pub fn update(&mut self, fb: &Feedback) -> Option<Detection> {
        let tick = fb.tick;
        if let Some(last) = self.last_tick {
            if tick <= last {
                self.out_of_order += 1;
                return None; // a repeat or an older sample: ignore
            }
            if tick > last + 1 {
                self.gaps += 1;
            }
        }
        self.last_tick = Some(tick);
        self.samples += 1;
        let mut result = None;

        // supply loss: measured supply below the expected supply
        let deficit = fb.supply_pa - self.expected_supply_pa;
        let low = deficit < -self.settings.supply_drop_threshold_pa;
        if let Some(onset) = self.supply.feed(tick, low, self.persistence_ticks) {
            let d = Detection {
                kind: DetectedFault::SupplyLoss,
                tick,
                residual_pa: deficit,
                force_residual_n: f64::NAN,
                onset_tick: onset,
            };
            self.push(d);
            result = Some(d);
        }

        // internal leakage: the pressure relation, gated
        let judged = self.judge(fb);
        let settled = match (judged, self.gate.as_mut()) {
            (None, _) => {
                self.gate = None;
                false
            }
            (Some(j), Some(g)) if g.branch == j.branch && !g.moved(&j, fb, &self.settings) => {
                // charge over the ticks since the last sample (a gap counts at this current)
                g.charge_ma_s += j.effective_current_ma * (tick - g.last_tick) as f64 * self.tick_s;
                g.last_tick = tick;
                tick - g.opened >= self.settle_ticks
                    && g.charge_ma_s >= self.settings.settle_charge_ma_s
            }
            (Some(j), _) => {
                self.gate = Some(Gate::start(j.branch, tick, &j, fb));
                self.settle_ticks == 0 && self.settings.settle_charge_ma_s <= 0.0
            }
        };
        self.last_judged = judged.map(|j| (j, settled));
        let violating = match judged {
            Some(j) if settled => j.residual_pa.abs() > self.settings.residual_threshold_pa,
            _ => false,
        };
        if let Some(onset) = self.leak.feed(tick, violating, self.persistence_ticks) {
            if let Some(j) = judged {
                let d = Detection {
                    kind: DetectedFault::InternalLeakage,
                    tick,
                    residual_pa: j.residual_pa,
                    force_residual_n: j.force_residual_n,
                    onset_tick: onset,
                };
                self.push(d);
                result = result.or(Some(d));
            }
        }
        result
    }

    fn push(&mut self, d: Detection) {
        if self.n_found < self.found.len() {
            self.found[self.n_found] = d;
            self.n_found += 1;
        }
    }

    /// The detections so far, in the order they were confirmed (at most one per kind).
    pub fn detections(&self) -> &[Detection] {
        &self.found[..self.n_found]
    }

    /// The first detection of `kind`, if any.
    pub fn detection(&self, kind: DetectedFault) -> Option<&Detection> {
        self.detections().iter().find(|d| d.kind == kind)
    }

    /// Samples fed (in order).
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Number of gaps (jumps of more than one tick between consecutive samples).
    pub fn gaps(&self) -> u64 {
        self.gaps
    }

    /// Samples ignored because their tick was not after the previous sample's.
    pub fn out_of_order(&self) -> u64 {
        self.out_of_order
    }

    /// The residuals of the last sample fed, if it was judged, and whether it had settled
    /// (diagnostics).
    pub fn last_judged(&self) -> Option<(Judged, bool)> {
        self.last_judged
    }

    /// The last tick fed.
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }
}
