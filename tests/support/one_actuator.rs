//! The engine of a one-actuator plant seen through ABI 1's fields: a v1 command in (as the
//! one-entry sample it maps to), the first actuator's outcome and the v1 feedback out. The
//! tests written for the one-actuator product keep their meaning this way: the same inputs
//! reach the same model, and the same bits come back.
#![allow(dead_code)]

use ehas_hil::model::{PlantInputs, PlantOutputs};
use ehas_hil::rt::engine::{Engine, Received};
use ehas_hil::wire::v1::{Command, Feedback, Shadow, ABI_VERSION};

/// One tick of the first actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct One {
    /// What happened to the sample.
    pub received: Received,
    /// The inputs the first actuator was stepped with.
    pub inputs: PlantInputs,
    /// Its true outputs.
    pub truth: PlantOutputs,
    /// The feedback as ABI 1 published it (plant header + first entry).
    pub feedback: Feedback,
    /// Its shadow comparison as ABI 1 published it, in shadow mode.
    pub shadow: Option<Shadow>,
}

/// [`Engine::tick`] with a v1 command, seen as [`One`].
pub trait OneActuator {
    /// Runs one tick.
    fn tick1(&mut self, c: Option<&Command>, overrun: bool) -> One;
}

impl OneActuator for Engine {
    fn tick1(&mut self, c: Option<&Command>, overrun: bool) -> One {
        let frame = c.map(Command::to_frame);
        let o = self.tick(frame.as_ref(), overrun);
        One {
            received: o.received,
            inputs: o.actuators[0].inputs,
            truth: o.actuators[0].truth,
            feedback: Feedback::from_frame(&o.feedback.header, &o.feedback.entries[0]),
            shadow: o
                .shadow
                .as_ref()
                .filter(|s| s.shadow_mask & 1 != 0)
                .map(|s| {
                    let e = s.entries[0];
                    Shadow {
                        version: ABI_VERSION,
                        reserved: 0,
                        tick: s.tick,
                        simplified_position_m: e.simplified_position_m,
                        simplified_velocity_m_s: e.simplified_velocity_m_s,
                        simplified_p_head_pa: e.simplified_p_head_pa,
                        simplified_p_rod_pa: e.simplified_p_rod_pa,
                        reference_position_m: e.reference_position_m,
                        reference_velocity_m_s: e.reference_velocity_m_s,
                        reference_p_head_pa: e.reference_p_head_pa,
                        reference_p_rod_pa: e.reference_p_rod_pa,
                        position_diff_m: e.position_diff_m,
                    }
                }),
        }
    }
}
