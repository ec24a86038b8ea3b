//! The few Linux x86_64 system calls this binary makes, raw: it has no C runtime to make
//! them through (libc is linked only for `memcpy` & co.).

use core::arch::asm;
use core::fmt;

const SYS_WRITE: usize = 1;
const SYS_GETRLIMIT: usize = 97;
const SYS_EXIT_GROUP: usize = 231;
const RLIMIT_STACK: usize = 3;

/// Standard output and standard error.
pub const STDOUT: usize = 1;
/// See [`STDOUT`].
pub const STDERR: usize = 2;

/// Writes all of `bytes` to `fd`, or as much as the kernel takes before an error (there is
/// nowhere to report one).
pub fn write_all(fd: usize, mut bytes: &[u8]) {
    while !bytes.is_empty() {
        let written: isize;
        // SAFETY: write(2) only reads `bytes.len()` bytes at `bytes.as_ptr()`, a live
        // slice; the `syscall` instruction clobbers rcx and r11, declared here.
        unsafe {
            asm!(
                "syscall",
                inlateout("rax") SYS_WRITE => written,
                in("rdi") fd,
                in("rsi") bytes.as_ptr(),
                in("rdx") bytes.len(),
                lateout("rcx") _,
                lateout("r11") _,
                options(nostack, readonly),
            );
        }
        match usize::try_from(written).ok().filter(|&n| n > 0).and_then(|n| bytes.get(n..)) {
            Some(rest) => bytes = rest,
            None => return,
        }
    }
}

/// Ends the process with `status` (exit_group(2): every thread, no atexit handlers).
pub fn exit(status: u8) -> ! {
    // SAFETY: exit_group(2) takes one integer, touches no memory of ours and does not
    // return.
    unsafe {
        asm!("syscall", in("rax") SYS_EXIT_GROUP, in("rdi") usize::from(status), options(noreturn, nostack));
    }
}

/// The soft limit on the main thread's stack, bytes (`u64::MAX`: unlimited), if the kernel
/// tells it.
pub fn stack_limit() -> Option<u64> {
    let mut limit = [0u64; 2]; // struct rlimit { rlim_cur, rlim_max }
    let status: isize;
    // SAFETY: getrlimit(2) writes one struct rlimit, two u64, to `limit`, which is that
    // big and lives across the call; rcx and r11 are clobbered by `syscall`.
    unsafe {
        asm!(
            "syscall",
            inlateout("rax") SYS_GETRLIMIT => status,
            in("rdi") RLIMIT_STACK,
            in("rsi") limit.as_mut_ptr(),
            lateout("rcx") _,
            lateout("r11") _,
            options(nostack),
        );
    }
    (status == 0).then_some(limit[0])
}

/// A `core::fmt` sink to a file descriptor through a small buffer (no allocation),
/// flushed when full and when dropped.
pub struct Out {
    fd: usize,
    buf: [u8; 256],
    len: usize,
}

impl Out {
    /// A sink to `fd`.
    pub fn new(fd: usize) -> Self {
        Self { fd, buf: [0; 256], len: 0 }
    }

    fn flush(&mut self) {
        write_all(self.fd, self.buf.get(..self.len).unwrap_or(&[]));
        self.len = 0;
    }
}

impl fmt::Write for Out {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for &b in s.as_bytes() {
            if self.len == self.buf.len() {
                self.flush();
            }
            if let Some(slot) = self.buf.get_mut(self.len) {
                *slot = b;
                self.len += 1;
            }
        }
        Ok(())
    }
}

impl Drop for Out {
    fn drop(&mut self) {
        self.flush();
    }
}

/// `say!(fd, "...", args)`: one formatted line to `fd`.
macro_rules! say {
    ($fd:expr, $($arg:tt)*) => {{
        use core::fmt::Write as _;
        let _ = writeln!($crate::sys::Out::new($fd), $($arg)*);
    }};
}
pub(crate) use say;
