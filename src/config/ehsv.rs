//! `[ehsv]` and `[thesis]`: the flapper-nozzle servovalve of seed 004 and its thesis-mode jack
//! (spec `004-flapper-nozzle-ehsv.md` section 4; every rule there is checked here).
//!
//! `[ehsv]` is required when `valve.kind = "flapper_nozzle"` and refused otherwise; `[thesis]`
//! needs `[ehsv]` and selects thesis mode (its own plant, [`crate::model::ehsv_thesis`]).

use serde::{Deserialize, Serialize};

use super::de::{Check, Ctx};
use super::ConfigError;
use crate::model::ehsv_thesis::{EhsvSystem, ThesisParams};
use crate::model::valve::flapper_nozzle::{EhsvParams, EhsvTickForm};
use crate::model::ValveKind;

/// `[ehsv]`: every key required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EhsvSection {
    /// CorM, mA.
    pub cor_max_ma: f64,
    /// hys (play half-width), mA.
    pub hysteresis_ma: f64,
    /// Ofs, mA.
    pub offset_ma: f64,
    /// Noise rms, mA.
    pub noise_ma_rms: f64,
    /// Noise hold time, s.
    pub noise_dt_s: f64,
    /// Noise seed.
    pub noise_seed: u64,
    /// GM, N/mA.
    pub gm_n_per_ma: f64,
    /// KW, N/m.
    pub kw_n_per_m: f64,
    /// KF, N/m.
    pub kf_n_per_m: f64,
    /// MF, kg.
    pub mf_kg: f64,
    /// CF, N s/m.
    pub cf_n_s_per_m: f64,
    /// XFM, m.
    pub xf_max_m: f64,
    /// ASV, m^2.
    pub asv_m2: f64,
    /// MSV, kg (only 0 is implemented).
    pub msv_kg: f64,
    /// CSV, N s/m.
    pub csv_n_s_per_m: f64,
    /// GPF, Pa/m.
    pub gpf_pa_per_m: f64,
    /// GQF, (m^3/s)/m.
    pub gqf_m3_s_per_m: f64,
    /// XSM, m.
    pub xs_max_m: f64,
    /// K_intas.
    pub k_intas: f64,
    /// Contamination on the damping too.
    pub intas_on_damping: bool,
    /// FS_sv, N.
    pub spool_fs_n: f64,
    /// FD_sv, N.
    pub spool_fd_n: f64,
    /// x_lap, m.
    pub lap_m: f64,
    /// Flow number per metre of spool, m^3/s/sqrt(Pa)/m.
    pub fn_per_m: f64,
    /// Full-form substep, s.
    pub substep_s: f64,
    /// Form at the tick.
    pub tick_form: EhsvTickForm,
}

/// `[thesis]`: every key required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThesisSection {
    /// PSR, Pa.
    pub psr_pa: f64,
    /// AJ, m^2.
    pub aj_m2: f64,
    /// GQ, (m^3/s)/m.
    pub gq_m3_s_per_m: f64,
    /// XSS, m.
    pub xss_m: f64,
    /// CL_k, m^3/(s Pa).
    pub clk_m3_s_pa: f64,
    /// MJ, kg.
    pub mj_kg: f64,
    /// CJ, N s/m.
    pub cj_n_s_per_m: f64,
    /// FS_J, N.
    pub fsj_n: f64,
    /// FD_J, N.
    pub fdj_n: f64,
}

/// `x` in `[lo, hi)`.
fn below(c: &Check<'_>, key: &str, x: f64, hi: f64, what: &str) -> Result<f64, ConfigError> {
    if x >= hi {
        return Err(c.invalid(key, x, format!("must be < {what} ({hi})")));
    }
    Ok(x)
}

impl EhsvSection {
    fn resolve(&self, c: Check<'_>, tick_s: f64) -> Result<EhsvParams, ConfigError> {
        let cor = c.positive("cor_max_ma", self.cor_max_ma)?;
        let hys = c.non_negative("hysteresis_ma", self.hysteresis_ma)?;
        below(&c, "hysteresis_ma", hys, cor, "ehsv.cor_max_ma")?;
        if self.offset_ma.abs() >= cor {
            return Err(c.invalid(
                "offset_ma",
                self.offset_ma,
                format!("must be within +-ehsv.cor_max_ma ({cor})"),
            ));
        }
        if self.msv_kg != 0.0 {
            return Err(c.invalid(
                "msv_kg",
                self.msv_kg,
                "only 0 is implemented (the massless spool of the thesis, spec 2.2 and 5)",
            ));
        }
        let xfm = c.positive("xf_max_m", self.xf_max_m)?;
        let xsm = c.positive("xs_max_m", self.xs_max_m)?;
        let k = self.k_intas;
        if !(0.0..=1.0).contains(&k) {
            return Err(c.invalid("k_intas", k, "must be in [0, 1]"));
        }
        let fs = c.non_negative("spool_fs_n", self.spool_fs_n)?;
        let fd = c.non_negative("spool_fd_n", self.spool_fd_n)?;
        if fd > fs {
            return Err(c.invalid(
                "spool_fd_n",
                fd,
                format!("must be <= ehsv.spool_fs_n ({fs})"),
            ));
        }
        let lap = c.non_negative("lap_m", self.lap_m)?;
        below(&c, "lap_m", lap, xsm, "ehsv.xs_max_m")?;
        let h = c.positive("substep_s", self.substep_s)?;
        let n = tick_s / h;
        if h > tick_s || (n - n.round()).abs() > 1e-9 * n {
            return Err(c.invalid(
                "substep_s",
                h,
                format!("must divide simulation.tick_s ({tick_s}) into a whole number of substeps"),
            ));
        }
        let e = EhsvParams {
            cor_max_ma: cor,
            hysteresis_ma: hys,
            offset_ma: self.offset_ma,
            noise_ma_rms: c.non_negative("noise_ma_rms", self.noise_ma_rms)?,
            noise_dt_s: c.positive("noise_dt_s", self.noise_dt_s)?,
            noise_seed: self.noise_seed,
            gm_n_per_ma: c.positive("gm_n_per_ma", self.gm_n_per_ma)?,
            kw_n_per_m: c.positive("kw_n_per_m", self.kw_n_per_m)?,
            kf_n_per_m: c.non_negative("kf_n_per_m", self.kf_n_per_m)?,
            mf_kg: c.positive("mf_kg", self.mf_kg)?,
            cf_n_s_per_m: c.non_negative("cf_n_s_per_m", self.cf_n_s_per_m)?,
            xf_max_m: xfm,
            asv_m2: c.positive("asv_m2", self.asv_m2)?,
            csv_n_s_per_m: c.non_negative("csv_n_s_per_m", self.csv_n_s_per_m)?,
            gpf_pa_per_m: c.positive("gpf_pa_per_m", self.gpf_pa_per_m)?,
            gqf_m3_s_per_m: c.positive("gqf_m3_s_per_m", self.gqf_m3_s_per_m)?,
            xs_max_m: xsm,
            k_intas: k,
            intas_on_damping: self.intas_on_damping,
            spool_fs_n: fs,
            spool_fd_n: fd,
            lap_m: lap,
            fn_per_m: c.positive("fn_per_m", self.fn_per_m)?,
            substep_s: h,
            tick_form: self.tick_form,
        };
        check_flapper_step(&c, &e)?;
        Ok(e)
    }

    /// The section that resolves to `e`.
    pub fn of(e: &EhsvParams) -> Self {
        EhsvSection {
            cor_max_ma: e.cor_max_ma,
            hysteresis_ma: e.hysteresis_ma,
            offset_ma: e.offset_ma,
            noise_ma_rms: e.noise_ma_rms,
            noise_dt_s: e.noise_dt_s,
            noise_seed: e.noise_seed,
            gm_n_per_ma: e.gm_n_per_ma,
            kw_n_per_m: e.kw_n_per_m,
            kf_n_per_m: e.kf_n_per_m,
            mf_kg: e.mf_kg,
            cf_n_s_per_m: e.cf_n_s_per_m,
            xf_max_m: e.xf_max_m,
            asv_m2: e.asv_m2,
            msv_kg: 0.0,
            csv_n_s_per_m: e.csv_n_s_per_m,
            gpf_pa_per_m: e.gpf_pa_per_m,
            gqf_m3_s_per_m: e.gqf_m3_s_per_m,
            xs_max_m: e.xs_max_m,
            k_intas: e.k_intas,
            intas_on_damping: e.intas_on_damping,
            spool_fs_n: e.spool_fs_n,
            spool_fd_n: e.spool_fd_n,
            lap_m: e.lap_m,
            fn_per_m: e.fn_per_m,
            substep_s: e.substep_s,
            tick_form: e.tick_form,
        }
    }
}

/// Largest `omega h` of the flapper mode accepted for RK4 (spec 5: 0.057 at the default
/// 10 us). RK4 is stable to `omega h` = 2.8 on an undamped mode; 0.5 keeps its phase error
/// per step below 1e-3 rad and the small-signal response within 0.1 %.
pub const MAX_FLAPPER_OMEGA_H: f64 = 0.5;

/// The substep must resolve the flapper mode `sqrt((KF + KW)/MF)`.
fn check_flapper_step(c: &Check<'_>, e: &EhsvParams) -> Result<(), ConfigError> {
    let omega = ((e.kf_n_per_m + e.kw_n_per_m) / e.mf_kg).sqrt();
    let damp = e.cf_n_s_per_m / e.mf_kg;
    let wh = omega.max(damp) * e.substep_s;
    if wh > MAX_FLAPPER_OMEGA_H {
        return Err(c.invalid(
            "substep_s",
            e.substep_s,
            format!(
                "too long for the flapper mode ({omega:.0} rad/s, damping rate {damp:.0} 1/s): \
                 must be <= {:e} s (omega*h <= {MAX_FLAPPER_OMEGA_H})",
                MAX_FLAPPER_OMEGA_H / omega.max(damp)
            ),
        ));
    }
    Ok(())
}

impl ThesisSection {
    fn resolve(&self, c: Check<'_>, e: &EhsvParams) -> Result<ThesisParams, ConfigError> {
        let xss = c.positive("xss_m", self.xss_m)?;
        below(&c, "xss_m", xss, e.xs_max_m, "ehsv.xs_max_m")?;
        let fs = c.non_negative("fsj_n", self.fsj_n)?;
        let fd = c.non_negative("fdj_n", self.fdj_n)?;
        if fd > fs {
            return Err(c.invalid("fdj_n", fd, format!("must be <= thesis.fsj_n ({fs})")));
        }
        Ok(ThesisParams {
            psr_pa: c.positive("psr_pa", self.psr_pa)?,
            aj_m2: c.positive("aj_m2", self.aj_m2)?,
            gq_m3_s_per_m: c.positive("gq_m3_s_per_m", self.gq_m3_s_per_m)?,
            xss_m: xss,
            clk_m3_s_pa: c.non_negative("clk_m3_s_pa", self.clk_m3_s_pa)?,
            mj_kg: c.positive("mj_kg", self.mj_kg)?,
            cj_n_s_per_m: c.non_negative("cj_n_s_per_m", self.cj_n_s_per_m)?,
            fsj_n: fs,
            fdj_n: fd,
        })
    }

    /// The section that resolves to `t`.
    pub fn of(t: &ThesisParams) -> Self {
        ThesisSection {
            psr_pa: t.psr_pa,
            aj_m2: t.aj_m2,
            gq_m3_s_per_m: t.gq_m3_s_per_m,
            xss_m: t.xss_m,
            clk_m3_s_pa: t.clk_m3_s_pa,
            mj_kg: t.mj_kg,
            cj_n_s_per_m: t.cj_n_s_per_m,
            fsj_n: t.fsj_n,
            fdj_n: t.fdj_n,
        }
    }
}

/// Resolves `[ehsv]` and `[thesis]` for a file whose valve kind is `kind` and tick `tick_s`.
pub fn resolve(
    ctx: &Ctx<'_>,
    kind: ValveKind,
    ehsv: &Option<EhsvSection>,
    thesis: &Option<ThesisSection>,
    tick_s: f64,
) -> Result<Option<EhsvSystem>, ConfigError> {
    let fnz = kind == ValveKind::FlapperNozzle;
    match (ehsv, fnz) {
        (None, false) => {
            if thesis.is_some() {
                return Err(ctx.invalid(
                    "thesis",
                    "[thesis]",
                    "needs valve.kind = \"flapper_nozzle\" and an [ehsv] section",
                ));
            }
            Ok(None)
        }
        (None, true) => Err(ConfigError::MissingKey {
            file: ctx.file.to_string(),
            key: "ehsv".into(),
            expected: "an [ehsv] section (valve.kind = \"flapper_nozzle\")",
        }),
        (Some(_), false) => Err(ctx.invalid(
            "valve.kind",
            kind.as_str(),
            "an [ehsv] section needs valve.kind = \"flapper_nozzle\"",
        )),
        (Some(s), true) => {
            let valve = s.resolve(ctx.section("ehsv"), tick_s)?;
            let thesis = match thesis {
                None => None,
                Some(t) => Some(t.resolve(ctx.section("thesis"), &valve)?),
            };
            Ok(Some(EhsvSystem { valve, thesis }))
        }
    }
}
