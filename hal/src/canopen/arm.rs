//! [`CanopenArm`]: the seven CiA 402 drives behind [`crate::Arm`].

use core::time::Duration;
use std::vec::Vec;

use firmware::catcher::{ArmCommand, ArmState, JOINTS, Joints, TICK_NS};

use super::CanopenError;
use super::cia402::{self, DriveState, Want, controlword};
use super::codec::{self, Emergency, Incoming, NmtCommand, NmtState, SdoReply};
use super::config::{ArmConfig, drive_setup};
use super::frame::{CanFrame, FrameTransport};
use crate::{Arm, Clock, ErrorType};

/// Frames taken from one bus in one `read`: a cycle brings 2 TPDOs per drive plus
/// heartbeats and the odd EMCY; the bound keeps a babbling node from stalling the tick.
const MAX_FRAMES_PER_READ: usize = 128;
/// Frames looked at while waiting for one SDO response.
const MAX_FRAMES_PER_SDO: usize = 1024;

/// One drive as the controller last heard it.
#[derive(Clone, Copy, Debug)]
struct Drive {
    statusword: Option<u16>,
    position: i32,
    velocity: i32,
    /// Bit 0: TPDO1, bit 1: TPDO2 received since the last SYNC.
    got: u8,
    /// Consecutive SYNCs without both TPDOs.
    missed: u32,
    heartbeat: Option<NmtState>,
    ticks_since_heartbeat: u32,
    last_controlword: u16,
    last_target: Option<i32>,
    /// It has been in Operation enabled (since the start or the last recovery).
    enabled: bool,
    want: Want,
    emergency: Option<Emergency>,
    unreported_emergency: bool,
    malformed: Option<(u16, usize)>,
}

impl Drive {
    const NEW: Self = Self {
        statusword: None,
        position: 0,
        velocity: 0,
        got: 0,
        missed: 0,
        heartbeat: None,
        ticks_since_heartbeat: 0,
        last_controlword: controlword::DISABLE_VOLTAGE,
        last_target: None,
        enabled: false,
        want: Want::Operation,
        emergency: None,
        unreported_emergency: false,
        malformed: None,
    };

    fn state(&self) -> Option<DriveState> {
        self.statusword.and_then(DriveState::from_statusword)
    }
}

/// The arm: seven CiA 402 drives in cyclic synchronous position, on one or more CAN buses.
///
/// The controller is the SYNC producer: [`Arm::send`] writes every drive's RPDOs, then a
/// SYNC on every bus (and every `controller_heartbeat_ticks` its heartbeat); the drives
/// take the targets at that SYNC and answer with their TPDOs, sampled at it, which the
/// next tick's [`Arm::read`] collects, stamped with the SYNC's time. Until every drive is
/// in Operation enabled, `read` runs the cycle itself (targets held at the actual
/// positions, the controlword stepping the state machine) and returns `None`; so does a
/// tick without `send`, keeping the drives' deadlines fed. The firmware wants a state
/// from its first tick, so the bring-up ([`Self::enable`], or [`Self::enable_step`] per
/// tick) runs between [`Self::configure`] and the runner.
pub struct CanopenArm<T, K> {
    buses: Vec<T>,
    clock: K,
    config: ArmConfig,
    drives: [Drive; JOINTS],
    cycles: u64,
    sync_stamp_ns: u64,
    /// A SYNC went out since the last `read`: its TPDOs are due.
    awaiting: bool,
    /// Every drive has reached Operation enabled: the cycle is `send`'s.
    running: bool,
}

type Res<T, X> = Result<X, CanopenError<<T as FrameTransport>::Error>>;

impl<T: FrameTransport, K: Clock> CanopenArm<T, K> {
    /// Configures every drive over SDO (in Pre-operational: CSP, 2 ms interpolation,
    /// heartbeats, quick stop on abort connection, the PDO mapping; see
    /// [`drive_setup`]), checks that each is a CiA 402 device now in CSP, and starts them
    /// (NMT Operational). Blocks for at most `sdo_timeout_ms` per SDO: call it before the
    /// ticks start, never in one. `buses[i]` is the transport of `DriveConfig::bus == i`.
    pub fn configure(mut buses: Vec<T>, mut clock: K, config: ArmConfig) -> Res<T, Self> {
        config.validate().map_err(CanopenError::Config)?;
        if buses.len() < config.buses() {
            return Err(CanopenError::Config("buses: fewer transports than the drives' bus indices"));
        }
        for d in &config.drives {
            let Some(bus) = buses.get_mut(d.bus) else { continue };
            let mut sdo =
                Sdo { bus, index: d.bus, node: d.node, clock: &mut clock, timeout_ms: config.sdo_timeout_ms };
            sdo.send(&codec::nmt(NmtCommand::PreOperational, d.node))?;
            let device_type = sdo.read(0x1000, 0)?;
            // The low 16 bits are the device profile: 402 (0x0192) for drives.
            if device_type & 0xFFFF != 402 {
                return Err(CanopenError::Unexpected {
                    node: d.node,
                    index: 0x1000,
                    sub: 0,
                    value: device_type,
                });
            }
            for o in drive_setup(&config, d.node) {
                sdo.write(o.index, o.sub, o.value, o.size)?;
            }
            // Modes of operation display: the drive really is in CSP.
            let mode = sdo.read(0x6061, 0)?;
            if mode & 0xFF != 8 {
                return Err(CanopenError::Unexpected { node: d.node, index: 0x6061, sub: 0, value: mode });
            }
        }
        for d in &config.drives {
            if let Some(bus) = buses.get_mut(d.bus) {
                bus.send(&codec::nmt(NmtCommand::Start, d.node))
                    .map_err(|error| CanopenError::Transport { bus: d.bus, error })?;
            }
        }
        Ok(Self {
            buses,
            clock,
            config,
            drives: [Drive::NEW; JOINTS],
            cycles: 0,
            sync_stamp_ns: 0,
            awaiting: false,
            running: false,
        })
    }

    /// One 2 ms tick of the bring-up, before the runner starts (the firmware wants an arm
    /// state from its first tick): the cycle that steps every drive to Operation enabled.
    /// Returns the first state once all are enabled, and then leaves a holding cycle on
    /// the bus, so the runner's first `read` has a state. The runner must start within
    /// the RPDO deadline (`rpdo_deadline_ms`), or the drives quick-stop.
    pub fn enable_step(&mut self) -> Res<T, Option<ArmState>> {
        let state = self.read()?;
        if let Some(s) = &state {
            self.send(&ArmCommand { q: s.q, qdot: Joints::zeros() })?;
        }
        Ok(state)
    }

    /// The bring-up on a real clock: [`Self::enable_step`] every 2 ms for at most
    /// `max_ticks` ticks; the error names the first drive not enabled by then.
    pub fn enable(&mut self, max_ticks: u32) -> Res<T, ArmState> {
        let mut due = self.clock.now_ns();
        for _ in 0..max_ticks {
            if let Some(state) = self.enable_step()? {
                return Ok(state);
            }
            due = due.saturating_add(TICK_NS);
            // A clock that cannot wait only makes the bring-up fail by its tick count.
            let _ = self.clock.wait_until(due);
        }
        let (node, state) = self
            .drives
            .iter()
            .zip(&self.config.drives)
            .find(|(d, _)| d.state() != Some(DriveState::OperationEnabled))
            .map_or((0, None), |(d, c)| (c.node, d.state()));
        Err(CanopenError::NotEnabled { node, state })
    }

    /// The transport of bus `bus`.
    pub fn transport(&self, bus: usize) -> Option<&T> {
        self.buses.get(bus)
    }

    /// The transport of bus `bus`, mutable.
    pub fn transport_mut(&mut self, bus: usize) -> Option<&mut T> {
        self.buses.get_mut(bus)
    }

    /// The configuration.
    pub fn config(&self) -> &ArmConfig {
        &self.config
    }

    /// Every drive has reached Operation enabled (since the start).
    pub fn is_running(&self) -> bool {
        self.running
    }

    /// The CiA 402 state joint `joint`'s drive last reported.
    pub fn drive_state(&self, joint: usize) -> Option<DriveState> {
        self.drives.get(joint).and_then(Drive::state)
    }

    /// The operator's recovery, with the arm at rest: drives in Fault get a fault reset,
    /// and every drive that left operation is enabled again (targets at its actual
    /// position). Never done automatically: a drive that stopped stays stopped.
    pub fn recover(&mut self) {
        for d in &mut self.drives {
            if d.want == Want::Disabled || d.state() == Some(DriveState::Fault) {
                d.want = Want::FaultReset;
                d.enabled = false;
                d.missed = 0;
            }
        }
    }

    fn transport_error(bus: usize) -> impl FnOnce(T::Error) -> CanopenError<T::Error> {
        move |error| CanopenError::Transport { bus, error }
    }

    /// Takes what the buses delivered since the last call, without waiting.
    fn drain(&mut self) -> Res<T, ()> {
        for (b, bus) in self.buses.iter_mut().enumerate() {
            for _ in 0..MAX_FRAMES_PER_READ {
                let Some(frame) = bus.receive(Duration::ZERO).map_err(Self::transport_error(b))? else {
                    break;
                };
                let incoming = codec::classify(&frame);
                let node = match incoming {
                    Incoming::Tpdo(_, n, _) | Incoming::Heartbeat(n, _) | Incoming::Emergency(n, _) => n,
                    _ => continue,
                };
                // Frames of nodes that are not ours (or on another bus) are not ours to judge.
                let Some(j) = self.config.drives.iter().position(|d| d.node == node && d.bus == b) else {
                    continue;
                };
                let Some(d) = self.drives.get_mut(j) else { continue };
                let bad = Some((frame.id(), frame.data().len()));
                match incoming {
                    Incoming::Tpdo(1, _, data) => match codec::tpdo1(data) {
                        Some((sw, pos)) => {
                            d.statusword = Some(sw);
                            d.position = pos;
                            d.got |= 1;
                        }
                        None => d.malformed = bad,
                    },
                    Incoming::Tpdo(2, _, data) => match codec::tpdo2(data) {
                        Some(v) => {
                            d.velocity = v;
                            d.got |= 2;
                        }
                        None => d.malformed = bad,
                    },
                    Incoming::Heartbeat(_, Some(state)) => {
                        d.heartbeat = Some(state);
                        d.ticks_since_heartbeat = 0;
                    }
                    Incoming::Emergency(_, Some(e)) => {
                        // Code 0x0000 is "error reset": the drive's errors cleared.
                        d.unreported_emergency = e.code != 0;
                        d.emergency = (e.code != 0).then_some(e);
                    }
                    Incoming::Heartbeat(_, None) | Incoming::Emergency(_, None) => d.malformed = bad,
                    // TPDO 3 and 4 are switched off by the setup; a stray one is ignored.
                    _ => {}
                }
            }
        }
        Ok(())
    }

    /// The checks of one tick over what `drain` collected; the first problem, in joint
    /// order, is the error. Latches drives that left operation.
    fn evaluate(&mut self) -> Res<T, Option<ArmState>> {
        let awaited = core::mem::take(&mut self.awaiting);
        let k = self.config.silent_ticks;
        let lost = self.config.drive_heartbeat_lost_ticks;
        let mut first: Option<CanopenError<T::Error>> = None;
        for (d, c) in self.drives.iter_mut().zip(&self.config.drives) {
            let node = c.node;
            d.ticks_since_heartbeat = d.ticks_since_heartbeat.saturating_add(1);
            if awaited {
                d.missed = if d.got == 3 { 0 } else { d.missed.saturating_add(1) };
            }
            let state = d.state();
            if state == Some(DriveState::OperationEnabled) {
                d.enabled = true;
                if d.want == Want::FaultReset {
                    d.want = Want::Operation;
                }
            }
            let problem = if let Some((cob_id, len)) = d.malformed.take() {
                Some(CanopenError::Malformed { node, cob_id, len })
            } else if let (true, Some(e)) = (core::mem::take(&mut d.unreported_emergency), d.emergency) {
                Some(CanopenError::Emergency { node, emergency: e })
            } else if d.missed > k {
                Some(CanopenError::Silent { node, ticks: d.missed })
            } else if d.ticks_since_heartbeat > lost {
                Some(CanopenError::HeartbeatLost { node, ticks: d.ticks_since_heartbeat })
            } else if let Some(s) = d.heartbeat.filter(|s| *s != NmtState::Operational) {
                Some(CanopenError::NmtState { node, state: s })
            } else if matches!(state, Some(DriveState::Fault | DriveState::FaultReactionActive)) {
                Some(CanopenError::Fault { node, code: d.emergency.map(|e| e.code) })
            } else if d.enabled && state != Some(DriveState::OperationEnabled) {
                Some(CanopenError::LeftOperation { node, state, statusword: d.statusword.unwrap_or(0) })
            } else {
                None
            };
            if let Some(p) = problem {
                // Whatever went wrong, a drive that was running is not re-enabled behind
                // the firmware's back.
                if d.enabled && d.want != Want::FaultReset {
                    d.want = Want::Disabled;
                }
                first.get_or_insert(p);
            }
        }
        let fresh = awaited && self.drives.iter().all(|d| d.got == 3);
        for d in &mut self.drives {
            d.got = 0;
        }
        self.running |= self.drives.iter().all(|d| d.enabled);
        if let Some(e) = first {
            return Err(e);
        }
        if !(fresh && self.running) {
            return Ok(None);
        }
        let mut q = Joints::zeros();
        let mut qdot = Joints::zeros();
        for (((d, c), q), qdot) in
            self.drives.iter().zip(&self.config.drives).zip(q.iter_mut()).zip(qdot.iter_mut())
        {
            *q = (f64::from(d.position) - f64::from(c.zero_counts)) / c.counts_per_unit;
            *qdot = f64::from(d.velocity) / c.counts_per_unit;
        }
        Ok(Some(ArmState { stamp_ns: self.sync_stamp_ns, q, qdot }))
    }

    /// One bus cycle: each drive's RPDOs (controlword from the state machine; `targets`
    /// only for drives in Operation enabled, others hold their actual position), then
    /// SYNC and, when due, the heartbeat, on every bus.
    fn cycle(&mut self, targets: Option<&[(i32, i32); JOINTS]>) -> Res<T, ()> {
        for (j, (d, c)) in self.drives.iter_mut().zip(&self.config.drives).enumerate() {
            // A drive not heard from yet gets nothing: its target would be a guess.
            if d.statusword.is_none() {
                continue;
            }
            let state = d.state();
            let cw = cia402::step(state, d.want, d.last_controlword);
            let following =
                state == Some(DriveState::OperationEnabled) && cw == controlword::ENABLE_OPERATION;
            let (position, velocity) = match (following, targets.and_then(|t| t.get(j))) {
                (true, Some(t)) => *t,
                (true, None) => (d.last_target.unwrap_or(d.position), 0),
                (false, _) => (d.position, 0),
            };
            let bus = self.buses.get_mut(c.bus).ok_or(CanopenError::Config("drives[].bus: no such bus"))?;
            bus.send(&codec::rpdo1(c.node, cw, position)).map_err(Self::transport_error(c.bus))?;
            bus.send(&codec::rpdo2(c.node, velocity)).map_err(Self::transport_error(c.bus))?;
            d.last_controlword = cw;
            d.last_target = Some(position);
        }
        let heartbeat = self.cycles.is_multiple_of(u64::from(self.config.controller_heartbeat_ticks.max(1)));
        self.sync_stamp_ns = self.clock.now_ns();
        for (b, bus) in self.buses.iter_mut().enumerate() {
            bus.send(&codec::sync()).map_err(Self::transport_error(b))?;
            if heartbeat {
                let hb = codec::heartbeat(self.config.controller_node, NmtState::Operational);
                bus.send(&hb).map_err(Self::transport_error(b))?;
            }
        }
        self.cycles += 1;
        self.awaiting = true;
        Ok(())
    }
}

impl<T: FrameTransport, K: Clock> ErrorType for CanopenArm<T, K> {
    type Error = CanopenError<T::Error>;
}

impl<T: FrameTransport, K: Clock> Arm for CanopenArm<T, K> {
    /// The joint state the drives sampled at the last SYNC, once all of them answered;
    /// `None` while enabling, or when a TPDO was lost (tolerated for `silent_ticks`).
    fn read(&mut self) -> Result<Option<ArmState>, Self::Error> {
        let sent_since_last_read = self.awaiting;
        self.drain()?;
        let result = self.evaluate();
        // Nobody ran this tick's cycle yet (enabling, or no `send` last tick): run a
        // holding one, so the drives' RPDO deadline and SYNC never lapse.
        if !self.running || !sent_since_last_read {
            self.cycle(None)?;
        }
        result
    }

    /// Writes the targets (position from `q`, velocity offset from `qdot`, in counts) and
    /// ends the cycle with SYNC; once per tick, after `read`. A value that does not fit
    /// the drive's 32 bits is an error naming the node, and nothing is sent.
    fn send(&mut self, command: &ArmCommand) -> Result<(), Self::Error> {
        if !self.running || self.awaiting {
            // `read` owns the cycle until every drive is enabled, and ran this tick's
            // when the last tick had no `send`: one SYNC per tick, this command waits.
            return Ok(());
        }
        let mut targets = [(0i32, 0i32); JOINTS];
        for (j, ((t, c), (q, qdot))) in targets
            .iter_mut()
            .zip(&self.config.drives)
            .zip(command.q.iter().zip(command.qdot.iter()))
            .enumerate()
        {
            let position = f64::from(c.zero_counts) + q * c.counts_per_unit;
            let velocity = qdot * c.counts_per_unit;
            match (to_i32(position), to_i32(velocity)) {
                (Some(p), Some(v)) => *t = (p, v),
                _ => return Err(CanopenError::Command { node: c.node, joint: j }),
            }
        }
        self.cycle(Some(&targets))
    }
}

/// Rounds to the nearest count; `None` if not finite or outside i32.
fn to_i32(x: f64) -> Option<i32> {
    let r = x.round();
    (r.is_finite() && r >= f64::from(i32::MIN) && r <= f64::from(i32::MAX)).then_some(r as i32)
}

/// One drive's SDO channel during configuration.
struct Sdo<'a, T, K> {
    bus: &'a mut T,
    index: usize,
    node: u8,
    clock: &'a mut K,
    timeout_ms: u32,
}

impl<T: FrameTransport, K: Clock> Sdo<'_, T, K> {
    fn send(&mut self, frame: &CanFrame) -> Res<T, ()> {
        let bus = self.index;
        self.bus.send(frame).map_err(|error| CanopenError::Transport { bus, error })
    }

    fn write(&mut self, index: u16, sub: u8, value: u32, size: u8) -> Res<T, ()> {
        self.send(&codec::sdo_download(self.node, index, sub, value, size))?;
        match self.reply(index, sub)? {
            SdoReply::Downloaded => Ok(()),
            SdoReply::Abort(code) => Err(CanopenError::SdoAbort { node: self.node, index, sub, code }),
            SdoReply::Uploaded(..) => Err(CanopenError::SdoProtocol { node: self.node, index, sub }),
        }
    }

    fn read(&mut self, index: u16, sub: u8) -> Res<T, u32> {
        self.send(&codec::sdo_upload(self.node, index, sub))?;
        match self.reply(index, sub)? {
            SdoReply::Uploaded(value, _) => Ok(value),
            SdoReply::Abort(code) => Err(CanopenError::SdoAbort { node: self.node, index, sub, code }),
            SdoReply::Downloaded => Err(CanopenError::SdoProtocol { node: self.node, index, sub }),
        }
    }

    /// Waits for the node's response about `index:sub`, skipping other traffic, until the
    /// deadline on the arm's clock.
    fn reply(&mut self, index: u16, sub: u8) -> Res<T, SdoReply> {
        let node = self.node;
        let deadline = self.clock.now_ns().saturating_add(u64::from(self.timeout_ms) * 1_000_000);
        for _ in 0..MAX_FRAMES_PER_SDO {
            let left = deadline.saturating_sub(self.clock.now_ns());
            if left == 0 {
                break;
            }
            let bus = self.index;
            let frame = self
                .bus
                .receive(Duration::from_nanos(left))
                .map_err(|error| CanopenError::Transport { bus, error })?;
            let Some(frame) = frame else { break };
            if let Incoming::SdoResponse(n, data) = codec::classify(&frame)
                && n == node
            {
                match codec::sdo_reply(data, index, sub) {
                    Ok(Some(reply)) => return Ok(reply),
                    Ok(None) => continue,
                    Err(_) => return Err(CanopenError::SdoProtocol { node, index, sub }),
                }
            }
        }
        Err(CanopenError::SdoTimeout { node, index, sub })
    }
}
