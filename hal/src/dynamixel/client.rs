//! The bus client: one request, one answer, with a deadline and retries.

use core::time::Duration;
use std::time::Instant;
use std::vec::Vec;

use firmware::hand::{HandCommand, SERVOS};

use super::protocol::{self, ErrorBits, Parsed, Status};
use super::{DynamixelError, Port, Problem};

/// Received bytes kept while looking for an answer: the parser never leaves more than one
/// partial packet, so this never fills.
const RX_CAPACITY: usize = 4 * protocol::MAX_STATUS_LEN;
/// Reads while waiting for one answer: each brings at least a byte or ends at the deadline;
/// this only bounds a line that babbles faster than the deadline.
const MAX_READS_PER_ANSWER: usize = 4096;
/// The AX-12's largest goal position and moving speed.
const AX12_MAX: u16 = 1023;

/// How patient the client is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusOptions {
    /// How long to wait for an answer. It must cover the return delay (0.5 ms by default
    /// on the AX-12) and the USB adapter's latency timer (16 ms by default on FTDI).
    pub reply_timeout: Duration,
    /// Further attempts after a timeout or a bad checksum, either way.
    pub retries: u8,
}

impl Default for BusOptions {
    fn default() -> Self {
        Self { reply_timeout: Duration::from_millis(20), retries: 2 }
    }
}

/// A Protocol 1.0 bus on a port.
#[derive(Debug)]
pub struct Bus<P> {
    port: P,
    options: BusOptions,
    tx: Vec<u8>,
    rx: [u8; RX_CAPACITY],
    rx_len: usize,
}

impl<P: Port> Bus<P> {
    /// A client on `port`.
    pub fn new(port: P, options: BusOptions) -> Self {
        Self { port, options, tx: Vec::with_capacity(128), rx: [0; RX_CAPACITY], rx_len: 0 }
    }

    /// The port's device name.
    pub fn device(&self) -> &str {
        self.port.device()
    }

    fn error(&self, problem: Problem) -> DynamixelError {
        DynamixelError { device: self.port.device().into(), problem }
    }

    /// Goal positions and moving speeds of every servo (`ids[i]` takes `command.*[i]`) in
    /// one SYNC_WRITE; servos do not answer it.
    pub fn sync_write_hand(
        &mut self,
        ids: &[u8; SERVOS],
        command: &HandCommand,
    ) -> Result<(), DynamixelError> {
        let mut entries = [(0u8, [0u8; 4]); SERVOS];
        for (((entry, &id), &goal), &speed) in
            entries.iter_mut().zip(ids).zip(&command.goals).zip(&command.speeds)
        {
            if let Some(&value) = [goal, speed].iter().find(|&&v| v > AX12_MAX) {
                return Err(self.error(Problem::CommandOutOfRange { servo: id, value }));
            }
            let [gl, gh] = goal.to_le_bytes();
            let [sl, sh] = speed.to_le_bytes();
            *entry = (id, [gl, gh, sl, sh]);
        }
        self.tx.clear();
        // 16 × 5 bytes fit one packet.
        protocol::encode_sync_write(&mut self.tx, protocol::GOAL_POSITION, &entries)
            .map_err(|e| self.error(Problem::PacketTooLong { params: e.params }))?;
        self.port.write_all(&self.tx)
    }

    /// Servo `id`'s present position.
    pub fn read_position(&mut self, id: u8) -> Result<u16, DynamixelError> {
        let status = self.read(id, protocol::PRESENT_POSITION, 2)?;
        match *status.params() {
            [lo, hi] => Ok(u16::from_le_bytes([lo, hi])),
            ref p => Err(self.error(Problem::Malformed { servo: id, params: p.len() })),
        }
    }

    /// Whether servo `id` answers.
    pub fn ping(&mut self, id: u8) -> Result<(), DynamixelError> {
        self.tx.clear();
        let _ = protocol::encode_instruction(&mut self.tx, id, protocol::PING, &[]);
        self.request(id).map(|_| ())
    }

    /// `count` bytes of servo `id`'s control table from `address`.
    pub fn read(&mut self, id: u8, address: u8, count: u8) -> Result<Status, DynamixelError> {
        self.tx.clear();
        let _ = protocol::encode_read(&mut self.tx, id, address, count);
        self.request(id)
    }

    /// Sends `self.tx` and waits for the answer, again after a timeout or a checksum error
    /// (ours or the servo's); an answer with other error bits is final.
    fn request(&mut self, id: u8) -> Result<Status, DynamixelError> {
        let mut last = self.error(Problem::Timeout { servo: id });
        for _ in 0..=self.options.retries {
            let status = match self.exchange(id) {
                Ok(status) => status,
                Err(e) if matches!(e.problem, Problem::Timeout { .. } | Problem::BadChecksum { .. }) => {
                    last = e;
                    continue;
                }
                Err(e) => return Err(e),
            };
            let bits = status.error;
            if bits.is_empty() {
                return Ok(status);
            }
            last = self.error(Problem::ServoError { servo: id, bits });
            if bits != ErrorBits(ErrorBits::CHECKSUM) {
                return Err(last);
            }
        }
        Err(last)
    }

    fn exchange(&mut self, id: u8) -> Result<Status, DynamixelError> {
        self.port.discard_input()?;
        self.rx_len = 0;
        self.port.write_all(&self.tx)?;
        let deadline = Instant::now() + self.options.reply_timeout;
        let mut corrupt = false;
        for _ in 0..MAX_READS_PER_ANSWER {
            // Each step consumes a byte or stops.
            for _ in 0..=self.rx_len {
                let buffered = self.rx.get(..self.rx_len).unwrap_or_default();
                let (used, parsed) = protocol::parse_status(buffered);
                let used = used.min(self.rx_len);
                self.rx.copy_within(used..self.rx_len, 0);
                self.rx_len -= used;
                match parsed {
                    Parsed::Incomplete => break,
                    Parsed::Status(status) if status.id == id => return Ok(status),
                    // A late answer to an earlier request.
                    Parsed::Status(_) => {}
                    Parsed::BadChecksum { .. } => corrupt = true,
                }
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            if self.rx_len == RX_CAPACITY {
                self.rx_len = 0;
            }
            let free = self.rx.get_mut(self.rx_len..).unwrap_or_default();
            let n = self.port.read(free, left)?;
            self.rx_len = (self.rx_len + n).min(RX_CAPACITY);
        }
        let problem =
            if corrupt { Problem::BadChecksum { servo: id } } else { Problem::Timeout { servo: id } };
        Err(self.error(problem))
    }
}
