//! GenICam pixel formats (PFNC codes and feature names) and the firmware's formats.

use firmware::vision::{BayerPattern, PixelFormat};

/// PFNC codes (GenICam Pixel Format Naming Convention), as in a GVSP / U3V leader.
mod pfnc {
    pub const BAYER_GR8: u32 = 0x0108_0008;
    pub const BAYER_RG8: u32 = 0x0108_0009;
    pub const BAYER_GB8: u32 = 0x0108_000A;
    pub const BAYER_BG8: u32 = 0x0108_000B;
    pub const RGB8: u32 = 0x0218_0014;
    pub const BGR8: u32 = 0x0218_0015;
    pub const YUV422_8: u32 = 0x0210_0032;
}

/// The `PixelFormat` enumeration entries that mean `format`, SFNC name first, then the
/// older names some cameras still use.
pub fn feature_names(format: PixelFormat) -> &'static [&'static str] {
    use BayerPattern::*;
    match format {
        PixelFormat::Rgb8 => &["RGB8", "RGB8Packed"],
        PixelFormat::Bgr8 => &["BGR8", "BGR8Packed"],
        PixelFormat::Yuyv => &["YUV422_8", "YUV422_YUYV_Packed"],
        PixelFormat::Bayer8(Rggb) => &["BayerRG8"],
        PixelFormat::Bayer8(Grbg) => &["BayerGR8"],
        PixelFormat::Bayer8(Gbrg) => &["BayerGB8"],
        PixelFormat::Bayer8(Bggr) => &["BayerBG8"],
    }
}

/// The format of a buffer's PFNC code, `offset` being where the buffer's pixel (0, 0) lies on
/// the sensor. A Bayer code names the mosaic of the buffer as sent; the firmware wants the
/// sensor's at (0, 0), so it is shifted back by the offset (an odd shift is its own inverse).
/// `None`: a format eyecatch does not read.
pub fn from_pfnc(code: u32, offset: (u32, u32)) -> Option<PixelFormat> {
    use BayerPattern::*;
    let bayer = |p: BayerPattern| Some(PixelFormat::Bayer8(p.shifted(offset.0, offset.1)));
    match code {
        pfnc::BAYER_RG8 => bayer(Rggb),
        pfnc::BAYER_GR8 => bayer(Grbg),
        pfnc::BAYER_GB8 => bayer(Gbrg),
        pfnc::BAYER_BG8 => bayer(Bggr),
        pfnc::RGB8 => Some(PixelFormat::Rgb8),
        pfnc::BGR8 => Some(PixelFormat::Bgr8),
        pfnc::YUV422_8 => Some(PixelFormat::Yuyv),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bayer_buffer_at_an_odd_offset_names_the_sensor_pattern() {
        use BayerPattern::*;
        assert_eq!(from_pfnc(pfnc::BAYER_RG8, (0, 0)), Some(PixelFormat::Bayer8(Rggb)));
        assert_eq!(from_pfnc(pfnc::BAYER_RG8, (2, 4)), Some(PixelFormat::Bayer8(Rggb)));
        // The buffer starts with R G at sensor column 1: the sensor starts with G R.
        assert_eq!(from_pfnc(pfnc::BAYER_RG8, (1, 0)), Some(PixelFormat::Bayer8(Grbg)));
        for p in [Rggb, Grbg, Gbrg, Bggr] {
            let name = feature_names(PixelFormat::Bayer8(p))[0];
            assert!(name.starts_with("Bayer"), "{name}");
        }
        assert_eq!(from_pfnc(0x0108_0001, (0, 0)), None, "Mono8 is not a colour format");
        assert_eq!(from_pfnc(pfnc::YUV422_8, (0, 0)), Some(PixelFormat::Yuyv));
    }
}
