//! Classic CAN frames (CAN 2.0A: 11-bit identifiers, up to 8 data bytes) and the transport
//! they travel over. The protocol layer sees nothing else of the bus.

use core::time::Duration;

/// A classic CAN 2.0A data frame. The fields are private so that the identifier is always
/// 11 bits and the length at most 8: decoders can slice `data()` without checks.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct CanFrame {
    id: u16,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// The largest 11-bit identifier.
    pub const MAX_ID: u16 = 0x7FF;

    /// A frame, or `None` if `id` is wider than 11 bits or `data` longer than 8 bytes.
    pub fn new(id: u16, data: &[u8]) -> Option<Self> {
        if id > Self::MAX_ID || data.len() > 8 {
            return None;
        }
        let mut bytes = [0; 8];
        bytes.get_mut(..data.len())?.copy_from_slice(data);
        Some(Self { id, len: data.len() as u8, data: bytes })
    }

    /// For identifiers and lengths the caller built from constants: the id is masked to 11
    /// bits and the data cut at 8 bytes (never a panic, never an invalid frame).
    pub(crate) fn masked(id: u16, data: &[u8]) -> Self {
        let len = data.len().min(8);
        let mut bytes = [0; 8];
        for (b, d) in bytes.iter_mut().zip(data) {
            *b = *d;
        }
        Self { id: id & Self::MAX_ID, len: len as u8, data: bytes }
    }

    /// The 11-bit identifier (COB-ID).
    pub fn id(&self) -> u16 {
        self.id
    }

    /// The data bytes (0 to 8).
    pub fn data(&self) -> &[u8] {
        // `len <= 8` by construction; the fallback only keeps this free of panics.
        self.data.get(..usize::from(self.len)).unwrap_or(&self.data)
    }
}

impl core::fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{:03X}#", self.id)?;
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// Where frames go and come from: a SocketCAN interface, or a simulated bus.
pub trait FrameTransport {
    /// What can go wrong; its `Debug` names the interface and the problem, its kind is
    /// the arm's when the transport fails under it.
    type Error: crate::Error;

    /// Queues one frame for transmission; must not wait for the bus.
    fn send(&mut self, frame: &CanFrame) -> Result<(), Self::Error>;

    /// The next received frame, waiting at most `timeout` (`Duration::ZERO`: only what is
    /// already there). `Ok(None)`: nothing arrived in time.
    fn receive(&mut self, timeout: Duration) -> Result<Option<CanFrame>, Self::Error>;
}

impl<T: FrameTransport + ?Sized> FrameTransport for &mut T {
    type Error = T::Error;

    fn send(&mut self, frame: &CanFrame) -> Result<(), Self::Error> {
        (**self).send(frame)
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<CanFrame>, Self::Error> {
        (**self).receive(timeout)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::format;

    #[test]
    fn rejects_wide_ids_and_long_data() {
        assert!(CanFrame::new(0x800, &[]).is_none());
        assert!(CanFrame::new(0x7FF, &[0; 9]).is_none());
        let f = CanFrame::new(0x181, &[1, 2, 3]).unwrap();
        assert_eq!((f.id(), f.data()), (0x181, &[1u8, 2, 3][..]));
        assert_eq!(format!("{f:?}"), "181#010203");
    }
}
