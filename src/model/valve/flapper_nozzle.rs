//! The two-stage flapper-nozzle servovalve (`[valve] kind = "flapper_nozzle"`, the EHSV of
//! seed 004, after the Politecnico di Torino reference model; specification
//! `shared/design/seed-systems/004-flapper-nozzle-ehsv.md`, cited below as "spec").
//!
//! Signal chain (spec 2.1-2.2), with `u = 1 - K_intas` (pilot contamination):
//!
//! ```text
//! i_c = i_cmd + Ofs + n(t)              offset and band-limited noise, mA
//! i_h = play(i_c; hys)                  torque-motor hysteresis (play of half-width hys)
//! i_e = clamp(i_h, +-CorM)
//! MF XF'' + CF XF' + KF XF = GM i_e - KW (XF + XS),   |XF| <= XFM (inelastic stop)
//! CEQ XS' = ASV GPF u XF - FF_sv,   CEQ = CSV + ASV^2 GPF u_d / GQF,   |XS| <= XSM
//! Fn = fn_per_m * sign(XS) max(|XS| - x_lap, 0)
//! ```
//!
//! `FF_sv` is Borello's friction (spec 2.5) on the massless spool: it slides while the drive
//! `Fd = ASV GPF u XF` exceeds `FD` in the direction of motion, stops when it does not, and
//! breaks away when `|Fd| > FS`. `u_d` is `u` (`intas_on_damping = true`) or 1.
//!
//! Two forms, both deterministic and allocation-free:
//!
//! * **full** (the stiff pilot at substeps): flapper position and velocity and the spool
//!   position, classic RK4 at `substep_s` (10 us by default: the flapper mode is 901 Hz,
//!   `omega h` = 0.057, where RK4's amplitude and phase errors per step are below 1e-7; an
//!   explicit step at 1 ms is unstable, spec 5). The friction mode is decided at the start of
//!   each substep (the sign test runs at the integration step, spec 5) and held over it; the
//!   stops are applied after it. The reference model steps it once per reference substep.
//! * **reduced** (the 1 ms tick, spec 3): quasi-static flapper
//!   `XF = clamp((GM i_e - KW XS)/(KF + KW), +-XFM)`, so the sliding spool is first order
//!   with `tau_sv = CEQ (KF + KW)/(ASV GPF u KW)` towards `GM i_e/KW` shifted by the sliding
//!   friction, and slews at a constant rate while the flapper is on its stop: solved exactly
//!   over the tick (a slew segment, then the exponential). Its flow number is the one of the
//!   **tick-mean** spool position (the exact integral over the tick), which is what a
//!   tick-constant velocity law needs (spec 3, E6).
//!
//! [`FlapperNozzleValve::advance`] with a step longer than `substep_s` runs the reduced form
//! (`tick_form = "reduced"`, the default) or the full form at `round(h / substep_s)` substeps
//! (`tick_form = "substeps"`).
//!
//! Openings ([`FlapperNozzleValve::openings`]): `valve_opening_1` = `XS/XSM` (spool position
//! over its travel), `valve_opening_2` = `XF/XFM` (flapper position over its travel).

use serde::{Deserialize, Serialize};

use super::super::{sign0, Params, PlantFaults};

/// Which form runs at a step longer than the substep (`[ehsv] tick_form`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EhsvTickForm {
    /// The reduced model, exactly discretised at the step (spec 3).
    #[default]
    Reduced,
    /// The full first stage at `round(h / substep_s)` substeps.
    Substeps,
}

impl EhsvTickForm {
    /// The name used in configuration files.
    pub fn as_str(self) -> &'static str {
        match self {
            EhsvTickForm::Reduced => "reduced",
            EhsvTickForm::Substeps => "substeps",
        }
    }
}

/// The EHSV's parameters (`[ehsv]`, spec section 4). Validated by [`crate::config`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EhsvParams {
    /// Current saturation CorM, mA.
    pub cor_max_ma: f64,
    /// Hysteresis: the play's half-width hys, mA.
    pub hysteresis_ma: f64,
    /// Torque-motor offset Ofs (residual current), mA.
    pub offset_ma: f64,
    /// Band-limited noise rms, mA (0: off).
    pub noise_ma_rms: f64,
    /// Noise sample-and-hold time, s.
    pub noise_dt_s: f64,
    /// Noise generator seed.
    pub noise_seed: u64,
    /// Torque-motor gain GM (force at the nozzle per mA), N/mA.
    pub gm_n_per_ma: f64,
    /// Feedback-spring stiffness KW, N/m.
    pub kw_n_per_m: f64,
    /// Flapper hinge stiffness KF, N/m.
    pub kf_n_per_m: f64,
    /// Flapper equivalent mass MF, kg.
    pub mf_kg: f64,
    /// Flapper viscous damping CF, N s/m.
    pub cf_n_s_per_m: f64,
    /// Flapper stop XFM, m.
    pub xf_max_m: f64,
    /// Spool end area ASV, m^2.
    pub asv_m2: f64,
    /// Spool viscous damping CSV, N s/m.
    pub csv_n_s_per_m: f64,
    /// Flapper-nozzle pressure gain GPF, Pa/m.
    pub gpf_pa_per_m: f64,
    /// Flapper-nozzle flow gain GQF, (m^3/s)/m.
    pub gqf_m3_s_per_m: f64,
    /// Spool stop XSM, m.
    pub xs_max_m: f64,
    /// Pilot contamination K_intas, 0..=1 (configured; faults add to it).
    pub k_intas: f64,
    /// Whether contamination also lowers the hydraulic damping (`u_d = u`; spec 2.2).
    pub intas_on_damping: bool,
    /// Spool static friction FS_sv, N.
    pub spool_fs_n: f64,
    /// Spool dynamic friction FD_sv, N.
    pub spool_fd_n: f64,
    /// Spool lap x_lap, m.
    pub lap_m: f64,
    /// Flow number per metre of spool travel, m^3/s/sqrt(Pa)/m.
    pub fn_per_m: f64,
    /// Substep of the full form, s.
    pub substep_s: f64,
    /// The form at steps longer than the substep.
    pub tick_form: EhsvTickForm,
}

impl EhsvParams {
    /// The spec's defaults (section 4) for a supply difference `dp_pa` (`GPF = dp/XFM`).
    pub fn defaults(dp_pa: f64) -> Self {
        EhsvParams {
            cor_max_ma: 12.0,
            hysteresis_ma: 0.05,
            offset_ma: 0.0,
            noise_ma_rms: 0.0,
            noise_dt_s: 1e-3,
            noise_seed: 1,
            gm_n_per_ma: 0.025,
            kw_n_per_m: 1000.0,
            kf_n_per_m: 8800.0,
            mf_kg: 3.06e-4,
            cf_n_s_per_m: 2.08,
            xf_max_m: 6.0e-5,
            asv_m2: 1.35e-5,
            csv_n_s_per_m: 0.25,
            gpf_pa_per_m: dp_pa / 6.0e-5,
            gqf_m3_s_per_m: 0.069,
            xs_max_m: 3.0e-4,
            k_intas: 0.0,
            intas_on_damping: true,
            spool_fs_n: 0.20,
            spool_fd_n: 0.10,
            lap_m: 0.0,
            fn_per_m: 3.56e-4,
            substep_s: 1e-5,
            tick_form: EhsvTickForm::Reduced,
        }
    }

    /// The parameters of `p` (its `[ehsv]` section, or the defaults for its supply).
    pub fn of(p: &Params) -> Self {
        p.ehsv
            .map(|s| s.valve)
            .unwrap_or_else(|| EhsvParams::defaults(p.supply_pa - p.return_pa))
    }

    /// The static spool gain `GM/KW`, m/mA.
    pub fn static_gain_m_per_ma(&self) -> f64 {
        self.gm_n_per_ma / self.kw_n_per_m
    }

    /// The breakaway threshold from rest with no hysteresis, `FS (KF+KW)/(ASV GPF u GM)`, mA.
    pub fn threshold_ma(&self, k_intas: f64) -> f64 {
        let u = 1.0 - k_intas;
        self.spool_fs_n * (self.kf_n_per_m + self.kw_n_per_m)
            / (self.asv_m2 * self.gpf_pa_per_m * u * self.gm_n_per_ma)
    }

    /// The quasi-static spool time constant `tau_sv`, s, at contamination `k_intas`.
    pub fn tau_sv_s(&self, k_intas: f64) -> f64 {
        let c = Coeffs::new(self, k_intas);
        1.0 / c.rate
    }
}

/// The contamination-dependent coefficients of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Coeffs {
    /// `ASV GPF u`, N/m: spool drive per metre of flapper.
    drive: f64,
    /// CEQ, N s/m.
    ceq: f64,
    /// `1/tau_sv`, 1/s (quasi-static flapper).
    rate: f64,
}

impl Coeffs {
    fn new(e: &EhsvParams, k_intas: f64) -> Self {
        let u = (1.0 - k_intas).clamp(0.0, 1.0);
        let ud = if e.intas_on_damping { u } else { 1.0 };
        let ceq = e.csv_n_s_per_m + e.asv_m2 * e.asv_m2 * e.gpf_pa_per_m * ud / e.gqf_m3_s_per_m;
        let drive = e.asv_m2 * e.gpf_pa_per_m * u;
        let k = e.kw_n_per_m / (e.kf_n_per_m + e.kw_n_per_m);
        Coeffs {
            drive,
            ceq,
            rate: drive * k / ceq,
        }
    }
}

/// The spool's friction mode: stuck (0) or sliding (+1 / -1).
type SpoolMode = f64;

/// The flapper-nozzle valve stage: parameters, step data and state.
#[derive(Debug, Clone)]
pub struct FlapperNozzleValve {
    e: EhsvParams,
    /// The step of [`FlapperNozzleValve::advance`], s.
    h_s: f64,
    /// Substeps per step in the full form (1 at the substep; 0: the reduced form).
    substeps: u32,
    /// Whether the step was set for the full form whatever `tick_form` says
    /// ([`FlapperNozzleValve::set_step_full`], the reference model's).
    full_only: bool,
    /// The substep actually used, s.
    hs_s: f64,
    /// Elapsed time in nanoseconds (integer, for the noise samples).
    t_ns: u64,
    /// The play's output, mA (`None` until the first input).
    play: Option<f64>,
    /// Current after hysteresis and saturation, mA.
    i_e: f64,
    /// Flapper position, m.
    xf: f64,
    /// Flapper velocity, m/s.
    vf: f64,
    /// Spool position, m.
    xs: f64,
    /// Spool friction mode.
    mode: SpoolMode,
    /// The spool position the last step's flow number was taken at, m.
    xs_flow: f64,
    /// The spool position at the middle of the last step, m: the substeps' own value there
    /// (the mean of the two either side of it for an odd count), the mean of the step's ends
    /// in the reduced form.
    xs_mid: f64,
}

impl FlapperNozzleValve {
    /// The stage at rest, for steps of `h_s`.
    pub fn new(p: &Params, h_s: f64) -> Self {
        Self::with_params(EhsvParams::of(p), h_s)
    }

    /// The stage at rest with parameters `e`, for steps of `h_s`.
    pub fn with_params(e: EhsvParams, h_s: f64) -> Self {
        let mut v = FlapperNozzleValve {
            e,
            h_s: f64::NAN,
            substeps: 1,
            full_only: false,
            hs_s: e.substep_s,
            t_ns: 0,
            play: None,
            i_e: 0.0,
            xf: 0.0,
            vf: 0.0,
            xs: 0.0,
            mode: 0.0,
            xs_flow: 0.0,
            xs_mid: 0.0,
        };
        v.set_step(h_s);
        v
    }

    /// The parameters.
    pub fn params(&self) -> &EhsvParams {
        &self.e
    }

    /// Prepares for steps of `h_s` in the form `tick_form` chooses (does nothing if it has
    /// that step).
    #[inline]
    pub fn set_step(&mut self, h_s: f64) {
        self.set_step_in(h_s, false);
    }

    /// Prepares for steps of `h_s` in the full form at `round(h_s / substep_s)` substeps,
    /// whatever `tick_form` says: the reference model's valve, which is the full stage at any
    /// integrator step (`tick_form` is the simplified model's choice at the tick).
    #[inline]
    pub fn set_step_full(&mut self, h_s: f64) {
        self.set_step_in(h_s, true);
    }

    fn set_step_in(&mut self, h_s: f64, full_only: bool) {
        if h_s.to_bits() == self.h_s.to_bits() && full_only == self.full_only {
            return;
        }
        self.h_s = h_s;
        self.full_only = full_only;
        let n = (h_s / self.e.substep_s).round().max(1.0);
        if n > 1.0 && self.e.tick_form == EhsvTickForm::Reduced && !full_only {
            self.substeps = 0;
            self.hs_s = h_s;
        } else {
            self.substeps = n as u32;
            self.hs_s = h_s / n;
        }
    }

    /// Whether steps run the reduced form.
    pub fn is_reduced(&self) -> bool {
        self.substeps == 0
    }

    /// Back to rest: centred flapper and spool, spool stuck, the play waiting for its first
    /// input, the noise clock at 0.
    pub fn reset(&mut self) {
        (self.t_ns, self.play, self.i_e) = (0, None, 0.0);
        (self.xf, self.vf, self.xs, self.mode, self.xs_flow) = (0.0, 0.0, 0.0, 0.0, 0.0);
        self.xs_mid = 0.0;
    }

    /// Sets the state directly (tests and scenarios starting off-centre): spool at `xs_m`
    /// at rest, the flapper at its quasi-static position for the current `i_ma` held, the
    /// play at `i_ma`.
    pub fn set_rest_state(&mut self, xs_m: f64, i_ma: f64) {
        self.reset();
        let e = &self.e;
        self.play = Some(i_ma);
        self.i_e = i_ma.clamp(-e.cor_max_ma, e.cor_max_ma);
        self.xs = xs_m;
        self.xs_flow = xs_m;
        let xf = (e.gm_n_per_ma * self.i_e - e.kw_n_per_m * xs_m) / (e.kf_n_per_m + e.kw_n_per_m);
        self.xf = xf.clamp(-e.xf_max_m, e.xf_max_m);
    }

    /// The command as the stage sees it, `i_cmd + Ofs + null-bias fault`, mA (noise is added
    /// in the step, at its own sample times).
    #[inline(always)]
    pub fn command_ma(&self, current_ma: f64, faults: &PlantFaults) -> f64 {
        current_ma + self.e.offset_ma + faults.extra_null_bias_ma
    }

    /// The current after hysteresis and saturation, `i_e`, mA.
    #[inline(always)]
    pub fn effective_current_ma(&self) -> f64 {
        self.i_e
    }

    /// Spool position XS, m.
    pub fn spool_m(&self) -> f64 {
        self.xs
    }

    /// Flapper position XF, m.
    pub fn flapper_m(&self) -> f64 {
        self.xf
    }

    /// Whether the spool is stuck (friction holds it).
    pub fn spool_stuck(&self) -> bool {
        self.mode == 0.0
    }

    /// The spool position of the last step's flow number (the tick mean in the reduced
    /// form, the end of the step in the full form), m.
    pub fn spool_flow_m(&self) -> f64 {
        self.xs_flow
    }

    /// `[XS/XSM, XF/XFM]`.
    #[inline(always)]
    pub fn openings(&self) -> [f64; 2] {
        [self.xs / self.e.xs_max_m, self.xf / self.e.xf_max_m]
    }

    /// The flow number of a spool position (lap and the gain-loss fault applied).
    #[inline(always)]
    pub fn flow_number_at(&self, xs_m: f64, gain_factor: f64) -> f64 {
        let eff = (xs_m.abs() - self.e.lap_m).max(0.0);
        self.e.fn_per_m * gain_factor * sign0(xs_m) * eff
    }

    /// The flow number now (of the last step's flow position), m^3/s/sqrt(Pa).
    #[inline(always)]
    pub fn flow_number(&self, faults: &PlantFaults) -> f64 {
        self.flow_number_at(self.xs_flow, faults.valve_gain_factor)
    }

    /// The contamination of the step: configured plus faulted, within [0, 1].
    #[inline(always)]
    fn k_intas(&self, f: &PlantFaults) -> f64 {
        (self.e.k_intas + f.pilot_contamination).clamp(0.0, 1.0)
    }

    /// The torque-motor current for the step starting now: noise, play, saturation.
    #[inline]
    fn current_in(&mut self, cmd_ma: f64, f: &PlantFaults) -> f64 {
        let e = &self.e;
        let rms = (e.noise_ma_rms * e.noise_ma_rms + f.tm_noise_ma_rms * f.tm_noise_ma_rms).sqrt();
        let noise = if rms > 0.0 {
            let dt_ns = ((e.noise_dt_s * 1e9).round() as u64).max(1);
            rms * crate::faults::gaussian(e.noise_seed, self.t_ns / dt_ns)
        } else {
            0.0
        };
        let ic = cmd_ma + noise;
        let hys = e.hysteresis_ma + f.extra_hysteresis_ma;
        let y = self.play.unwrap_or(ic);
        let y = if ic - y > hys {
            ic - hys
        } else if y - ic > hys {
            ic + hys
        } else {
            y
        };
        self.play = Some(y);
        y.clamp(-e.cor_max_ma, e.cor_max_ma)
    }

    /// One step of `h_s` (the one given to [`FlapperNozzleValve::set_step`]) with `cmd_ma`
    /// (from [`FlapperNozzleValve::command_ma`]) held; the spool positions at the step's
    /// start and end and the one its flow number is taken at.
    #[inline]
    pub fn step(&mut self, cmd_ma: f64, f: &PlantFaults) -> [f64; 3] {
        let xs0 = self.xs;
        self.i_e = self.current_in(cmd_ma, f);
        let c = Coeffs::new(&self.e, self.k_intas(f));
        let xs_flow = if self.substeps == 0 {
            let xs = self.reduced_step(&c, self.hs_s);
            self.xs_mid = 0.5 * (xs0 + self.xs);
            xs
        } else {
            // the middle: after substep n/2 (even n), between n/2 and n/2 + 1 (odd n)
            let (lo, hi) = (self.substeps / 2, self.substeps.div_ceil(2));
            let mut xs_lo = xs0;
            for k in 1..=self.substeps {
                self.full_substep(&c, self.hs_s);
                if k == lo {
                    xs_lo = self.xs;
                }
                if k == hi {
                    self.xs_mid = 0.5 * (xs_lo + self.xs);
                }
            }
            self.xs
        };
        self.t_ns += (self.h_s * 1e9).round() as u64;
        self.xs_flow = xs_flow;
        [xs0, self.xs, xs_flow]
    }

    /// One step; the flow number at its end (the tick mean in the reduced form).
    #[inline(always)]
    pub fn advance(&mut self, cmd_ma: f64, f: &PlantFaults) -> f64 {
        self.step(cmd_ma, f);
        self.flow_number(f)
    }

    /// One step; the flow numbers at its start, middle and end (the RK4 stage times; the
    /// middle from the substeps' spool position there, or the mean of the two either side
    /// of it, the spool being first order and smooth over a substep).
    #[inline(always)]
    pub fn advance_with_midpoint(&mut self, cmd_ma: f64, f: &PlantFaults) -> [f64; 3] {
        let [a, b, _] = self.step(cmd_ma, f);
        let g = f.valve_gain_factor;
        [
            self.flow_number_at(a, g),
            self.flow_number_at(self.xs_mid, g),
            self.flow_number_at(b, g),
        ]
    }

    /// One step; the flow number at its start.
    #[inline(always)]
    pub fn advance_from_start(&mut self, cmd_ma: f64, f: &PlantFaults) -> f64 {
        let [a, _, _] = self.step(cmd_ma, f);
        self.flow_number_at(a, f.valve_gain_factor)
    }

    /// Borello's mode of the massless spool for a drive force `fd` (spec 2.5).
    #[inline(always)]
    fn spool_mode(&self, fd: f64) -> SpoolMode {
        let e = &self.e;
        if self.mode != 0.0 && fd * self.mode > e.spool_fd_n {
            self.mode
        } else if fd.abs() > e.spool_fs_n {
            sign0(fd)
        } else {
            0.0
        }
    }

    /// The spool velocity for flapper `xf` in mode `m` (never against the mode's sign).
    #[inline(always)]
    fn spool_rate(&self, c: &Coeffs, xf: f64, m: SpoolMode) -> f64 {
        if m == 0.0 {
            return 0.0;
        }
        let v = (c.drive * xf - self.e.spool_fd_n * m) / c.ceq;
        if v * m > 0.0 {
            v
        } else {
            0.0
        }
    }

    /// The derivatives `[XF', VF', XS']` of the full first stage in mode `m`.
    #[inline(always)]
    fn deriv(&self, c: &Coeffs, s: [f64; 3], m: SpoolMode) -> [f64; 3] {
        let e = &self.e;
        let force = e.gm_n_per_ma * self.i_e
            - e.kw_n_per_m * (s[0] + s[2])
            - e.kf_n_per_m * s[0]
            - e.cf_n_s_per_m * s[1];
        [s[1], force / e.mf_kg, self.spool_rate(c, s[0], m)]
    }

    /// One RK4 substep of the full form, then the stops.
    #[inline]
    fn full_substep(&mut self, c: &Coeffs, h: f64) {
        let e = self.e;
        self.mode = self.spool_mode(c.drive * self.xf);
        let m = self.mode;
        let s0 = [self.xf, self.vf, self.xs];
        let add =
            |s: [f64; 3], k: [f64; 3], a: f64| [s[0] + a * k[0], s[1] + a * k[1], s[2] + a * k[2]];
        let k1 = self.deriv(c, s0, m);
        let k2 = self.deriv(c, add(s0, k1, 0.5 * h), m);
        let k3 = self.deriv(c, add(s0, k2, 0.5 * h), m);
        let k4 = self.deriv(c, add(s0, k3, h), m);
        let mut s = [0.0; 3];
        for i in 0..3 {
            s[i] = s0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        if s[0].abs() >= e.xf_max_m {
            s[0] = s[0].clamp(-e.xf_max_m, e.xf_max_m);
            if s[1] * s[0] > 0.0 {
                s[1] = 0.0; // inelastic stop (spec 2.1)
            }
        }
        if s[2].abs() >= e.xs_max_m {
            s[2] = s[2].clamp(-e.xs_max_m, e.xs_max_m);
        }
        (self.xf, self.vf, self.xs) = (s[0], s[1], s[2]);
    }

    /// The quasi-static flapper for spool `xs`, unclamped, m.
    #[inline(always)]
    fn xf_qs(&self, xs: f64) -> f64 {
        let e = &self.e;
        (e.gm_n_per_ma * self.i_e - e.kw_n_per_m * xs) / (e.kf_n_per_m + e.kw_n_per_m)
    }

    /// One step of the reduced form (exact over `h`); returns the mean spool position.
    #[inline]
    fn reduced_step(&mut self, c: &Coeffs, h: f64) -> f64 {
        let e = self.e;
        let xs0 = self.xs;
        self.mode = self.spool_mode(c.drive * self.xf_qs(xs0).clamp(-e.xf_max_m, e.xf_max_m));
        let m = self.mode;
        if m == 0.0 || c.drive <= 0.0 {
            self.mode = 0.0;
            self.xf = self.xf_qs(xs0).clamp(-e.xf_max_m, e.xf_max_m);
            self.vf = 0.0;
            return xs0;
        }
        let kfw = e.kf_n_per_m + e.kw_n_per_m;
        // sliding target: the friction offset behind the static position
        let target = e.gm_n_per_ma * self.i_e / e.kw_n_per_m
            - m * e.spool_fd_n * kfw / (c.drive * e.kw_n_per_m);
        let (mut xs, mut t, mut integral) = (xs0, 0.0, 0.0);
        // slew while the flapper is on its stop
        let xf0 = self.xf_qs(xs);
        if xf0.abs() > e.xf_max_m {
            let sf = sign0(xf0);
            let rate = (c.drive * e.xf_max_m * sf - e.spool_fd_n * m) / c.ceq;
            // the spool position where the flapper leaves the stop
            let xb = (e.gm_n_per_ma * self.i_e - sf * e.xf_max_m * kfw) / e.kw_n_per_m;
            let tb = if rate * m > 0.0 {
                (xb - xs) / rate
            } else {
                f64::INFINITY
            };
            let ts = tb.clamp(0.0, h);
            integral += xs * ts + 0.5 * rate * ts * ts;
            xs += rate * ts;
            t = ts;
        }
        if t < h && (target - xs) * m > 0.0 {
            let r = h - t;
            let decay = (-c.rate * r).exp();
            integral += target * r + (xs - target) * (1.0 - decay) / c.rate;
            xs = target + (xs - target) * decay;
        } else if t < h {
            integral += xs * (h - t);
            self.mode = 0.0; // the target is behind: the spool stops
        }
        let xs = xs.clamp(-e.xs_max_m, e.xs_max_m);
        self.xs = xs;
        self.xf = self.xf_qs(xs).clamp(-e.xf_max_m, e.xf_max_m);
        self.vf = 0.0;
        (integral / h).clamp(-e.xs_max_m, e.xs_max_m)
    }
}
