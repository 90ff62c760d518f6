//! Physical parameters of the actuator, shared by both models.
//!
//! These are the validated, typed values: [`crate::config`] builds them from a TOML file and
//! checks every rule before a model ever sees them. Field names carry their units.

use serde::{Deserialize, Serialize};

/// Which fixed-step integrator the reference model uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classic fourth-order Runge-Kutta (the default).
    Rk4,
    /// Forward (explicit) Euler: the form of the paper's Simulink reference.
    Euler,
    /// The linearly implicit Rosenbrock method ROS4 (L-stable, order 4) with the analytic
    /// Jacobian, stops and stick-slip events located inside the step: the stiff reference
    /// model only ([`crate::model::rosenbrock`]).
    Ros4,
}

impl Integrator {
    /// The name used in configuration files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Integrator::Rk4 => "rk4",
            Integrator::Euler => "euler",
            Integrator::Ros4 => "ros4",
        }
    }
}

/// The `ros4` integrator's step control (`[simulation.ros4]`): the step count of each tick is
/// chosen from the embedded third-order error estimate against these tolerances, between
/// `min_steps_per_tick` and `max_steps_per_tick` (see [`crate::model::rosenbrock`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ros4Settings {
    /// Local error allowed per step in the piston position, m.
    pub position_tol_m: f64,
    /// Local error allowed per step in each chamber pressure, Pa.
    pub pressure_tol_pa: f64,
    /// Local error allowed per step in the piston velocity, m/s.
    pub velocity_tol_m_s: f64,
    /// Fewest steps per tick (the largest step: `tick_s / min_steps_per_tick`).
    pub min_steps_per_tick: u32,
    /// Most steps per tick, rejected steps included (the worst case per tick is this plus
    /// two per located event, at most four events).
    pub max_steps_per_tick: u32,
}

impl Ros4Settings {
    /// Fixed `n` steps per tick: the step control never changes the count.
    pub fn fixed(n: u32) -> Self {
        Ros4Settings {
            min_steps_per_tick: n,
            max_steps_per_tick: n,
            ..Ros4Settings::default()
        }
    }
}

impl Default for Ros4Settings {
    fn default() -> Self {
        Ros4Settings {
            position_tol_m: 2e-8,
            pressure_tol_pa: 200.0,
            velocity_tol_m_s: 2e-5,
            min_steps_per_tick: 2,
            max_steps_per_tick: 16,
        }
    }
}

/// How the simplified model accounts for friction in its force balance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionCompensation {
    /// `L_eff = L + B*Va_prev + Fc*sign(Va_prev)` (the default, beyond the paper).
    PreviousVelocity,
    /// The paper's form: friction neglected, `L_eff = L`.
    Paper,
}

impl FrictionCompensation {
    /// The name used in configuration files.
    pub fn as_str(self) -> &'static str {
        match self {
            FrictionCompensation::PreviousVelocity => "previous_velocity",
            FrictionCompensation::Paper => "paper",
        }
    }
}

/// Supply and return pressures: constant, or looked up from the pump speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PumpCurve {
    /// Pump speed breakpoints, percent of rated speed, strictly increasing.
    pub speed_pct: Vec<f64>,
    /// Supply (servo) pressure at each breakpoint, Pa absolute.
    pub supply_pa: Vec<f64>,
    /// Return (low-pressure line) pressure at each breakpoint, Pa absolute.
    pub return_pa: Vec<f64>,
}

impl PumpCurve {
    /// Supply and return pressure at a pump speed (linear interpolation, held at the ends).
    pub fn pressures_at(&self, speed_pct: f64) -> (f64, f64) {
        (
            crate::table::interp(&self.speed_pct, &self.supply_pa, speed_pct),
            crate::table::interp(&self.speed_pct, &self.return_pa, speed_pct),
        )
    }
}

/// Every physical and numerical parameter of the plant (spec section 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Name of the parameter set (informative).
    pub name: String,
    /// Servo (supply) pressure at rated pump speed, Pa absolute.
    pub supply_pa: f64,
    /// Low-pressure return line, Pa absolute.
    pub return_pa: f64,
    /// Where external leakage goes, Pa absolute.
    pub ambient_pa: f64,
    /// Chamber pressures never fall below this, Pa absolute.
    pub pressure_floor_pa: f64,
    /// Optional pump-speed curve for supply and return pressures.
    pub pump: Option<PumpCurve>,
    /// Head-end piston area AH, m^2.
    pub area_head_m2: f64,
    /// Rod-end annulus area AR, m^2.
    pub area_rod_m2: f64,
    /// Full stroke Xmax, m.
    pub stroke_m: f64,
    /// Dead volume per side Vpw, m^3.
    pub pipe_volume_m3: f64,
    /// Moving mass M (piston, rod and linkage), kg.
    pub mass_kg: f64,
    /// Combined bulk modulus of fluid and pipework Kb, Pa.
    pub bulk_modulus_pa: f64,
    /// Fluid name (informative).
    pub fluid: String,
    /// Fluid density, kg/m^3 (informative: the models do not use it).
    pub density_kg_m3: f64,
    /// Viscous friction B, N s/m.
    pub viscous_n_s_per_m: f64,
    /// Kinetic Coulomb friction Fc, N.
    pub coulomb_n: f64,
    /// Breakaway (static) friction, N.
    pub static_n: f64,
    /// The valve stage's kind (`[valve] kind`; `proportional` when absent).
    #[serde(default)]
    pub valve_kind: super::ValveKind,
    /// The flapper-nozzle valve's parameters (`[ehsv]`, with `valve_kind = flapper_nozzle`) and
    /// thesis mode's jack (`[thesis]`).
    #[serde(default)]
    pub ehsv: Option<super::ehsv_thesis::EhsvSystem>,
    /// Servovalve natural frequency wn, rad/s.
    pub valve_wn_rad_s: f64,
    /// Servovalve damping ratio zeta.
    pub valve_zeta: f64,
    /// Current at full opening, mA.
    pub valve_i_max_ma: f64,
    /// Dead band half-width, mA.
    pub valve_deadband_ma: f64,
    /// Flow number gain, m^3/s/sqrt(Pa) per mA.
    pub valve_fn_per_ma: f64,
    /// Laminar transition pressure of `flow_sqrt`, Pa.
    pub valve_p_tr_pa: f64,
    /// Null bias added to the commanded current, mA.
    pub valve_null_bias_ma: f64,
    /// Cross-piston internal leakage coefficient c_il, m^3/(s Pa).
    pub leak_internal_m3_s_pa: f64,
    /// External leakage coefficient per chamber c_el, m^3/(s Pa).
    pub leak_external_m3_s_pa: f64,
    /// Stiff model step, s.
    pub reference_dt_s: f64,
    /// Real-time period and the simplified model's step, s.
    pub tick_s: f64,
    /// Integrator of the reference model.
    pub integrator: Integrator,
    /// The `ros4` integrator's step control (`reference_dt_s` is RK4's and Euler's step).
    #[serde(default)]
    pub ros4: Ros4Settings,
    /// Friction handling of the simplified model.
    pub friction_compensation: FrictionCompensation,
    /// Whether the simplified model solves the pressures with leakage (when leakage is non-zero).
    pub simplified_leakage: bool,
    /// Lines that carry pressure waves (`[lines]`, the `moc_lines` hydraulics, seed 000);
    /// `None`: no lines.
    #[serde(default)]
    pub lines: Option<super::lines::LinesParams>,
    /// The hydro-mechanical rudder servo's own parameters (`[rudder]`): when present the
    /// actuator is that servo ([`super::rudder`]), its loop closed by the lever linkage.
    #[serde(default)]
    pub rudder: Option<super::rudder::RudderParams>,
    /// The on/off valve actuator's own parameters (`[valve] kind = "on_off_pair"`, seed 003).
    #[serde(default)]
    pub onoff: Option<super::onoff::OnOffParams>,
}
