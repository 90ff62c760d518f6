//! The bounded, lock-free single-producer single-consumer rings between the real-time thread
//! and the non-real-time side, over the `rtrb` crate.
//!
//! The real-time thread pushes, a non-real-time thread pops. Neither side blocks, locks or
//! allocates after construction: a full ring hands the value back (the caller counts the drop).
//! Values move through it (boxes included), so it also recycles pre-allocated buffers.
//!
//! [`tick_ring`] carries whole ticks: one [`PlantTick`] and the plant's N [`ActuatorTick`]s,
//! written as one chunk of `1 + N` slots or not at all (a full ring drops the whole tick, and
//! the caller counts it), so the consumer never sees half a tick.

use crate::telemetry::tick::{ActuatorTick, PlantTick};

/// The pushing half.
pub struct Producer<T> {
    inner: rtrb::Producer<T>,
}

/// The popping half.
pub struct Consumer<T> {
    inner: rtrb::Consumer<T>,
}

/// Creates a ring that holds `capacity` values (at least 1).
pub fn ring<T: Send>(capacity: usize) -> (Producer<T>, Consumer<T>) {
    let (p, c) = rtrb::RingBuffer::new(capacity.max(1));
    (Producer { inner: p }, Consumer { inner: c })
}

impl<T: Send> Producer<T> {
    /// Pushes a value; `Err(value)` when the ring is full.
    #[inline]
    pub fn try_push(&mut self, value: T) -> Result<(), T> {
        self.inner.push(value).map_err(|rtrb::PushError::Full(v)| v)
    }

    /// Whether a push would fail now (the consumer may make room at any moment).
    #[inline]
    pub fn is_full(&self) -> bool {
        self.inner.is_full()
    }

    /// Pushes a value; `false` when the ring is full (the value is dropped).
    #[inline]
    pub fn push(&mut self, value: T) -> bool {
        self.try_push(value).is_ok()
    }
}

impl<T: Send> Consumer<T> {
    /// Pops the oldest value, if any.
    #[inline]
    pub fn pop(&mut self) -> Option<T> {
        self.inner.pop().ok()
    }

    /// Whether the producer half has been dropped (no more values will come once empty).
    pub fn producer_gone(&self) -> bool {
        self.inner.is_abandoned()
    }
}

/// One slot of the tick ring: a tick's plant part, or one of its actuators' parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TickItem {
    /// The plant's part (first of a tick's `1 + N` slots).
    Plant(PlantTick),
    /// One actuator's part, in the plant's order.
    Actuator(ActuatorTick),
}

/// The real-time thread's end of the tick ring.
pub struct TickProducer {
    inner: rtrb::Producer<TickItem>,
    actuators: usize,
}

/// The non-real-time end of the tick ring.
pub struct TickConsumer {
    inner: rtrb::Consumer<TickItem>,
    actuators: usize,
}

/// A ring of `capacity_ticks` whole ticks of a plant of `actuators` actuators:
/// `capacity_ticks * (1 + actuators)` slots of [`TickItem`], allocated here.
pub fn tick_ring(capacity_ticks: usize, actuators: usize) -> (TickProducer, TickConsumer) {
    let (p, c) = rtrb::RingBuffer::new(capacity_ticks.max(1) * (1 + actuators));
    (
        TickProducer {
            inner: p,
            actuators,
        },
        TickConsumer {
            inner: c,
            actuators,
        },
    )
}

/// Bytes the tick ring of `capacity_ticks` ticks of `actuators` actuators holds.
pub fn tick_ring_bytes(capacity_ticks: usize, actuators: usize) -> usize {
    capacity_ticks.max(1) * (1 + actuators) * std::mem::size_of::<TickItem>()
}

impl TickProducer {
    /// Whether a whole tick fits now (only this end pushes, so room now is room at push).
    #[inline]
    pub fn has_room(&self) -> bool {
        self.inner.slots() > self.actuators
    }

    /// Pushes a whole tick (`actuators` yields the plant's N parts, in order) as one chunk;
    /// `false` when it does not fit (nothing is written: the tick is dropped whole). Never
    /// allocates.
    #[inline]
    pub fn push_tick(
        &mut self,
        plant: &PlantTick,
        actuators: impl Iterator<Item = ActuatorTick>,
    ) -> bool {
        let Ok(chunk) = self.inner.write_chunk_uninit(1 + self.actuators) else {
            return false;
        };
        // exactly `1 + N` items, whatever the iterator yields (padded with zero parts), so the
        // ring's framing never slips
        let items = std::iter::once(TickItem::Plant(*plant)).chain(
            actuators
                .chain(std::iter::repeat(ActuatorTick::default()))
                .take(self.actuators)
                .map(TickItem::Actuator),
        );
        chunk.fill_from_iter(items);
        true
    }
}

impl TickConsumer {
    /// Actuators per tick.
    pub fn actuators(&self) -> usize {
        self.actuators
    }

    /// Pops the oldest whole tick into `actuators` (cleared first), if one is there.
    pub fn pop_tick(&mut self, actuators: &mut Vec<ActuatorTick>) -> Option<PlantTick> {
        actuators.clear();
        let chunk = self.inner.read_chunk(1 + self.actuators).ok()?;
        let mut plant = None;
        for item in chunk {
            match item {
                TickItem::Plant(p) => plant = Some(p),
                TickItem::Actuator(a) => actuators.push(a),
            }
        }
        plant
    }

    /// Whether the producer half has been dropped.
    pub fn producer_gone(&self) -> bool {
        self.inner.is_abandoned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_full_and_wraparound() {
        let (mut p, mut c) = ring::<u64>(3);
        assert!(p.push(1) && p.push(2) && p.push(3));
        assert!(!p.push(4), "a full ring rejects");
        assert_eq!(c.pop(), Some(1));
        assert!(p.push(5));
        assert_eq!(
            (c.pop(), c.pop(), c.pop(), c.pop()),
            (Some(2), Some(3), Some(5), None)
        );
    }

    #[test]
    fn two_threads_lose_nothing_and_keep_order() {
        let (mut p, mut c) = ring::<u64>(64);
        let n = 200_000u64;
        let t = std::thread::spawn(move || {
            let mut i = 0;
            while i < n {
                if p.push(i) {
                    i += 1;
                } else {
                    std::hint::spin_loop();
                }
            }
        });
        let mut expect = 0;
        while expect < n {
            if let Some(v) = c.pop() {
                assert_eq!(v, expect);
                expect += 1;
            } else {
                std::hint::spin_loop();
            }
        }
        t.join().expect("producer");
        assert!(c.producer_gone());
    }

    #[test]
    fn moves_boxes_and_drops_leftovers() {
        let (mut p, mut c) = ring::<Box<Vec<u8>>>(2);
        let b = Box::new(vec![1u8; 10]);
        let addr = &*b as *const Vec<u8>;
        assert!(p.try_push(b).is_ok());
        let back = c.pop().expect("one");
        assert_eq!(
            &*back as *const Vec<u8>, addr,
            "the same allocation comes out"
        );
        assert!(p.push(Box::new(vec![2])));
        drop((p, c));
    }

    fn plant(tick: u64) -> PlantTick {
        let mut p = PlantTick::default();
        p.feedback.tick = tick;
        p
    }

    fn act(x: f64) -> ActuatorTick {
        let mut a = ActuatorTick::default();
        a.feedback.position_m = x;
        a
    }

    #[test]
    fn whole_ticks_or_nothing() {
        let (mut p, mut c) = tick_ring(2, 3);
        assert!(p.has_room());
        assert!(p.push_tick(&plant(0), [act(0.0), act(0.1), act(0.2)].into_iter()));
        assert!(p.push_tick(&plant(1), [act(1.0), act(1.1), act(1.2)].into_iter()));
        assert!(!p.has_room());
        assert!(
            !p.push_tick(&plant(2), [act(2.0), act(2.1), act(2.2)].into_iter()),
            "a full ring drops the whole tick"
        );
        let mut buf = Vec::with_capacity(3);
        assert_eq!(c.pop_tick(&mut buf).map(|t| t.feedback.tick), Some(0));
        assert_eq!(
            buf.iter()
                .map(|a| a.feedback.position_m)
                .collect::<Vec<_>>(),
            [0.0, 0.1, 0.2]
        );
        // room for one tick again, not for two
        assert!(p.push_tick(&plant(3), [act(3.0), act(3.1), act(3.2)].into_iter()));
        assert!(!p.push_tick(&plant(4), std::iter::empty()));
        assert_eq!(c.pop_tick(&mut buf).map(|t| t.feedback.tick), Some(1));
        assert_eq!(c.pop_tick(&mut buf).map(|t| t.feedback.tick), Some(3));
        assert_eq!(buf.len(), 3);
        assert_eq!(c.pop_tick(&mut buf), None);
        assert_eq!(tick_ring_bytes(2, 3), 8 * std::mem::size_of::<TickItem>());
    }
}
