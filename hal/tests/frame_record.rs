//! A frame's record in a log makes the frame again, wherever on the sensor it lies.
#![cfg(feature = "recording")]

use firmware::vision::{BayerPattern, Frame, PixelFormat, Window};
use hal::recording::FrameRecord;

#[test]
fn a_frame_at_u32_max_records_and_reads_back() {
    // Found by fuzzing (vision_frame): the crop overflowed, then lost the last row.
    let (pixels, max) = ([7u8; 16], u32::MAX);
    let format = PixelFormat::Bayer8(BayerPattern::Grbg);
    let frame = Frame::new(&pixels, 16, 1, 16, format, (max - 16, max - 1), (max, max), 0).unwrap();
    let window = Window { x: 1, y: max - 4096, width: max - 16, height: 24578 };
    // The whole frame, and the window's one column with the margin: three.
    for (searched, width) in [(None, 16), (Some(window), 3)] {
        let record = FrameRecord::of(&frame, searched);
        let again = record.frame((max, max)).unwrap();
        assert_eq!((again.width(), again.height(), again.offset()), (width, 1, (max - 16, max - 1)));
    }
}
