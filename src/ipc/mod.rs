//! The plant's two IPC needs as small traits, with an iceoryx2 implementation ([`iox`]) for
//! the rig and an in-memory one ([`memory`]) for tests and offline runs.

pub mod iox;
pub mod memory;

use crate::wire::{Command, Feedback, Shadow};

/// IPC errors, one line each.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IpcError {
    /// Setting up a node, service or port failed.
    #[error("{what}: {detail}")]
    Setup {
        /// What was being set up.
        what: String,
        /// The underlying error.
        detail: String,
    },
    /// Another plant already serves these services.
    #[error("another plant is already serving {prefix} ({detail}); stop it, or give this one another ipc.service_prefix")]
    PlantAlreadyRunning {
        /// The service prefix.
        prefix: String,
        /// How it was detected.
        detail: String,
    },
    /// Receiving failed.
    #[error("receive: {0}")]
    Receive(String),
    /// Publishing failed.
    #[error("publish: {0}")]
    Publish(String),
}

/// Where the plant gets its commands.
pub trait CommandSource {
    /// Drains everything received since the last call and returns the newest command, with the
    /// number of samples drained (older ones are superseded: latest value wins).
    fn take_newest(&mut self) -> Result<(Option<Command>, u32), IpcError>;
}

/// Where the plant sends its feedback.
pub trait FeedbackSink {
    /// Publishes one feedback sample and signals that it is ready.
    fn publish(&mut self, feedback: &Feedback) -> Result<(), IpcError>;
    /// Publishes the shadow comparison (shadow mode).
    fn publish_shadow(&mut self, shadow: &Shadow) -> Result<(), IpcError>;
}
