//! The valve stage: turns the actuator's command into metering-land openings.

pub mod proportional;
