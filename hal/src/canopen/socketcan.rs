//! The Linux SocketCAN transport (feature `socketcan`): a raw CAN socket on a named
//! interface (`can0`, `vcan0`), non-blocking, classic frames with 11-bit identifiers.

use core::time::Duration;
use std::io;
use std::string::{String, ToString};

use socketcan::{CanSocket, EmbeddedFrame, Socket, SocketOptions, StandardId};

use super::frame::{CanFrame, FrameTransport};

/// Error-frame classes reported as errors: bus-off and transmit timeout (the bus can no
/// longer carry our frames). Warnings and lost arbitration are not.
const ERROR_MASK: u32 = 0x40 | 0x01;
/// Frames of other kinds (29-bit, remote) skipped in one `receive` before giving up.
const MAX_SKIPPED: usize = 64;

/// What went wrong on a SocketCAN interface.
#[derive(Debug)]
pub struct SocketCanError {
    /// The interface.
    pub interface: String,
    /// What was being done: "open", "configure", "send", "receive".
    pub operation: &'static str,
    /// The problem.
    pub error: io::Error,
}

impl core::fmt::Display for SocketCanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "CAN interface {}: {} failed: {}", self.interface, self.operation, self.error)
    }
}

impl std::error::Error for SocketCanError {}

impl crate::Error for SocketCanError {
    /// The OS error's kind; a missing interface (ENODEV) or one that is down (ENETDOWN) is
    /// a disconnect, and so is a bus-off error frame.
    fn kind(&self) -> crate::ErrorKind {
        crate::ErrorKind::from(&self.error)
    }
}

/// An error frame (bus-off or a transmit timeout, [`ERROR_MASK`]) as the I/O error that
/// says what kind it is: bus-off is a link down until the controller restarts, a transmit
/// timeout a frame the bus did not take in time.
fn error_frame(e: &socketcan::errors::CanError) -> io::Error {
    use socketcan::errors::CanError;
    let kind = match e {
        CanError::BusOff => io::ErrorKind::NotConnected,
        CanError::TransmitTimeout => io::ErrorKind::TimedOut,
        _ => io::ErrorKind::Other,
    };
    io::Error::new(kind, e.to_string())
}

/// A [`FrameTransport`] over a SocketCAN raw socket.
pub struct SocketCanTransport {
    socket: CanSocket,
    interface: String,
}

impl SocketCanTransport {
    /// Opens `interface` (it must exist and be up: `ip link set can0 up type can bitrate
    /// 1000000`), non-blocking, reporting bus-off and transmit timeouts.
    pub fn open(interface: &str) -> Result<Self, SocketCanError> {
        let err = |operation, error| SocketCanError { interface: interface.to_string(), operation, error };
        let socket = CanSocket::open(interface).map_err(|e| err("open", e))?;
        socket.set_nonblocking(true).map_err(|e| err("configure", e))?;
        socket.set_error_filter(ERROR_MASK).map_err(|e| err("configure", e))?;
        Ok(Self { socket, interface: interface.to_string() })
    }

    /// The interface's name.
    pub fn interface(&self) -> &str {
        &self.interface
    }

    fn error(&self, operation: &'static str, error: io::Error) -> SocketCanError {
        SocketCanError { interface: self.interface.clone(), operation, error }
    }
}

impl FrameTransport for SocketCanTransport {
    type Error = SocketCanError;

    fn send(&mut self, frame: &CanFrame) -> Result<(), Self::Error> {
        let out = StandardId::new(frame.id()).and_then(|id| socketcan::CanFrame::new(id, frame.data()));
        let Some(out) = out else {
            return Err(
                self.error("send", io::Error::new(io::ErrorKind::InvalidInput, "not a CAN 2.0A frame"))
            );
        };
        // Non-blocking: a full transmit queue is an error (the bus is overloaded or off).
        self.socket.write_frame(&out).map_err(|e| self.error("send", e))
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<CanFrame>, Self::Error> {
        for _ in 0..MAX_SKIPPED {
            let read = if timeout.is_zero() {
                self.socket.read_frame()
            } else {
                self.socket.read_frame_timeout(timeout)
            };
            let frame = match read {
                Ok(f) => f,
                Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {
                    return Ok(None);
                }
                Err(e) => return Err(self.error("receive", e)),
            };
            match frame {
                socketcan::CanFrame::Data(d) => {
                    if let socketcan::Id::Standard(id) = d.id()
                        && let Some(f) = CanFrame::new(id.as_raw(), d.data())
                    {
                        return Ok(Some(f));
                    }
                }
                socketcan::CanFrame::Error(e) => {
                    return Err(self.error("receive", error_frame(&e.into_error())));
                }
                socketcan::CanFrame::Remote(_) => {}
            }
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Error, ErrorKind};
    use std::format;

    #[test]
    fn a_missing_interface_is_named_in_the_error() {
        // This machine has no vcan module; on one that has, pick a name that cannot exist.
        let name = if std::path::Path::new("/sys/class/net/vcan0").exists() { "nosuchcan9" } else { "vcan0" };
        let Err(e) = SocketCanTransport::open(name) else { panic!("{name} opened") };
        assert_eq!((e.interface.as_str(), e.operation), (name, "open"));
        let text = format!("{e}");
        assert!(text.contains(name) && text.contains("open"), "{text}");
        // No such interface: nothing to talk to until it is plugged in and up.
        assert_eq!(e.kind(), ErrorKind::Disconnected, "{e:?}");
    }

    // Error frames need a CAN controller: the ones the filter lets through, as `receive`
    // turns them into errors.
    #[test]
    fn bus_off_is_a_disconnect_and_a_transmit_timeout_a_timeout() {
        use socketcan::errors::CanError;
        let error = |e: CanError| SocketCanError {
            interface: "can0".to_string(),
            operation: "receive",
            error: error_frame(&e),
        };
        assert_eq!(error(CanError::BusOff).kind(), ErrorKind::Disconnected);
        assert_eq!(error(CanError::TransmitTimeout).kind(), ErrorKind::Timeout);
        assert_eq!(error(CanError::NoAck).kind(), ErrorKind::Other);
        assert!(format!("{}", error(CanError::BusOff)).contains("bus off"));
    }
}
