//! PNG files to and from [`RgbImage`]: users' own camera pictures in, rendered frames and
//! test fixtures out.
//!
//! Reading accepts every PNG colour type and converts it to RGB8: grey is copied to the
//! three channels, alpha is dropped (not composited: a camera picture has none to speak
//! of), and 16-bit samples are scaled to 8 bits (v₈ = round(v₁₆ · 255 / 65535)). Anything
//! that is not a PNG is an error naming the file. A PNG is at most [`MAX_FILE`] and
//! [`MAX_PIXELS`] (each side at most [`MAX_SIDE_PX`]), checked from its header before
//! the pixels are decoded.

use std::fmt;
use std::io::Cursor;
use std::path::Path;

use image::codecs::png::PngDecoder;
use image::{DynamicImage, ExtendedColorType, ImageDecoder, ImageFormat, Limits};

use crate::files::{ReadError, SizeLimit, read_bounded};
use crate::world::render::RgbImage;

/// The largest PNG file read: 16 MP of 8-bit RGB noise, incompressible, is 48 MiB.
pub const MAX_FILE: SizeLimit = SizeLimit { kind: "a PNG file", bytes: 64 << 20 };

/// The most pixels a PNG may have (4096 × 4096): its RGB8 frame is 48 MiB, its widest
/// decoding (16-bit RGBA) 128 MiB.
pub const MAX_PIXELS: u64 = 4096 * 4096;

/// The longest side, px: the firmware's largest frame.
pub const MAX_SIDE_PX: u32 = firmware::vision::frame::MAX_FRAME_SIDE;

/// The eight bytes every PNG file starts with.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// What went wrong with an image file.
#[derive(Debug)]
pub enum ImageIoErrorKind {
    /// The file could not be read, or is larger than [`MAX_FILE`].
    Read(ReadError),
    /// The file does not start with the PNG signature.
    NotPng,
    /// The PNG could not be decoded (corrupt, truncated, or too large).
    Decode(image::ImageError),
    /// The image has more than [`MAX_PIXELS`] pixels or a side above [`MAX_SIDE_PX`].
    TooManyPixels {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
    },
    /// The decoded image has no pixels.
    BadSize {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
    },
    /// The file could not be encoded or written.
    Write(image::ImageError),
}

/// A bad or unwritable image file: `FILE: problem`.
pub type ImageIoError = crate::files::FileError<ImageIoErrorKind>;

impl fmt::Display for ImageIoErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => write!(f, "{e}"),
            Self::NotPng => write!(f, "not a PNG file (only PNG images are read)"),
            Self::Decode(e) => write!(f, "cannot decode the PNG: {e}"),
            Self::TooManyPixels { width, height } => write!(
                f,
                "the image is {width}×{height} px: at most {MAX_PIXELS} px (4096 × 4096) and \
                 {MAX_SIDE_PX} px a side are read"
            ),
            Self::BadSize { width, height } => write!(f, "the image is {width}×{height} pixels"),
            Self::Write(e) => write!(f, "cannot write the PNG: {e}"),
        }
    }
}

/// Decodes PNG bytes into RGB8.
pub fn decode_png(bytes: &[u8]) -> Result<RgbImage, ImageIoErrorKind> {
    if !bytes.starts_with(&PNG_SIGNATURE) {
        return Err(ImageIoErrorKind::NotPng);
    }
    // The decoder's own buffers (pixels, ancillary chunks) are bounded too: twice the
    // widest decoding.
    let mut limits = Limits::default();
    limits.max_alloc = Some(2 * 8 * MAX_PIXELS);
    let decoder = PngDecoder::with_limits(Cursor::new(bytes), limits).map_err(ImageIoErrorKind::Decode)?;
    let (width, height) = decoder.dimensions();
    if u64::from(width) * u64::from(height) > MAX_PIXELS || width.max(height) > MAX_SIDE_PX {
        return Err(ImageIoErrorKind::TooManyPixels { width, height });
    }
    let decoded = DynamicImage::from_decoder(decoder).map_err(ImageIoErrorKind::Decode)?.to_rgb8();
    let (width, height) = decoded.dimensions();
    // PNG forbids empty images and the decoder's buffer is 3 · w · h bytes: checked
    // rather than assumed.
    RgbImage::from_raw(width, height, decoded.into_raw()).ok_or(ImageIoErrorKind::BadSize { width, height })
}

/// Reads the PNG at `path` as RGB8.
pub fn read_png(path: &Path) -> Result<RgbImage, ImageIoError> {
    let error = |kind| ImageIoError { path: path.to_path_buf(), kind };
    let bytes = read_bounded(path, MAX_FILE).map_err(|e| error(ImageIoErrorKind::Read(e)))?;
    decode_png(&bytes).map_err(error)
}

/// Writes `image` to `path` as an 8-bit RGB PNG.
pub fn write_png(path: &Path, image: &RgbImage) -> Result<(), ImageIoError> {
    image::save_buffer_with_format(
        path,
        image.data(),
        image.width(),
        image.height(),
        ExtendedColorType::Rgb8,
        ImageFormat::Png,
    )
    .map_err(|e| ImageIoError { path: path.to_path_buf(), kind: ImageIoErrorKind::Write(e) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::ImageEncoder;
    use image::codecs::png::PngEncoder;

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("eyecatch-image-io-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn encode(data: &[u8], w: u32, h: u32, colour: ExtendedColorType) -> Vec<u8> {
        let mut out = Vec::new();
        PngEncoder::new(&mut out).write_image(data, w, h, colour).unwrap();
        out
    }

    #[test]
    fn an_rgb_image_round_trips_exactly() {
        let data: Vec<u8> = (0..3 * 7 * 5).map(|i| (i * 37 % 256) as u8).collect();
        let image = RgbImage::from_raw(7, 5, data).unwrap();
        let dir = temp_dir("round-trip");
        let path = dir.join("frame.png");
        write_png(&path, &image).unwrap();
        assert_eq!(read_png(&path).unwrap(), image);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn grey_alpha_and_16_bit_become_rgb8() {
        let grey = decode_png(&encode(&[0, 100, 255, 7], 2, 2, ExtendedColorType::L8)).unwrap();
        assert_eq!(grey.data(), &[0, 0, 0, 100, 100, 100, 255, 255, 255, 7, 7, 7]);
        let rgba = decode_png(&encode(&[1, 2, 3, 0, 4, 5, 6, 255], 2, 1, ExtendedColorType::Rgba8)).unwrap();
        assert_eq!(rgba.data(), &[1, 2, 3, 4, 5, 6]);
        // 16-bit big-endian samples: 0xFFFF → 255, 0x8080 → 128, 0 → 0.
        let rgb16 = encode(&[0xFF, 0xFF, 0x80, 0x80, 0, 0], 1, 1, ExtendedColorType::Rgb16);
        assert_eq!(decode_png(&rgb16).unwrap().data(), &[255, 128, 0]);
        let la16 = encode(&[0x80, 0x80, 0xFF, 0xFF], 1, 1, ExtendedColorType::La16);
        assert_eq!(decode_png(&la16).unwrap().data(), &[128, 128, 128]);
    }

    #[test]
    fn bad_files_are_named() {
        let dir = temp_dir("bad");
        let jpeg = dir.join("photo.jpg");
        std::fs::write(&jpeg, [0xFF, 0xD8, 0xFF, 0xE0, 0, 16, b'J', b'F', b'I', b'F']).unwrap();
        let e = read_png(&jpeg).unwrap_err();
        assert!(matches!(e.kind, ImageIoErrorKind::NotPng));
        assert!(e.to_string().starts_with(&format!("{}: not a PNG", jpeg.display())), "{e}");

        let truncated = dir.join("cut.png");
        let png = encode(&[9; 3 * 16 * 16], 16, 16, ExtendedColorType::Rgb8);
        std::fs::write(&truncated, &png[..png.len() / 2]).unwrap();
        let e = read_png(&truncated).unwrap_err();
        assert!(matches!(e.kind, ImageIoErrorKind::Decode(_)), "{e}");
        assert!(e.to_string().contains("cut.png: cannot decode the PNG"), "{e}");

        let missing = dir.join("missing.png");
        let e = read_png(&missing).unwrap_err();
        assert!(matches!(e.kind, ImageIoErrorKind::Read(_)));
        assert!(e.to_string().contains("missing.png: cannot read"), "{e}");

        let image = RgbImage::from_raw(1, 1, vec![0, 0, 0]).unwrap();
        let e = write_png(&dir.join("no-such-dir").join("x.png"), &image).unwrap_err();
        assert!(matches!(e.kind, ImageIoErrorKind::Write(_)), "{e}");
        assert!(e.to_string().contains("x.png: cannot write the PNG"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn endless_and_oversized_files_are_refused_naming_the_limit() {
        let e = read_png(Path::new("/dev/zero")).unwrap_err();
        assert!(matches!(e.kind, ImageIoErrorKind::Read(ReadError::TooLarge(MAX_FILE))), "{e}");
        assert_eq!(e.to_string(), "/dev/zero: too large: more than 64 MiB, the most a PNG file may be");
        // Over the pixel count, and over the side: small files, refused from the header.
        for (w, h) in [(4097, 4096), (MAX_SIDE_PX + 1, 1)] {
            let png = encode(&vec![0; (w * h) as usize], w, h, ExtendedColorType::L8);
            assert!(png.len() < 1 << 20);
            let e = decode_png(&png).unwrap_err();
            assert!(
                matches!(e, ImageIoErrorKind::TooManyPixels { width, height } if (width, height) == (w, h))
            );
            assert!(e.to_string().contains(&format!("{w}×{h} px: at most 16777216 px")), "{e}");
        }
        // At the limits: read.
        let png = encode(&vec![0; (MAX_SIDE_PX * 2) as usize], MAX_SIDE_PX, 2, ExtendedColorType::L8);
        assert_eq!(decode_png(&png).unwrap().width(), MAX_SIDE_PX);
    }
}
