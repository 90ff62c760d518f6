//! Lines that carry pressure waves (seed 000, `../shared/design/seed-systems/000-pipeline-moc.md`):
//! the hydraulics kind `moc_lines`, in which the supply, head and rod lines are
//! method-of-characteristics (MOC) grids between the valve stage and the chambers.
//!
//! * [`grid`]: one line on a Courant-1 grid (`dx = a' h`, the wave speed adjusted to fit a
//!   whole number of reaches, bounded by `max_wave_speed_adjust`), implicit wall friction,
//!   the discrete vapour cavity model.
//! * [`boundary`]: the valve lands as monotone scalar roots at the line ends, the chamber
//!   and supply ends.
//! * [`assembly`]: [`LinesModel`], the actuator: valve stage, lines, lumped chambers and the
//!   rigid piston at substeps.
//! * [`scenarios`], [`streamline`], [`cyclic`]: the spec's scenarios M1-M7, M8 (the paper's
//!   streamline with the Eq. 26 throttle controller) and cyclic operation, as offline
//!   functions returning their figures.
//!
//! How the lines couple (the transmission-line choice of [`super`]): a line's physical delay
//! decouples its two ends, so each substep the line hands each end one characteristic
//! (`p + B Q = C_P` at the chamber, `p - B Q = C_M` at the valve) computed from the previous
//! substep, the lumped parts solve their end with it, and the line takes the end state back.
//! No global iteration; the chamber ODE sees `C_P` frozen over the substep.
//!
//! The lumped reference of the same actuator ([`lumped_reference_params`]) is the stiff
//! reference model with the dead volume `lumped_volume_m3` per side (port plus line), the
//! shadow model of this kind and the short-line limit the lines converge to.

pub mod assembly;
pub mod boundary;
pub mod cyclic;
pub mod grid;
pub mod scenarios;
pub mod streamline;

pub use assembly::{LineId, LinesModel};

use serde::{Deserialize, Serialize};

use super::Params;

/// Geometry of one line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineGeometry {
    /// Length, m.
    pub length_m: f64,
    /// Inner diameter, m.
    pub diameter_m: f64,
    /// Wave speed of this line (from `wave_speed_m_s`, or Korteweg from the wall), m/s.
    pub wave_speed_m_s: f64,
}

impl LineGeometry {
    /// Cross-section, m^2.
    pub fn area_m2(&self) -> f64 {
        std::f64::consts::PI * 0.25 * self.diameter_m * self.diameter_m
    }
}

/// Wall friction of the lines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LineFriction {
    /// None (the paper: under 1 % of the losses).
    None,
    /// Laminar (Hagen-Poiseuille), with the fluid's kinematic viscosity, m^2/s.
    Laminar {
        /// Kinematic viscosity, m^2/s.
        kinematic_viscosity_m2_s: f64,
    },
    /// Turbulent, `R = f rho dx Q |Q| / (2 D A^2)`, with the Darcy friction factor.
    Turbulent {
        /// Darcy friction factor, -.
        darcy_factor: f64,
    },
}

/// The parameters of the `moc_lines` hydraulics (`[lines]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinesParams {
    /// The supply line from the rail to the valve (`None`: the supply pressure at the valve).
    pub supply: Option<LineGeometry>,
    /// The head line from the valve to the head chamber.
    pub head: LineGeometry,
    /// The rod line from the valve to the rod chamber.
    pub rod: LineGeometry,
    /// Largest accepted relative wave-speed adjustment of the Courant-1 grid, -.
    pub max_wave_speed_adjust: f64,
    /// Wall friction.
    pub friction: LineFriction,
    /// Vapour pressure, Pa absolute.
    pub vapour_pressure_pa: f64,
    /// Dead volume per side of the lumped model of this actuator (port plus line), m^3.
    pub lumped_volume_m3: f64,
    /// Inlet loss coefficient `xi_sa` at both chamber ends (0: none), -.
    pub inlet_loss: f64,
}

/// Node updates (nodes times substeps) a tick may take: the lines' budget, chosen for about
/// 2 ns per node update on an idle core (half of a 1 ms tick). `cargo bench --bench moc`
/// measures the cost per reach per substep (docs/seed-moc.md); re-check it on the rig's
/// machine.
pub const MAX_NODE_UPDATES_PER_TICK: f64 = 2.5e5;

/// One planned line grid: reaches and adjusted wave speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPlan {
    /// Reaches `N`.
    pub reaches: usize,
    /// Adjusted wave speed `a' = L / (N h)`, m/s.
    pub wave_speed_m_s: f64,
    /// `a' / a - 1`.
    pub adjust: f64,
}

/// The grid of `g` at a substep `h_s`.
pub fn plan(g: &LineGeometry, h_s: f64) -> GridPlan {
    let (n, a) = grid::plan_grid(g.length_m, g.wave_speed_m_s, h_s);
    GridPlan {
        reaches: n,
        wave_speed_m_s: a,
        adjust: a / g.wave_speed_m_s - 1.0,
    }
}

impl LinesParams {
    /// The lines with their names, supply first when present.
    pub fn named(&self) -> impl Iterator<Item = (&'static str, &LineGeometry)> {
        self.supply
            .as_ref()
            .map(|g| ("supply", g))
            .into_iter()
            .chain([("head", &self.head), ("rod", &self.rod)])
    }

    /// Node updates per tick of `tick_s` at the substep `h_s`.
    pub fn node_updates_per_tick(&self, h_s: f64, tick_s: f64) -> f64 {
        let nodes: usize = self.named().map(|(_, g)| plan(g, h_s).reaches + 1).sum();
        nodes as f64 * (tick_s / h_s).round()
    }
}

/// The parameters of the lumped reference of an actuator with lines: the same actuator with
/// `lumped_volume_m3` of dead volume per side and no lines (the parameters unchanged without
/// lines).
pub fn lumped_reference_params(p: &Params) -> Params {
    let mut q = p.clone();
    if let Some(l) = q.lines.take() {
        q.pipe_volume_m3 = l.lumped_volume_m3;
    }
    q
}
