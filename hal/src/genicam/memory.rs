//! The pool's memory: Aravis buffers over zeroed memory this crate allocates, and their
//! bytes as a slice. The only unsafe code of the camera backend: the aravis crate hands
//! out buffer memory as a raw pointer.
#![allow(unsafe_code)]

use std::boxed::Box;
use std::vec;
use std::vec::Vec;

/// The memory regions of the buffers made here: a buffer's bytes are read only if they
/// are one of these (initialised memory of a known length), never Aravis's own.
pub struct Pool {
    regions: Vec<(usize, usize)>,
}

impl Pool {
    /// `count` buffers of `len` zeroed bytes each, for Aravis to fill; each region is freed
    /// when Aravis drops its last reference to the buffer (the stream's, or ours).
    pub fn allocate(count: usize, len: usize) -> (Self, Vec<aravis::Buffer>) {
        let mut regions = Vec::with_capacity(count);
        let mut buffers = Vec::with_capacity(count);
        for _ in 0..count {
            let data: *mut [u8] = Box::into_raw(vec![0u8; len].into_boxed_slice());
            let ptr = data.cast::<u8>();
            regions.push((ptr as usize, len));
            buffers.push(aravis::Buffer::new_preallocated_owned(ptr, len, move || {
                // SAFETY: `data` came from `Box::into_raw` above, and Aravis calls this
                // destroy callback once, when the buffer is finalised: nothing uses the
                // memory any more.
                drop(unsafe { Box::from_raw(data) });
            }));
        }
        (Self { regions }, buffers)
    }

    /// The bytes of `buffer`, borrowed with it; `None` if it is not one of this pool's.
    /// `buffer` must be out of the stream (popped, not yet pushed back), as every buffer
    /// the camera holds is: the stream thread then does not write to it.
    pub fn bytes<'b>(&self, buffer: &'b aravis::Buffer) -> Option<&'b [u8]> {
        let (ptr, len) = buffer.data();
        if ptr.is_null() || !self.regions.contains(&(ptr as usize, len)) {
            return None;
        }
        // SAFETY: `ptr` and `len` are one of `allocate`'s regions: initialised (zeroed,
        // then written by the stream thread before it handed the buffer over) and alive
        // while `buffer` holds its reference, which the returned borrow does not outlive.
        // The buffer is out of the stream, so nothing writes to it while the slice lives.
        Some(unsafe { std::slice::from_raw_parts(ptr, len) })
    }
}
