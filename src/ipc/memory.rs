//! In-memory IPC over the SPSC ring: no shared memory, no allocation per sample.

use super::{drain_newest, CommandSource, FeedbackSink, IpcError};
use crate::telemetry::{ring, Consumer, Producer};
use crate::wire::{CommandFrame as Command, FeedbackFrame as Feedback, ShadowFrame as Shadow};

/// The plant's end of an in-memory command channel.
pub struct MemoryCommandSource {
    rx: Consumer<Command>,
    capacity: u32,
}

/// The plant's end of an in-memory feedback channel.
pub struct MemoryFeedbackSink {
    tx: Producer<Feedback>,
    shadow_tx: Producer<Shadow>,
    /// Feedback samples that did not fit (the reader fell behind).
    pub dropped: u64,
}

/// The controller's ends: a command sender and feedback/shadow receivers.
pub struct MemoryController {
    /// Sends commands to the plant.
    pub commands: Producer<Command>,
    /// Receives feedback from the plant.
    pub feedback: Consumer<Feedback>,
    /// Receives shadow comparisons.
    pub shadow: Consumer<Shadow>,
}

/// Creates a connected in-memory plant/controller pair with room for `capacity` samples each way.
pub fn channel(capacity: usize) -> (MemoryCommandSource, MemoryFeedbackSink, MemoryController) {
    let (ctx, crx) = ring::<Command>(capacity);
    let (ftx, frx) = ring::<Feedback>(capacity);
    let (stx, srx) = ring::<Shadow>(capacity);
    (
        MemoryCommandSource {
            rx: crx,
            capacity: capacity.clamp(1, u32::MAX as usize) as u32,
        },
        MemoryFeedbackSink {
            tx: ftx,
            shadow_tx: stx,
            dropped: 0,
        },
        MemoryController {
            commands: ctx,
            feedback: frx,
            shadow: srx,
        },
    )
}

impl CommandSource for MemoryCommandSource {
    /// At most the channel's capacity per call (a producer that keeps pushing cannot keep
    /// the loop here), the newest by send time and sequence.
    fn take_newest(&mut self) -> Result<(Option<Command>, u32), IpcError> {
        let rx = &mut self.rx;
        drain_newest::<IpcError>(self.capacity, || Ok(rx.pop()))
    }
}

impl FeedbackSink for MemoryFeedbackSink {
    fn publish(&mut self, feedback: &Feedback) -> Result<(), IpcError> {
        if !self.tx.push(*feedback) {
            self.dropped += 1;
        }
        Ok(())
    }
    fn publish_shadow(&mut self, shadow: &Shadow) -> Result<(), IpcError> {
        let _ = self.shadow_tx.push(*shadow);
        Ok(())
    }
}
