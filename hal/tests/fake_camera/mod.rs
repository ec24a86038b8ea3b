//! Aravis's fake GigE Vision camera (`arv-fake-gv-camera-0.8`, package aravis-tools) for
//! the tests that need a real GenICam device: hal's `tests/genicam.rs`, and host-sim's
//! `tests/rt_host_genicam.rs`, which includes this file by path.

use std::fs::File;
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub const FAKE: &str = "arv-fake-gv-camera-0.8";
pub const ADDRESS: &str = "127.0.0.1";
/// GigE Vision's control port.
const GVCP_PORT: u16 = 3956;
/// The fake camera's sensor.
pub const SENSOR: (u32, u32) = (2048, 2048);
/// The camera watchdog, frame periods, of the tests where losing the fake camera is the
/// test: 40, 0.2 s at 200 Hz (the default is 5). The fake camera (Aravis 0.8.26) now and
/// then sends nothing for 100 ms: its frame loop computes the wait as
/// `(next_timestamp_us - g_get_real_time ()) / 1000` in unsigned arithmetic, and when the
/// clock passes the frame's time between the loop's check and that line the difference
/// wraps and the wait takes its 100 ms cap (cut short only by a control packet). Seen about
/// once in 800 frames, on an idle machine too; a 20-period watchdog tripped on it.
pub const WATCHDOG_PERIODS: u32 = 40;

/// A fake camera of its own for one test. It can only listen on an interface's address
/// (127.0.0.1 here) and serves one controller: tests (and other processes running them,
/// hal's and eyecatch-rt's) take turns through a file lock.
pub struct FakeCamera {
    child: Child,
    _turn: File,
}

impl FakeCamera {
    /// Starts it on [`ADDRESS`], once the other tests' fake cameras are gone.
    pub fn start() -> Self {
        let path = std::env::temp_dir().join("eyecatch-arv-fake-gv-camera.lock");
        let turn = File::create(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        turn.lock().unwrap_or_else(|e| panic!("lock {}: {e}", path.display()));
        let child = match Command::new(FAKE)
            .args(["-i", ADDRESS])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
        {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => panic!(
                "{FAKE} not found: install the package aravis-tools (apt-get install aravis-tools); \
                 these tests need Aravis's fake GigE Vision camera"
            ),
            Err(e) => panic!("cannot start {FAKE}: {e}"),
        };
        let mut fake = Self { child, _turn: turn };
        fake.wait_until_it_answers();
        fake
    }

    /// Reads its GigE Vision version register (GVCP READREG of address 0) until it
    /// answers: then a controller can open it. The minute's limit only stops a broken test.
    fn wait_until_it_answers(&mut self) {
        let socket = UdpSocket::bind((ADDRESS, 0)).unwrap();
        socket.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
        // Header: command packet 0x4201, READREG_CMD 0x0080, 4 bytes of data, request 1;
        // then the register's address.
        let request = [0x42, 0x01, 0x00, 0x80, 0x00, 0x04, 0x00, 0x01, 0, 0, 0, 0];
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(60) {
            if let Ok(Some(status)) = self.child.try_wait() {
                panic!("{FAKE} -i {ADDRESS} exited at once ({status})");
            }
            // The port is closed until it binds it (ECONNREFUSED): try again.
            let _ = socket.send_to(&request, (ADDRESS, GVCP_PORT));
            let mut answer = [0u8; 64];
            // An answer packet 0x0000, READREG_ACK 0x0081, to request 1.
            if let Ok(n) = socket.recv(&mut answer)
                && n >= 12
                && answer[..4] == [0x00, 0x00, 0x00, 0x81]
                && answer[6..8] == [0x00, 0x01]
            {
                return;
            }
        }
        panic!("{FAKE} -i {ADDRESS} did not answer GVCP in a minute");
    }

    /// Kills it (a camera gone mid-stream).
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for FakeCamera {
    fn drop(&mut self) {
        self.kill();
    }
}
