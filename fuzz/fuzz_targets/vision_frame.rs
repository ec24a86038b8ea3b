//! Frames from a camera: the frame checks on arbitrary bytes and dimensions, the log's
//! frame record (cropped, through postcard and back) and the detector on what passes.
#![no_main]

use firmware::camera::Intrinsics;
use firmware::vision::{BayerPattern, Detector, Frame, PixelFormat, VisionConfig, Window};
use hal::recording::FrameRecord;
use libfuzzer_sys::fuzz_target;

/// Little-endian fields off the front of the input.
struct Fields<'a>(&'a [u8]);

impl Fields<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0; N];
        let n = N.min(self.0.len());
        out[..n].copy_from_slice(&self.0[..n]);
        self.0 = &self.0[n..];
        out
    }

    /// Mostly small, sometimes anything: `u32::MAX` and its neighbours are worth a try.
    fn side(&mut self) -> u32 {
        let [tag, a, b] = self.take();
        let small = u32::from(u16::from_le_bytes([a, b]));
        match tag % 4 {
            0 => u32::MAX - small,
            _ => small,
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let mut f = Fields(data);
    let [format_tag] = f.take();
    let format = match format_tag % 8 {
        0 => PixelFormat::Rgb8,
        1 => PixelFormat::Bgr8,
        2 => PixelFormat::Yuyv,
        3 => PixelFormat::Bayer8(BayerPattern::Rggb),
        4 => PixelFormat::Bayer8(BayerPattern::Bggr),
        5 => PixelFormat::Bayer8(BayerPattern::Grbg),
        6 => PixelFormat::Bayer8(BayerPattern::Gbrg),
        _ => match PixelFormat::from_fourcc(f.take()) {
            Ok(format) => format,
            Err(_) => return,
        },
    };
    let (width, height, stride) = (f.side(), f.side(), f.side() as usize);
    let offset = (f.side(), f.side());
    let sensor = (f.side(), f.side());
    let window = Window { x: f.side(), y: f.side(), width: f.side(), height: f.side() };
    let t_ns = u64::from_le_bytes(f.take());
    let pixels = f.0;
    let Ok(frame) = Frame::new(pixels, width, height, stride, format, offset, sensor, t_ns) else { return };
    for y in 0..frame.height() {
        assert_eq!(frame.row(y).len(), format.row_bytes(width));
    }
    for searched in [None, Some(window)] {
        let record = FrameRecord::of(&frame, searched);
        let bytes = postcard::to_stdvec(&record).expect("a record serializes");
        let back: FrameRecord = postcard::from_bytes(&bytes).expect("a record deserializes");
        assert_eq!(back, record);
        assert!(back.frame(sensor).is_ok(), "a recorded frame is a frame again");
    }
    let intrinsics = Intrinsics { width_px: sensor.0, height_px: sensor.1, ..Intrinsics::default() };
    if let Ok(mut detector) = Detector::new(&VisionConfig::default(), &intrinsics) {
        let _ = detector.detect(&frame, Some(window));
        let _ = detector.process(&frame);
    }
});
