//! Suite `rudder`: the hydro-mechanical rudder servo of seed 001 against spec
//! `001-rudder-servo.md` section 7 (revision 2026-12-15): R0 the algebra, R1 the open-loop
//! spool step, R2 the paper's closed-loop step with the three fluids (default and `paper`
//! presets), R3 the surface-feedback stability regression, R4 simplified against reference,
//! R5 the stop; plus the load-time eigenvalues (spec 5, 6).
//!
//! Every spec figure is *derived* by the spec's author from the equations (the paper prints no
//! number); the tolerances are the spec's.

mod checks;
mod plot;
pub mod sim;

use super::{SuiteError, SuiteOptions, SuiteReport};

/// Runs the suite.
pub fn run(opts: &SuiteOptions) -> Result<SuiteReport, SuiteError> {
    std::fs::create_dir_all(&opts.out_dir)?;
    let mut r = SuiteReport::new(
        "rudder",
        "hydro-mechanical rudder servo (seed 001), spec 001-rudder-servo.md section 7",
    );
    checks::r0(&mut r)?;
    checks::modes(&mut r)?;
    checks::r1(&mut r, opts)?;
    let traces = checks::r2(&mut r, opts)?;
    checks::r3(&mut r, opts)?;
    checks::r4(&mut r)?;
    checks::r5(&mut r)?;
    let path = opts.out_dir.join("rudder-r2.svg");
    plot::r2(&path, &traces)?;
    r.plots.push(path);
    r.notes.push(
        "positions are from neutral (the plant reports them from the retracted end, +17.8 mm)"
            .into(),
    );
    r.notes.push(
        "assumed (not in the paper): w = 2.8e-4 m (paper preset 5e-5 m) and V_dead = 5e-6 m^3; \
         times scale about as 1/w"
            .into(),
    );
    Ok(r)
}
