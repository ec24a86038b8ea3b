//! A Linux serial port through termios: raw, 8N1, 1 Mbit/s, non-blocking with `ppoll`
//! deadlines. The only unsafe code of the hand: each block is one libc call on an fd this
//! type owns, or on a struct it just initialised.
#![allow(unsafe_code)]

use core::time::Duration;
use std::ffi::CString;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::string::{String, ToString};
use std::time::Instant;

use super::{DynamixelError, Port, Problem};

/// How long a write may wait for room in the port's output buffer.
const WRITE_TIMEOUT: Duration = Duration::from_millis(100);
/// Retries of a call interrupted by a signal.
const EINTR_RETRIES: usize = 16;

/// An open serial port.
#[derive(Debug)]
pub struct SerialPort {
    fd: OwnedFd,
    device: String,
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

impl SerialPort {
    /// Opens `path` at 1 Mbit/s, raw mode, and drops anything already received.
    pub fn open(path: &str) -> Result<Self, DynamixelError> {
        Self::open_at(path, libc::B1000000)
    }

    /// Opens `path` at a termios speed constant (`libc::B57600`...).
    pub fn open_at(path: &str, speed: libc::speed_t) -> Result<Self, DynamixelError> {
        let fail = |problem| DynamixelError { device: path.to_string(), problem };
        let os = |during| fail(Problem::Os { during, errno: errno() });
        let c_path = CString::new(path).map_err(|_| fail(Problem::InvalidPath))?;
        let flags = libc::O_RDWR | libc::O_NOCTTY | libc::O_NONBLOCK | libc::O_CLOEXEC;
        // SAFETY: a NUL-terminated path; the fd returned is owned at once.
        let raw = unsafe { libc::open(c_path.as_ptr(), flags) };
        if raw < 0 {
            return Err(os("open"));
        }
        // SAFETY: `raw` is a freshly opened fd nothing else owns.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        // SAFETY: termios is plain data; tcgetattr fills it before it is used.
        let mut tio: libc::termios = unsafe { core::mem::zeroed() };
        // SAFETY: valid fd, valid pointer to a termios.
        if unsafe { libc::tcgetattr(fd.as_raw_fd(), &mut tio) } != 0 {
            return Err(os("tcgetattr (not a terminal?)"));
        }
        // SAFETY: pointer to a valid termios.
        unsafe { libc::cfmakeraw(&mut tio) };
        tio.c_cflag |= libc::CLOCAL | libc::CREAD;
        tio.c_cflag &= !(libc::CSTOPB | libc::CRTSCTS);
        tio.c_cc[libc::VMIN] = 0;
        tio.c_cc[libc::VTIME] = 0;
        // SAFETY: pointer to a valid termios.
        if unsafe { libc::cfsetispeed(&mut tio, speed) } != 0
            || unsafe { libc::cfsetospeed(&mut tio, speed) } != 0
        {
            return Err(os("cfsetspeed"));
        }
        // SAFETY: valid fd, valid termios.
        if unsafe { libc::tcsetattr(fd.as_raw_fd(), libc::TCSANOW, &tio) } != 0 {
            return Err(os("tcsetattr"));
        }
        let port = Self { fd, device: path.to_string() };
        port.discard_input_inner()?;
        Ok(port)
    }

    fn error(&self, problem: Problem) -> DynamixelError {
        DynamixelError { device: self.device.clone(), problem }
    }

    /// An errno as the problem it is: EIO and friends mean the device went away.
    fn os(&self, during: &'static str, errno: i32) -> DynamixelError {
        match errno {
            libc::EIO | libc::ENXIO | libc::ENODEV => self.error(Problem::Disconnected),
            _ => self.error(Problem::Os { during, errno }),
        }
    }

    /// Waits up to `timeout` for `events`; Ok(false) on timeout.
    fn wait(&self, events: libc::c_short, timeout: Duration) -> Result<bool, DynamixelError> {
        let deadline = Instant::now() + timeout;
        for _ in 0..EINTR_RETRIES {
            let left = deadline.saturating_duration_since(Instant::now());
            let ts = libc::timespec {
                tv_sec: libc::time_t::try_from(left.as_secs()).unwrap_or(libc::time_t::MAX),
                // Below 10^9: fits a c_long on every target.
                tv_nsec: left.subsec_nanos() as libc::c_long,
            };
            let mut pfd = libc::pollfd { fd: self.fd.as_raw_fd(), events, revents: 0 };
            // SAFETY: one valid pollfd, a valid timespec, no signal mask.
            let n = unsafe { libc::ppoll(&mut pfd, 1, &ts, core::ptr::null()) };
            if n < 0 {
                let e = errno();
                if e == libc::EINTR {
                    continue;
                }
                return Err(self.os("poll", e));
            }
            if n == 0 {
                return Ok(false);
            }
            if pfd.revents & events != 0 {
                return Ok(true);
            }
            // Hang-up or error without data: the other end is gone.
            return Err(self.error(Problem::Disconnected));
        }
        Ok(false)
    }

    fn discard_input_inner(&self) -> Result<(), DynamixelError> {
        // SAFETY: valid fd.
        if unsafe { libc::tcflush(self.fd.as_raw_fd(), libc::TCIFLUSH) } != 0 {
            return Err(self.os("tcflush", errno()));
        }
        Ok(())
    }
}

impl Port for SerialPort {
    fn device(&self) -> &str {
        &self.device
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), DynamixelError> {
        let mut rest = bytes;
        // Each pass writes at least a byte, or waits for room and counts against the bound.
        for _ in 0..bytes.len() + EINTR_RETRIES {
            if rest.is_empty() {
                return Ok(());
            }
            // SAFETY: valid fd; the pointer and length are those of `rest`.
            let n = unsafe { libc::write(self.fd.as_raw_fd(), rest.as_ptr().cast(), rest.len()) };
            if let Ok(n) = usize::try_from(n) {
                rest = rest.get(n..).unwrap_or_default();
                continue;
            }
            match errno() {
                libc::EINTR => {}
                libc::EAGAIN => {
                    if !self.wait(libc::POLLOUT, WRITE_TIMEOUT)? {
                        return Err(self.error(Problem::WriteTimeout));
                    }
                }
                e => return Err(self.os("write", e)),
            }
        }
        if rest.is_empty() { Ok(()) } else { Err(self.error(Problem::WriteTimeout)) }
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, DynamixelError> {
        if buf.is_empty() || !self.wait(libc::POLLIN, timeout)? {
            return Ok(0);
        }
        // SAFETY: valid fd; the pointer and length are those of `buf`.
        let n = unsafe { libc::read(self.fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        match usize::try_from(n) {
            // Readable but end of file: hung up.
            Ok(0) => Err(self.error(Problem::Disconnected)),
            Ok(n) => Ok(n),
            Err(_) => match errno() {
                libc::EINTR | libc::EAGAIN => Ok(0),
                e => Err(self.os("read", e)),
            },
        }
    }

    fn discard_input(&mut self) -> Result<(), DynamixelError> {
        self.discard_input_inner()
    }
}
