//! The proportional valve stage (`[valve] kind = "proportional"`, Bimal et al., seed 002):
//! second-order current lag, dead band, saturation, null bias and flow number.
//!
//! The lag `Il(s)/Ic(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2)` is discretised exactly for a
//! zero-order-hold input: `x[k+1] = Phi x[k] + Gamma u[k]` with `Phi = exp(A h)` computed in
//! closed form once per step size (no forward Euler: `wn*h` is 0.63 at 1 ms). Two
//! discretisations are kept, at the step `h` and at `h/2`: the simplified model uses the first
//! at the tick, the reference model's RK4 stages see the exact lagged current at `t`, `t + h/2`
//! and `t + h` from both.
//!
//! The lagged current `Il` passes the dead band and the saturation and sets the flow number
//! `Fn = fn_per_ma * gain * I_eff` of both (critically lapped, matched) metering lands: `Fn > 0`
//! opens supply to head and rod to return, `Fn < 0` the reverse.

use super::super::{Params, PlantFaults};

/// Static valve parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveParams {
    /// Natural frequency, rad/s.
    pub wn_rad_s: f64,
    /// Damping ratio (> 0).
    pub zeta: f64,
    /// Current at full opening, mA.
    pub i_max_ma: f64,
    /// Dead band half-width, mA.
    pub deadband_ma: f64,
    /// Flow number per mA, m^3/s/sqrt(Pa)/mA.
    pub fn_per_ma: f64,
    /// Null bias added to the commanded current, mA.
    pub null_bias_ma: f64,
}

/// Exact zero-order-hold discretisation of the lag for one step size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagDiscretisation {
    /// The step this was computed for, s.
    pub h_s: f64,
    /// State transition matrix exp(A h), row major.
    pub phi: [[f64; 2]; 2],
    /// Input vector for a held input.
    pub gamma: [f64; 2],
}

impl LagDiscretisation {
    /// Computes `exp(A h)` for `A = [[0, 1], [-wn^2, -2 zeta wn]]` in closed form.
    ///
    /// With `M = A + zeta wn I`, `M^2 = (zeta^2 - 1) wn^2 I`, so
    /// `exp(A h) = exp(-zeta wn h) (c I + s M)` with `c, s` = `cos, sin/wd` (under-damped),
    /// `1, h` (critical) or `cosh, sinh/beta` (over-damped). The lag has unit DC gain, so
    /// `Gamma = (I - Phi) [1, 0]^T`.
    pub fn new(wn_rad_s: f64, zeta: f64, h_s: f64) -> Self {
        let sigma = zeta * wn_rad_s;
        let disc = (zeta * zeta - 1.0) * wn_rad_s * wn_rad_s;
        let (c, s) = if disc < 0.0 {
            let wd = (-disc).sqrt();
            ((wd * h_s).cos(), (wd * h_s).sin() / wd)
        } else if disc == 0.0 {
            (1.0, h_s)
        } else {
            let beta = disc.sqrt();
            ((beta * h_s).cosh(), (beta * h_s).sinh() / beta)
        };
        let e = (-sigma * h_s).exp();
        // M = [[sigma, 1], [-wn^2, -2 sigma + sigma]] = [[sigma, 1], [-wn^2, -sigma]]
        let w2 = wn_rad_s * wn_rad_s;
        let phi = [
            [e * (c + s * sigma), e * s],
            [e * (-s * w2), e * (c - s * sigma)],
        ];
        let gamma = [1.0 - phi[0][0], -phi[1][0]];
        LagDiscretisation { h_s, phi, gamma }
    }

    /// Advances the lag state `[Il, dIl/dt]` by one step with the input held at `u_ma`.
    #[inline(always)]
    pub fn advance(&self, x: [f64; 2], u_ma: f64) -> [f64; 2] {
        [
            self.phi[0][0] * x[0] + self.phi[0][1] * x[1] + self.gamma[0] * u_ma,
            self.phi[1][0] * x[0] + self.phi[1][1] * x[1] + self.gamma[1] * u_ma,
        ]
    }
}

impl ValveParams {
    /// Dead band then saturation of the lagged current, mA.
    #[inline(always)]
    pub fn effective_current_ma(&self, lagged_ma: f64) -> f64 {
        let db = if lagged_ma > self.deadband_ma {
            lagged_ma - self.deadband_ma
        } else if lagged_ma < -self.deadband_ma {
            lagged_ma + self.deadband_ma
        } else {
            0.0
        };
        db.clamp(-self.i_max_ma, self.i_max_ma)
    }

    /// Flow number `Fn` (m^3/s/sqrt(Pa)) for a lagged current, with a gain factor
    /// (1 for a healthy valve; `1 - k_clog` for a contaminated one).
    #[inline(always)]
    pub fn flow_number(&self, lagged_ma: f64, gain_factor: f64) -> f64 {
        self.flow_number_of_effective(self.effective_current_ma(lagged_ma), gain_factor)
    }

    /// Flow number of an effective current ([`ValveParams::effective_current_ma`]), with a
    /// gain factor.
    #[inline(always)]
    pub fn flow_number_of_effective(&self, eff_ma: f64, gain_factor: f64) -> f64 {
        self.fn_per_ma * gain_factor * eff_ma
    }

    /// Opening of an effective current: the fraction of the saturation current.
    #[inline(always)]
    pub fn opening_of_effective(&self, eff_ma: f64) -> f64 {
        eff_ma / self.i_max_ma
    }
}

impl ValveParams {
    /// The valve part of the parameters.
    pub fn of(p: &Params) -> Self {
        ValveParams {
            wn_rad_s: p.valve_wn_rad_s,
            zeta: p.valve_zeta,
            i_max_ma: p.valve_i_max_ma,
            deadband_ma: p.valve_deadband_ma,
            fn_per_ma: p.valve_fn_per_ma,
            null_bias_ma: p.valve_null_bias_ma,
        }
    }
}

/// The proportional valve stage: its parameters, the lag discretised at the step and at half
/// the step, and the lag state `[Il, dIl/dt]`.
#[derive(Debug, Clone)]
pub struct ProportionalValve {
    params: ValveParams,
    full: LagDiscretisation,
    half: LagDiscretisation,
    x: [f64; 2],
}

impl ProportionalValve {
    /// The stage at rest (zero lagged current), discretised for steps of `h_s`.
    pub fn new(p: &Params, h_s: f64) -> Self {
        let params = ValveParams::of(p);
        ProportionalValve {
            params,
            full: LagDiscretisation::new(params.wn_rad_s, params.zeta, h_s),
            half: LagDiscretisation::new(params.wn_rad_s, params.zeta, 0.5 * h_s),
            x: [0.0; 2],
        }
    }

    /// The static parameters.
    pub fn params(&self) -> &ValveParams {
        &self.params
    }

    /// Re-discretises the lag for steps of `h_s` if that is not the step it has.
    #[inline]
    pub fn set_step(&mut self, h_s: f64) {
        if h_s.to_bits() != self.full.h_s.to_bits() {
            self.full = LagDiscretisation::new(self.params.wn_rad_s, self.params.zeta, h_s);
            self.half = LagDiscretisation::new(self.params.wn_rad_s, self.params.zeta, 0.5 * h_s);
        }
    }

    /// The step the lag is discretised for, s.
    pub fn step_s(&self) -> f64 {
        self.full.h_s
    }

    /// Zero lagged current.
    pub fn reset(&mut self) {
        self.x = [0.0; 2];
    }

    /// The current fed to the lag, mA: the command plus the configured and the faulted null
    /// bias.
    #[inline(always)]
    pub fn command_ma(&self, current_ma: f64, faults: &PlantFaults) -> f64 {
        current_ma + self.params.null_bias_ma + faults.extra_null_bias_ma
    }

    /// The lagged current `Il`, mA.
    #[inline(always)]
    pub fn lagged_current_ma(&self) -> f64 {
        self.x[0]
    }

    /// The effective current (dead band and saturation applied) over the saturation current.
    #[inline(always)]
    pub fn opening(&self) -> f64 {
        let v = &self.params;
        v.opening_of_effective(v.effective_current_ma(self.x[0]))
    }

    /// The flow number of the lagged current now, m^3/s/sqrt(Pa).
    #[inline(always)]
    pub fn flow_number(&self, gain_factor: f64) -> f64 {
        self.params.flow_number(self.x[0], gain_factor)
    }

    /// Advances the lag one step with `ic_ma` held; returns the flow number at the step's
    /// end.
    #[inline(always)]
    pub fn advance(&mut self, ic_ma: f64, gain_factor: f64) -> f64 {
        self.x = self.full.advance(self.x, ic_ma);
        self.flow_number(gain_factor)
    }

    /// As [`ProportionalValve::advance`], and the opening after the step
    /// ([`ProportionalValve::opening`]): the dead band and saturation applied once for both.
    #[inline(always)]
    pub fn advance_with_opening(&mut self, ic_ma: f64, gain_factor: f64) -> (f64, f64) {
        self.x = self.full.advance(self.x, ic_ma);
        self.flow_number_and_opening(self.x[0], gain_factor)
    }

    /// The lag state `[Il, dIl/dt]` one step on with `ic_ma` held, not kept: the simplified
    /// model's common-case tick keeps it with [`ProportionalValve::keep_state`] once the tick
    /// is known to be its common case. The same bits as [`ProportionalValve::advance`] gives.
    #[inline(always)]
    pub fn state_after(&self, ic_ma: f64) -> [f64; 2] {
        self.full.advance(self.x, ic_ma)
    }

    /// Keeps `x` (from [`ProportionalValve::state_after`]) as the lag state.
    #[inline(always)]
    pub fn keep_state(&mut self, x: [f64; 2]) {
        self.x = x;
    }

    /// The flow number and the opening of the lagged current `lagged_ma`, as
    /// [`ProportionalValve::advance_with_opening`] gives them after its step.
    #[inline(always)]
    pub fn flow_number_and_opening(&self, lagged_ma: f64, gain_factor: f64) -> (f64, f64) {
        let v = &self.params;
        let eff = v.effective_current_ma(lagged_ma);
        (
            v.flow_number_of_effective(eff, gain_factor),
            v.opening_of_effective(eff),
        )
    }

    /// Advances the lag one step with `ic_ma` held; returns the flow numbers at the step's
    /// start, middle and end (the RK4 stage times).
    #[inline(always)]
    pub fn advance_with_midpoint(&mut self, ic_ma: f64, gain_factor: f64) -> [f64; 3] {
        let x_full = self.full.advance(self.x, ic_ma);
        let x_half = self.half.advance(self.x, ic_ma);
        let v = &self.params;
        let out = [
            v.flow_number(self.x[0], gain_factor),
            v.flow_number(x_half[0], gain_factor),
            v.flow_number(x_full[0], gain_factor),
        ];
        self.x = x_full;
        out
    }

    /// Advances the lag one step with `ic_ma` held; returns the flow number at the step's
    /// start (forward Euler's only stage).
    #[inline(always)]
    pub fn advance_from_start(&mut self, ic_ma: f64, gain_factor: f64) -> f64 {
        let fn0 = self.flow_number(gain_factor);
        self.x = self.full.advance(self.x, ic_ma);
        fn0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fine forward-Euler integration of the continuous lag as an independent check.
    fn fine(wn: f64, zeta: f64, h: f64, u: f64, x0: [f64; 2]) -> [f64; 2] {
        let n = 200_000;
        let dt = h / n as f64;
        let mut x = x0;
        for _ in 0..n {
            let d0 = x[1];
            let d1 = wn * wn * (u - x[0]) - 2.0 * zeta * wn * x[1];
            x = [x[0] + dt * d0, x[1] + dt * d1];
        }
        x
    }

    #[test]
    fn exact_discretisation_matches_fine_integration_all_damping_cases() {
        for zeta in [0.3, 0.7, 1.0, 1.8] {
            let d = LagDiscretisation::new(628.3, zeta, 1e-3);
            let x0 = [1.0, -50.0];
            let exact = d.advance(x0, 5.0);
            let num = fine(628.3, zeta, 1e-3, 5.0, x0);
            assert!(
                (exact[0] - num[0]).abs() < 1e-3,
                "zeta {zeta}: {exact:?} vs {num:?}"
            );
            assert!(
                (exact[1] - num[1]).abs() < 1.0,
                "zeta {zeta}: {exact:?} vs {num:?}"
            );
        }
    }

    #[test]
    fn unit_dc_gain() {
        let d = LagDiscretisation::new(628.3, 0.7, 1e-3);
        let mut x = [0.0, 0.0];
        for _ in 0..200 {
            x = d.advance(x, 7.0);
        }
        assert!((x[0] - 7.0).abs() < 1e-9 && x[1].abs() < 1e-6);
    }

    #[test]
    fn dead_band_and_saturation() {
        let v = ValveParams {
            wn_rad_s: 628.3,
            zeta: 0.7,
            i_max_ma: 12.0,
            deadband_ma: 0.1,
            fn_per_ma: 8.9e-9,
            null_bias_ma: 0.0,
        };
        assert_eq!(v.effective_current_ma(0.05), 0.0);
        assert_eq!(v.effective_current_ma(-0.1), 0.0);
        assert!((v.effective_current_ma(5.0) - 4.9).abs() < 1e-12);
        assert!((v.effective_current_ma(-5.0) + 4.9).abs() < 1e-12);
        assert_eq!(v.effective_current_ma(30.0), 12.0);
        assert_eq!(v.effective_current_ma(-30.0), -12.0);
        assert!((v.flow_number(10.1, 0.5) - 0.5 * 8.9e-9 * 10.0).abs() < 1e-20);
    }
}
