//! The bus client: one request, one answer, with a deadline and retries.

use core::time::Duration;
use std::time::Instant;
use std::vec::Vec;

use firmware::hand::{AX12_MAX, HandCommand, SERVOS};

use super::protocol::{self, ErrorBits, Parsed, Status};
use super::{DynamixelError, Port, Problem};

/// Received bytes kept while looking for an answer: the parser never leaves more than one
/// partial packet, so this never fills.
const RX_CAPACITY: usize = 4 * protocol::MAX_STATUS_LEN;
/// Reads while waiting for one answer: each brings at least a byte or ends at the deadline;
/// this only bounds a line that babbles faster than the deadline.
const MAX_READS_PER_ANSWER: usize = 4096;

/// How patient the client is, and how it sets the servos up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusOptions {
    /// How long to wait for an answer. It must cover the return delay (0.5 ms by default
    /// on the AX-12) and the USB adapter's latency timer (16 ms by default on FTDI).
    pub reply_timeout: Duration,
    /// Further attempts after a timeout or a bad checksum, either way.
    pub retries: u8,
    /// What [`Bus::configure_grip`] writes to each servo at start-up.
    pub grip: GripConfig,
}

impl Default for BusOptions {
    fn default() -> Self {
        Self { reply_timeout: Duration::from_millis(20), retries: 2, grip: GripConfig::default() }
    }
}

/// How each servo is set up for gripping (the module's error policy): a finger that
/// closes on the ball stalls on it at its torque limit and reports overload, so overload
/// must not switch its torque off.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GripConfig {
    /// Alarm Shutdown (0x12, EEPROM): the errors on which a servo switches its own torque
    /// off. Never overload. Default overheating only (0x04, the AX-12 manual's own
    /// example 15): a finger stalled on the ball heats, and the servo's own protection acts
    /// before the host can. Not input voltage: 16 servos stalled together draw up to
    /// 1.5 A each, and a supply that sags under them would drop the ball from every finger
    /// at once; a low voltage does not harm the servo, and the host still stops on the
    /// error. Not angle limit or range: the servo refuses the bad value anyway. Not
    /// checksum or instruction: a glitch on the line must not drop a grip.
    pub alarm_shutdown: ErrorBits,
    /// Alarm LED (0x11, EEPROM): the errors the servo's LED blinks on. Default every
    /// error (0x7F): a finger holding at its torque limit blinks, which shows on the bench
    /// which fingers grip, and costs nothing.
    pub alarm_led: ErrorBits,
    /// Torque Limit (0x22, RAM), 1..=1023, about 0.1 % of the maximum torque each (the
    /// AX-12 stalls at 1.5 N·m, 1.5 A, at 12 V). Default 1023: the power-on value (Max
    /// Torque, 0x0E, factory 1023), so the fingers close as fast and grip as firmly as the
    /// hand's closing time was measured at. A lower value is gentler on the ball and the
    /// plastic gears, draws less and heats a stalled finger more slowly, at the cost of
    /// grip and closing speed. Writing it at start-up also gives back its torque to a
    /// servo that an earlier alarm shutdown left at 0.
    pub torque_limit: u16,
}

impl Default for GripConfig {
    fn default() -> Self {
        Self {
            alarm_shutdown: ErrorBits(ErrorBits::OVERHEATING),
            alarm_led: ErrorBits(ErrorBits::ALL),
            torque_limit: AX12_MAX,
        }
    }
}

impl GripConfig {
    /// Why it cannot be written, if it cannot.
    fn check(&self) -> Result<(), &'static str> {
        if self.alarm_shutdown.contains(ErrorBits::OVERLOAD) {
            Err("Alarm Shutdown includes overload: a finger stalled on the ball would drop it")
        } else if (self.alarm_shutdown.0 | self.alarm_led.0) & !ErrorBits::ALL != 0 {
            Err("bit 7 of Alarm LED and Alarm Shutdown must be 0")
        } else if !(1..=AX12_MAX).contains(&self.torque_limit) {
            Err("Torque Limit must be in 1..=1023 (0 leaves the fingers limp)")
        } else {
            Ok(())
        }
    }
}

/// A present position and load, and whether the servo reported overload with them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Reading {
    /// Present position, AX-12 units.
    pub position: u16,
    /// Present Load, the register as read: bits 0–9 the magnitude, bit 10 the direction.
    pub load: u16,
    /// The status had the overload bit (and no other): the servo pushes at its torque
    /// limit, a finger stalled on the ball or on anything else. The reading is good.
    pub overload: bool,
}

// One READ from the present position to the present load: the destructuring in
// `Bus::read_present` takes this layout.
const _: () = assert!(protocol::PRESENT_LOAD == protocol::PRESENT_POSITION + 4);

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

    /// Servo `id`'s present position and load, with the overload flag of its status: one
    /// READ of the 6 bytes from Present Position to Present Load (the speed between them
    /// is not kept), so a load costs 4 bytes on the wire, not a second exchange.
    pub fn read_present(&mut self, id: u8) -> Result<Reading, DynamixelError> {
        let ([p_lo, p_hi, _, _, l_lo, l_hi], error) = self.read_array(id, protocol::PRESENT_POSITION)?;
        Ok(Reading {
            position: u16::from_le_bytes([p_lo, p_hi]),
            load: u16::from_le_bytes([l_lo, l_hi]),
            overload: error.contains(ErrorBits::OVERLOAD),
        })
    }

    /// Sets servo `id` up for gripping with [`BusOptions::grip`]. Alarm LED and Alarm
    /// Shutdown, in EEPROM, are read, and written and read back only when they differ:
    /// an EEPROM takes a limited number of writes, and one that is locked (Lock, 0x2F)
    /// answers without taking them. (The e-Manual's Protocol 1.0 page also says EEPROM
    /// takes writes only with Torque Enable, 0x18, at 0: a servo that refuses so fails
    /// here, loudly, instead of keeping overload in its shutdown.) Torque Limit, in RAM,
    /// is written every time. Every status is checked; overload, a finger already
    /// stalled, is not an error.
    pub fn configure_grip(&mut self, id: u8) -> Result<(), DynamixelError> {
        let grip = self.options.grip;
        grip.check().map_err(|reason| self.error(Problem::InvalidGrip { reason }))?;
        let alarms = [grip.alarm_led.0, grip.alarm_shutdown.0];
        if self.read_array(id, protocol::ALARM_LED)?.0 != alarms {
            self.write(id, protocol::ALARM_LED, &alarms)?;
            if self.read_array(id, protocol::ALARM_LED)?.0 != alarms {
                return Err(self.error(Problem::NotKept { servo: id, address: protocol::ALARM_LED }));
            }
        }
        self.write(id, protocol::TORQUE_LIMIT, &grip.torque_limit.to_le_bytes()).map(|_| ())
    }

    /// Whether servo `id` answers.
    pub fn ping(&mut self, id: u8) -> Result<(), DynamixelError> {
        self.tx.clear();
        let _ = protocol::encode_instruction(&mut self.tx, id, protocol::PING, &[]);
        self.request(id).map(|_| ())
    }

    /// `count` bytes of servo `id`'s control table from `address`. A status whose only
    /// error is overload is an answer, its bits in [`Status::error`].
    pub fn read(&mut self, id: u8, address: u8, count: u8) -> Result<Status, DynamixelError> {
        self.tx.clear();
        let _ = protocol::encode_read(&mut self.tx, id, address, count);
        self.request(id)
    }

    /// Writes `data` into servo `id`'s control table from `address`, and checks its
    /// status like [`Bus::read`].
    pub fn write(&mut self, id: u8, address: u8, data: &[u8]) -> Result<Status, DynamixelError> {
        self.tx.clear();
        protocol::encode_write(&mut self.tx, id, address, data)
            .map_err(|e| self.error(Problem::PacketTooLong { params: e.params }))?;
        self.request(id)
    }

    /// `N` bytes from `address` and the status's error bits.
    fn read_array<const N: usize>(
        &mut self,
        id: u8,
        address: u8,
    ) -> Result<([u8; N], ErrorBits), DynamixelError> {
        let count = u8::try_from(N).map_err(|_| self.error(Problem::PacketTooLong { params: N }))?;
        let status = self.read(id, address, count)?;
        let params = status.params();
        <[u8; N]>::try_from(params)
            .map(|data| (data, status.error))
            .map_err(|_| self.error(Problem::Malformed { servo: id, params: params.len() }))
    }

    /// Sends `self.tx` and waits for the answer, again after a timeout or a checksum error
    /// (ours or the servo's). Overload is a condition, not an error: the answer is
    /// returned with it. Any other error bit is final.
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
            let faults = ErrorBits(bits.0 & !ErrorBits::OVERLOAD);
            if faults.is_empty() {
                return Ok(status);
            }
            last = self.error(Problem::ServoError { servo: id, bits });
            if faults != ErrorBits(ErrorBits::CHECKSUM) {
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
