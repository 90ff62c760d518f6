//! A bounded, lock-free single-producer single-consumer ring.
//!
//! The real-time thread pushes, a non-real-time thread pops. Neither side blocks, locks or
//! allocates after construction: a full ring hands the value back (the caller counts the drop).
//! Values move through it (boxes included), so it also recycles pre-allocated buffers.

use std::cell::UnsafeCell;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

struct Shared<T> {
    buf: Box<[UnsafeCell<MaybeUninit<T>>]>,
    /// Next slot to read (owned by the consumer).
    head: AtomicUsize,
    /// Next slot to write (owned by the producer).
    tail: AtomicUsize,
}

// SAFETY: slots are handed over through the acquire/release indices below; a slot is written
// only by the producer while it is outside [head, tail) and read only by the consumer while
// inside it, so no slot is accessed from both sides at once.
unsafe impl<T: Send> Sync for Shared<T> {}
// SAFETY: as above; T itself must be Send to cross threads.
unsafe impl<T: Send> Send for Shared<T> {}

impl<T> Drop for Shared<T> {
    fn drop(&mut self) {
        let (mut head, tail) = (*self.head.get_mut(), *self.tail.get_mut());
        while head != tail {
            // SAFETY: slots in [head, tail) hold initialised values nobody else can reach now.
            unsafe { self.buf[head].get_mut().assume_init_drop() };
            head = if head + 1 == self.buf.len() {
                0
            } else {
                head + 1
            };
        }
    }
}

/// The pushing half.
pub struct Producer<T> {
    shared: Arc<Shared<T>>,
}

/// The popping half.
pub struct Consumer<T> {
    shared: Arc<Shared<T>>,
}

/// Creates a ring that holds `capacity` records (at least 1).
pub fn ring<T: Send>(capacity: usize) -> (Producer<T>, Consumer<T>) {
    let cap = capacity.max(1) + 1; // one slot kept empty to tell full from empty
    let buf: Box<[UnsafeCell<MaybeUninit<T>>]> = (0..cap)
        .map(|_| UnsafeCell::new(MaybeUninit::uninit()))
        .collect();
    let shared = Arc::new(Shared {
        buf,
        head: AtomicUsize::new(0),
        tail: AtomicUsize::new(0),
    });
    (
        Producer {
            shared: Arc::clone(&shared),
        },
        Consumer { shared },
    )
}

impl<T: Send> Producer<T> {
    /// Pushes a value; `Err(value)` when the ring is full.
    #[inline]
    pub fn try_push(&mut self, value: T) -> Result<(), T> {
        let s = &*self.shared;
        let tail = s.tail.load(Ordering::Relaxed);
        let next = if tail + 1 == s.buf.len() { 0 } else { tail + 1 };
        if next == s.head.load(Ordering::Acquire) {
            return Err(value);
        }
        // SAFETY: slot `tail` is outside [head, tail) so the consumer does not touch it.
        unsafe { (*s.buf[tail].get()).write(value) };
        s.tail.store(next, Ordering::Release);
        Ok(())
    }

    /// Whether a push would fail now (the consumer may make room at any moment).
    #[inline]
    pub fn is_full(&self) -> bool {
        let s = &*self.shared;
        let tail = s.tail.load(Ordering::Relaxed);
        let next = if tail + 1 == s.buf.len() { 0 } else { tail + 1 };
        next == s.head.load(Ordering::Acquire)
    }

    /// Pushes a value; `false` when the ring is full (the value is dropped).
    #[inline]
    pub fn push(&mut self, value: T) -> bool {
        self.try_push(value).is_ok()
    }
}

impl<T: Send> Consumer<T> {
    /// Pops the oldest record, if any.
    #[inline]
    pub fn pop(&mut self) -> Option<T> {
        let s = &*self.shared;
        let head = s.head.load(Ordering::Relaxed);
        if head == s.tail.load(Ordering::Acquire) {
            return None;
        }
        // SAFETY: slot `head` is inside [head, tail): written and released by the producer.
        let v = unsafe { (*s.buf[head].get()).assume_init_read() };
        let next = if head + 1 == s.buf.len() { 0 } else { head + 1 };
        s.head.store(next, Ordering::Release);
        Some(v)
    }

    /// Whether the producer half has been dropped (no more records will come once empty).
    pub fn producer_gone(&self) -> bool {
        Arc::strong_count(&self.shared) == 1
    }
}

#[cfg(test)]
mod tests {
    use super::ring;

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
        drop((p, c)); // the leftover box is dropped, not leaked (checked under Miri/ASan)
    }
}
