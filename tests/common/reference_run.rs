//! The stiff reference model through a scenario, for the accuracy tests of its integrators
//! (stiff_integrator.rs, ehsv_reference_step.rs; included with `#[path]`): the product's own
//! [`scenario::run`] drives it (the scenario's inputs, its P/PI controller, the validity check
//! of every tick), and a [`Plant`] wrapper around the model notes what those tests leave out of
//! their comparison: the ticks with an event, and `ros4`'s steps per tick.
#![allow(dead_code)]

use ehas_hil::config::HilConfig;
use ehas_hil::model::{
    InitialState, ModelKind, Params, Plant, PlantFaults, PlantInputs, PlantOutputs, ReferenceModel,
};
use ehas_hil::scenario::{self, Scenario, Trace};

/// How each tick of the reference model is stepped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stepping {
    /// One model step a tick (the model substeps at its `reference_dt_s`); an event is a
    /// located one (`ros4`) or a stop or stick/slip switch between two ticks.
    Tick,
    /// Every tick stepped as ticks of `reference_dt_s`, so that a stop or stick/slip switch
    /// inside a tick is seen; `ros4`'s steps are not counted.
    Fine,
}

/// A run: the trace at the ticks, and for each row whether an event happened in the tick that
/// ended there.
pub struct Run {
    /// The scenario's trace (the initial row, then one row per tick).
    pub trace: Trace,
    /// Per row: an event in the tick that ended there (`false` for the initial row).
    pub events: Vec<bool>,
    /// `ros4`'s steps per tick (empty with [`Stepping::Fine`], 0s for the explicit
    /// integrators).
    pub steps: Vec<u32>,
}

impl Run {
    /// Mean and most `ros4` steps per tick.
    pub fn steps_mean_max(&self) -> (f64, u32) {
        let n = self.steps.len().max(1) as f64;
        let sum: u32 = self.steps.iter().sum();
        (
            sum as f64 / n,
            self.steps.iter().copied().max().unwrap_or(0),
        )
    }
}

/// Runs the reference model with the first actuator's parameters `p` (its integrator, step
/// and step control) through `sc` on the plant `c`, every tick stepped as `stepping` says.
pub fn run(c: &HilConfig, sc: &Scenario, p: &Params, stepping: Stepping) -> Run {
    let mut c = c.clone();
    c.actuators[0].params = p.clone();
    let mut probe = Probe {
        model: ReferenceModel::new(p),
        fine_steps: match stepping {
            Stepping::Tick => None,
            Stepping::Fine => Some((p.tick_s / p.reference_dt_s).round() as usize),
        },
        last: PlantOutputs::default(),
        events: vec![false],
        steps: Vec::new(),
    };
    let trace = scenario::run(
        &mut probe,
        ModelKind::Reference,
        "reference",
        &c,
        sc,
        &mut |_, _| {},
    )
    .unwrap_or_else(|e| panic!("{}: {e}", sc.name));
    Run {
        trace,
        events: probe.events,
        steps: probe.steps,
    }
}

/// A stop or a stick/slip switch between two outputs.
pub fn switched(a: &PlantOutputs, b: &PlantOutputs) -> bool {
    a.at_retract_stop != b.at_retract_stop
        || a.at_extend_stop != b.at_extend_stop
        || (a.velocity_m_s == 0.0) != (b.velocity_m_s == 0.0)
}

/// The reference model, noting the events and `ros4` steps of every tick it is stepped.
struct Probe {
    model: ReferenceModel,
    /// `Some(n)`: each tick stepped as `n` steps ([`Stepping::Fine`]).
    fine_steps: Option<usize>,
    /// The outputs of the last step.
    last: PlantOutputs,
    events: Vec<bool>,
    steps: Vec<u32>,
}

impl Plant for Probe {
    fn reset(&mut self, init: &InitialState, inputs: &PlantInputs) {
        self.model.reset(init, inputs);
        self.last = self.model.outputs();
    }

    fn step(&mut self, inputs: &PlantInputs, dt_s: f64) -> PlantOutputs {
        let event = match self.fine_steps {
            Some(n) => {
                let mut event = false;
                for _ in 0..n {
                    let o = self.model.step(inputs, dt_s / n as f64);
                    event |= switched(&self.last, &o);
                    self.last = o;
                }
                event
            }
            None => {
                let o = self.model.step(inputs, dt_s);
                self.steps.push(self.model.ros4_steps_taken());
                let event = self.model.located_events() > 0 || switched(&self.last, &o);
                self.last = o;
                event
            }
        };
        self.events.push(event);
        self.last
    }

    fn outputs(&self) -> PlantOutputs {
        self.model.outputs()
    }

    fn set_faults(&mut self, faults: &PlantFaults) {
        self.model.set_faults(faults);
    }
}
