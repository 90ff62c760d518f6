//! The only code with deadlines: the clock, the real-time set-up, the tick engine (and its
//! actuators) and the loop.
//!
//! No printing here (the loop's only I/O is iceoryx2 and the sleep; what it has to say goes
//! through the records ring), on top of the library's lints (`src/lib.rs`).
#![deny(clippy::print_stdout, clippy::print_stderr)]

pub mod actuator;
pub mod clock;
pub mod engine;
pub mod looper;
pub mod setup;
