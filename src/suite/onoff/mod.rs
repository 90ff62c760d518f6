//! Suite `onoff`: the on/off valve actuator of seed 003 against its spec
//! (`003-onoff-pwm.md` section 6, scenarios S1-S7) and the paper's qualitative statements.
//!
//! Figures are compared with the spec's derived ones (RK4 at 10 us in the spec's scripts):
//! the suite runs the model at `simulation.substep_s` = 10 us for them ("a validation mode at
//! 10 us gives the reference trace", spec section 3), and separately checks the real-time
//! model (RK4 at 100 us) against a 1 us solution (10 us with `quick`). Tolerances are the
//! spec's: 1 % of the derived figure, 2 % where edges or stick/slip decide (final positions,
//! PWM velocities: 2 % of v_max; fluctuation `D`: 10 % or 2 um).

mod checks;
mod plot;
pub mod sim;

use super::{SuiteError, SuiteOptions, SuiteReport};

/// Runs the suite.
pub fn run(opts: &SuiteOptions) -> Result<SuiteReport, SuiteError> {
    std::fs::create_dir_all(&opts.out_dir)?;
    let mut r = SuiteReport::new(
        "onoff",
        "on/off solenoid valve actuator with in-plant PWM (seed 003), spec 003 section 6",
    );
    let p = sim::params_at(1e-5, &[])?;
    checks::s1(&mut r, &p)?;
    checks::s2(&mut r, &p)?;
    checks::s3(&mut r, &p);
    checks::s4(&mut r)?;
    checks::s5(&mut r, &p);
    checks::s6(&mut r, &p);
    checks::s7(&mut r, &p);
    checks::step_size(&mut r, opts.quick)?;
    r.plots.extend(plot::plots(&opts.out_dir, &p)?);
    r.notes.push(
        "M = 24.6 kg (1.9 kg actuator + 22.7 kg test load, an assumed reading, spec 1.1); the S2 \
         figures at 22.7 kg are checked too. The paper prints no figures: against it only the \
         qualitative statements are checked."
            .into(),
    );
    r.notes.push(
        "The paper's 'above 80 % duty the maximum velocity' is not reproduced, as the spec \
         says (S5): with these poppet times the valve always closes fully between pulses."
            .into(),
    );
    Ok(r)
}
