//! [`DynamixelHand`]: the hal's [`Hand`] on a bus owned by a poller thread.
//!
//! The tick only touches a mutex-guarded slot (the newest state, one pending command, the
//! overload counts, the poller's error), held for a copy; the poller does all bus I/O:
//! between two reads it sync-writes the pending command if there is one.

use std::string::{String, ToString};
use std::sync::Arc;
use std::thread::JoinHandle;

use firmware::hand::{HandCommand, HandState, SERVOS};

use super::client::{Bus, BusOptions};
use super::{DynamixelError, Port, Problem};
use crate::{ErrorType, Hand};

#[derive(Default)]
struct Slot {
    /// The newest complete state and its sequence number (from 1).
    state: Option<(u64, HandState)>,
    /// The next sync-write; a newer command replaces one not yet written.
    command: Option<HandCommand>,
    /// Per joint, the readings that came with the overload bit.
    overloads: [u32; SERVOS],
    /// Why the poller stopped.
    error: Option<DynamixelError>,
}

type Shared = crate::shared::Shared<Slot>;

/// The 16-servo hand on a Dynamixel bus.
pub struct DynamixelHand {
    shared: Arc<Shared>,
    poller: Option<JoinHandle<()>>,
    device: String,
    last_sent: Option<HandCommand>,
    last_read: u64,
}

impl DynamixelHand {
    /// Opens the serial port at `path` (1 Mbit/s) for servos 1..=16, sets them up for
    /// gripping, and starts the poller, stamping readings on CLOCK_MONOTONIC.
    #[cfg(target_os = "linux")]
    pub fn open(path: &str, options: BusOptions) -> Result<Self, DynamixelError> {
        let port = super::SerialPort::open(path)?;
        Self::start(port, options, default_ids(), crate::rt::monotonic_ns)
    }

    /// Sets every servo up for gripping ([`Bus::configure_grip`], with `options.grip`),
    /// then starts the poller on `port`: servo `ids[i]` is finger joint `i`; `clock` (ns,
    /// the runner's clock) stamps each reading when its request is sent. Fails, naming the
    /// servo, if one does not take its configuration; the poller is not started then.
    pub fn start<P, C>(
        port: P,
        options: BusOptions,
        ids: [u8; SERVOS],
        clock: C,
    ) -> Result<Self, DynamixelError>
    where
        P: Port + Send + 'static,
        C: FnMut() -> u64 + Send + 'static,
    {
        let device = port.device().to_string();
        let shared = Arc::new(Shared::new(Slot::default()));
        let mut bus = Bus::new(port, options);
        for &id in &ids {
            bus.configure_grip(id)?;
        }
        let poller_shared = Arc::clone(&shared);
        let poller = std::thread::Builder::new()
            .name("dynamixel-poller".into())
            .spawn(move || poll(bus, ids, clock, &poller_shared))
            .map_err(|_| DynamixelError { device: device.clone(), problem: Problem::PollerGone })?;
        Ok(Self { shared, poller: Some(poller), device, last_sent: None, last_read: 0 })
    }

    /// The serial port's path.
    pub fn device(&self) -> &str {
        &self.device
    }

    /// Per joint (servo `ids[i]` is joint `i`), how many readings since the start came
    /// with the overload bit: the finger pushed at its torque limit. A count that rises
    /// between two calls is a finger stalled now: on the ball while the hand is closed on
    /// it, as expected; on something else if the hand is open. Never an error (the
    /// module's error policy). Still readable after the poller stopped.
    pub fn overloads(&self) -> [u32; SERVOS] {
        self.shared.lock().overloads
    }

    fn check(&self, slot: &Slot) -> Result<(), DynamixelError> {
        if let Some(e) = &slot.error {
            return Err(e.clone());
        }
        if self.poller.as_ref().is_none_or(|p| p.is_finished()) {
            return Err(DynamixelError { device: self.device.clone(), problem: Problem::PollerGone });
        }
        Ok(())
    }
}

/// Servo ids 1..=16 for joints 0..=15.
pub fn default_ids() -> [u8; SERVOS] {
    core::array::from_fn(|i| u8::try_from(i + 1).unwrap_or(u8::MAX))
}

/// The poller: round-robin reads, a pending sync-write between two of them; after every
/// read from the first full cycle on it publishes the 16 newest positions, stamped with the
/// oldest of them, and after every read the overload counts. Any error that survives the
/// bus's retries ends it (overload is none): the hand is then not usable until reopened,
/// and the runner's safe stop takes over.
fn poll<P: Port, C: FnMut() -> u64>(mut bus: Bus<P>, ids: [u8; SERVOS], mut clock: C, shared: &Shared) {
    let mut positions = [0u16; SERVOS];
    let mut stamps = [0u64; SERVOS];
    let mut overloads = [0u32; SERVOS];
    let mut complete = false;
    let mut seq = 0u64;
    let fail = |e: DynamixelError| shared.lock().error = Some(e);
    while !shared.stopping() {
        for (joint, &id) in ids.iter().enumerate() {
            let command = shared.lock().command.take();
            if let Some(command) = command
                && let Err(e) = bus.sync_write_hand(&ids, &command)
            {
                return fail(e);
            }
            let stamp = clock();
            let reading = match bus.read_position(id) {
                Ok(r) => r,
                Err(e) => return fail(e),
            };
            if let (Some(p), Some(s), Some(o)) =
                (positions.get_mut(joint), stamps.get_mut(joint), overloads.get_mut(joint))
            {
                (*p, *s) = (reading.position, stamp);
                *o = o.saturating_add(u32::from(reading.overload));
            }
            let mut slot = shared.lock();
            slot.overloads = overloads;
            // From the first full cycle on, every read completes a newer state.
            if complete || joint + 1 == SERVOS {
                complete = true;
                seq += 1;
                let stamp_ns = stamps.iter().copied().min().unwrap_or_default();
                slot.state = Some((seq, HandState { stamp_ns, positions }));
            }
            drop(slot);
            if shared.stopping() {
                return;
            }
        }
    }
}

impl ErrorType for DynamixelHand {
    type Error = DynamixelError;
}

impl Hand for DynamixelHand {
    /// The newest complete state, if newer than the last one returned; the poller's error
    /// (naming the device and the servo) once it has stopped.
    fn read(&mut self) -> Result<Option<HandState>, DynamixelError> {
        let slot = self.shared.lock();
        self.check(&slot)?;
        match slot.state {
            Some((seq, state)) if seq > self.last_read => {
                self.last_read = seq;
                Ok(Some(state))
            }
            _ => Ok(None),
        }
    }

    /// Hands a changed command to the poller, which writes it before its next read.
    fn send(&mut self, command: &HandCommand) -> Result<(), DynamixelError> {
        let mut slot = self.shared.lock();
        self.check(&slot)?;
        if self.last_sent.as_ref() != Some(command) {
            slot.command = Some(*command);
            self.last_sent = Some(*command);
        }
        Ok(())
    }
}

impl Drop for DynamixelHand {
    /// Stops the poller; it notices between two reads, so this waits at most one read's
    /// retries.
    fn drop(&mut self) {
        self.shared.stop();
        if let Some(poller) = self.poller.take() {
            let _ = poller.join();
        }
    }
}
