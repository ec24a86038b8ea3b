//! What a device thread and the tick share: the newest data behind a mutex, and a stop
//! flag. The tick holds the lock only to copy in or out, so it never waits on the bus.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, MutexGuard};

/// A device thread's slot `S` and its stop flag.
pub(crate) struct Shared<S> {
    slot: Mutex<S>,
    stop: AtomicBool,
}

impl<S> Shared<S> {
    pub(crate) fn new(slot: S) -> Self {
        Self { slot: Mutex::new(slot), stop: AtomicBool::new(false) }
    }

    // The slot is plain data, consistent after every store: a panic elsewhere cannot
    // leave it half-written, so a poisoned lock is still usable.
    pub(crate) fn lock(&self) -> MutexGuard<'_, S> {
        self.slot.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Asks the thread to stop.
    pub(crate) fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// Whether it was asked to.
    pub(crate) fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}
