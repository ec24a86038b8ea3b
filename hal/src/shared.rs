//! What a device thread and the tick share, without a lock either side could wait on
//! (docs/design.md §3: devices feed the tick through lock-free single-producer queues, each item
//! stamped so that staleness is visible). The tick runs under SCHED_FIFO, device threads
//! do not: a mutex between them (std's has no priority inheritance) would let the tick wait
//! for a preempted device thread. So:
//!
//! - newest values go through [`latest`], a triple buffer (the `triple_buffer` crate does
//!   the unsafe part) whose items carry a sequence number: the reader is told whether a
//!   value is new, never handed the same one twice as new;
//! - the stop flag and the device thread's first error are a [`Status`]: an atomic and a
//!   [`OnceLock`], set once by the device thread and read lock-free by the tick.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering, fence};
use std::thread::JoinHandle;

/// One value and its place in the writer's sequence (1, 2, … ; 0 is the initial value).
#[derive(Clone)]
struct Stamped<T> {
    seq: u64,
    value: T,
}

/// A newest-value mailbox for one producer and one consumer; `initial` fills its buffers
/// (and is never reported as new). Nothing in it blocks or allocates.
pub fn latest<T: Clone + Send>(initial: T) -> (Writer<T>, Reader<T>) {
    let (input, output) = triple_buffer::triple_buffer(&Stamped { seq: 0, value: initial });
    (Writer { input, seq: 0 }, Reader { output, seen: 0 })
}

/// The producing end of [`latest`].
pub struct Writer<T: Send> {
    input: triple_buffer::Input<Stamped<T>>,
    seq: u64,
}

impl<T: Send> Writer<T> {
    /// Publishes `value`; whether it replaced one the reader never took.
    pub fn publish(&mut self, value: T) -> bool {
        *self.buffer_mut() = value;
        self.publish_in_place()
    }

    /// The buffer to fill in place, then [`Self::publish_in_place`]: it holds some older
    /// value (whatever the reader handed back), so the writer must overwrite all of it.
    pub fn buffer_mut(&mut self) -> &mut T {
        &mut self.input.input_buffer_mut().value
    }

    /// Publishes what [`Self::buffer_mut`] was filled with; whether it replaced a value the
    /// reader never took.
    pub fn publish_in_place(&mut self) -> bool {
        self.seq += 1;
        self.input.input_buffer_mut().seq = self.seq;
        self.input.publish()
    }
}

/// The consuming end of [`latest`].
pub struct Reader<T: Send> {
    output: triple_buffer::Output<Stamped<T>>,
    seen: u64,
}

impl<T: Send> Reader<T> {
    /// The newest value, if it is newer than the last one this returned.
    pub fn take(&mut self) -> Option<&T> {
        self.output.update();
        let newest = self.output.output_buffer();
        if newest.seq > self.seen {
            self.seen = newest.seq;
            Some(&newest.value)
        } else {
            None
        }
    }
}

/// A device thread's stop flag and first error.
pub struct Status<E> {
    stop: AtomicBool,
    error: OnceLock<E>,
}

impl<E> Default for Status<E> {
    fn default() -> Self {
        Self::new()
    }
}

impl<E> Status<E> {
    /// Running, no error.
    pub fn new() -> Self {
        Self { stop: AtomicBool::new(false), error: OnceLock::new() }
    }

    /// Asks the thread to stop: once it sees that, it also sees what was done before.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Release);
    }

    /// Whether it was asked to.
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::Acquire)
    }

    /// Records `error`, unless one came first.
    pub fn fail(&self, error: E) {
        let _ = self.error.set(error);
    }

    /// The first error, if any.
    pub fn error(&self) -> Option<&E> {
        self.error.get()
    }
}

/// Whether the thread has ended (or was never started). Once this says so, everything the
/// thread did is visible, its [`Status::fail`] included: check it *before* the error, so
/// that an error set just before the end is not taken for a thread gone without one.
pub fn ended<R>(thread: Option<&JoinHandle<R>>) -> bool {
    let ended = thread.is_none_or(JoinHandle::is_finished);
    // `is_finished` may read the thread's last release with a relaxed load.
    fence(Ordering::Acquire);
    ended
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn take_reports_each_value_once() {
        let (mut w, mut r) = latest(0u32);
        assert_eq!(r.take(), None, "the initial value is not new");
        assert!(!w.publish(1));
        assert!(w.publish(2), "1 was never taken");
        assert_eq!(r.take(), Some(&2));
        assert_eq!(r.take(), None);
        *w.buffer_mut() = 3;
        assert!(!w.publish_in_place());
        assert_eq!(r.take(), Some(&3));
        assert_eq!(r.take(), None);
    }

    #[test]
    fn the_first_error_stays() {
        let status = Status::new();
        assert_eq!(status.error(), None);
        status.fail("first");
        status.fail("second");
        assert_eq!(status.error(), Some(&"first"));
        assert!(!status.stopping());
        status.stop();
        assert!(status.stopping());
    }

    /// A writer publishing as fast as it can (by value and in place, alternately) while the
    /// reader reads: never a torn value, never one as new that is not newer, and the last
    /// one at the end.
    #[test]
    fn a_reader_never_sees_a_torn_or_older_value() {
        const READS: usize = 100_000;
        let (mut w, mut r) = latest([0u64; 256]);
        let done = Arc::new(AtomicBool::new(false));
        let writer = {
            let done = Arc::clone(&done);
            std::thread::spawn(move || {
                let mut n = 0u64;
                while !done.load(Ordering::Relaxed) {
                    n += 1;
                    if n.is_multiple_of(2) {
                        w.publish([n; 256]);
                    } else {
                        w.buffer_mut().fill(n);
                        w.publish_in_place();
                    }
                }
                n
            })
        };
        let check = |value: &[u64; 256], last: &mut u64| {
            let n = value[0];
            assert!(value.iter().all(|&v| v == n), "a torn value after {last}");
            assert!(n > *last, "{n} as new after {last}");
            *last = n;
        };
        let (mut last, mut reads) = (0, 0);
        while reads < READS {
            if let Some(value) = r.take() {
                check(value, &mut last);
            }
            // Counted from the first value on: not over before the writer has started.
            reads += usize::from(last > 0);
        }
        done.store(true, Ordering::Relaxed);
        let n = writer.join().unwrap();
        if let Some(value) = r.take() {
            check(value, &mut last);
        }
        assert_eq!(last, n, "not the last value written");
    }
}
