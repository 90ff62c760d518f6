//! The only code with deadlines: the clock, the real-time set-up, the tick engine (and its
//! actuators) and the loop.

pub mod actuator;
pub mod clock;
pub mod engine;
pub mod looper;
pub mod setup;
