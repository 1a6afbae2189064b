//! Image encoding for the wire: PNG, JPEG, or raw 8-bit pixels.

use opencv::core::{ToInputArray, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;

use crate::VisionError;

/// How to store pixels for a client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    /// Lossy; quality 1..=100.
    Jpeg {
        quality: u8,
    },
    /// Raw rows of B,G,R bytes (or grey bytes for a 1-channel image), no padding.
    Raw,
}

/// Encodes an 8-bit BGR or grey image. Raw output copies the pixels row by row so that a
/// non-continuous `Mat` (a ROI view) still comes out without padding.
pub fn encode(
    image: &(impl MatTraitConst + ToInputArray),
    format: ImageFormat,
) -> Result<Vec<u8>, VisionError> {
    if image.depth() != opencv::core::CV_8U || !(image.channels() == 1 || image.channels() == 3) {
        return Err(VisionError::UnsupportedImage {
            reason: format!(
                "expected 8-bit grey or BGR, got depth {} with {} channels",
                image.depth(),
                image.channels()
            ),
        });
    }
    match format {
        ImageFormat::Raw => raw_bytes(image),
        ImageFormat::Png => encode_with(image, ".png", &[imgcodecs::IMWRITE_PNG_COMPRESSION, 1]),
        ImageFormat::Jpeg { quality } => encode_with(
            image,
            ".jpg",
            &[
                imgcodecs::IMWRITE_JPEG_QUALITY,
                i32::from(quality.clamp(1, 100)),
            ],
        ),
    }
}

fn encode_with(
    image: &impl ToInputArray,
    extension: &str,
    params: &[i32],
) -> Result<Vec<u8>, VisionError> {
    let mut buffer = Vector::<u8>::new();
    imgcodecs::imencode(extension, image, &mut buffer, &Vector::from_slice(params))?;
    Ok(buffer.to_vec())
}

fn raw_bytes(image: &impl MatTraitConst) -> Result<Vec<u8>, VisionError> {
    if image.is_continuous() {
        return Ok(image.data_bytes()?.to_vec());
    }
    let row_len = image.cols() as usize * image.elem_size()?;
    let mut bytes = Vec::with_capacity(row_len * image.rows() as usize);
    for row in 0..image.rows() {
        let row_mat = image.row(row)?;
        let row_bytes = row_mat.data_bytes().map_err(VisionError::from);
        match row_bytes {
            Ok(data) => bytes.extend_from_slice(&data[..row_len]),
            // A single row of a non-continuous Mat is continuous; copy it if OpenCV disagrees.
            Err(_) => bytes.extend_from_slice(&row_mat.try_clone()?.data_bytes()?[..row_len]),
        }
    }
    Ok(bytes)
}

/// Largest image accepted for decoding: a 14 MP frame fits with room, a decompression bomb
/// (a small PNG claiming gigapixels) is refused before any pixel is allocated.
pub const MAX_DECODED_PIXELS: u64 = 50_000_000;

/// Layout of raw uploaded pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawLayout {
    Bgr8,
    /// Packed RGB, as GenICam cameras send colour (RGB8).
    Rgb8,
    Gray8,
    /// A colour sensor's 8-bit mosaic, demosaiced on the way in.
    Bayer(BayerPattern),
    /// One little-endian 16-bit word per pixel with `bits` (9..=16) significant bits (Mono10,
    /// Mono12, Mono16), scaled to 8 bits by dropping the low `bits - 8`: the sensor's full range
    /// becomes 0..255, whatever its depth.
    Gray16 {
        bits: u8,
    },
    /// A mosaic in 16-bit words (BayerRG12), scaled as [`RawLayout::Gray16`], then demosaiced.
    Bayer16 {
        pattern: BayerPattern,
        bits: u8,
    },
    /// 10 or 12-bit samples packed without padding (Mono12Packed, Mono10p), scaled as
    /// [`RawLayout::Gray16`].
    GrayPacked {
        packing: Packing,
    },
    /// A packed mosaic (BayerRG12p), scaled, then demosaiced.
    BayerPacked {
        pattern: BayerPattern,
        packing: Packing,
    },
}

/// How 10 or 12-bit samples are packed: one after another, rows following rows, no padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Packing {
    /// GigE Vision's "Packed" formats: two pixels in three bytes, each pixel's 8 high bits in a
    /// byte of its own and the low bits of both in the middle byte (the first's in its low
    /// nibble).
    GigE { bits: u8 },
    /// PFNC's "p" formats: the samples' bits in one stream, least significant bit first.
    Lsb { bits: u8 },
}

impl Packing {
    fn bits(self) -> u8 {
        match self {
            Packing::GigE { bits } | Packing::Lsb { bits } => bits,
        }
    }

    /// Bytes `pixels` samples take.
    fn bytes_for(self, pixels: u64) -> u64 {
        match self {
            Packing::GigE { .. } => pixels.div_ceil(2) * 3,
            Packing::Lsb { bits } => (pixels * u64::from(bits)).div_ceil(8),
        }
    }

    /// The first `pixels` samples as their top 8 bits.
    fn to_8_bits(self, bytes: &[u8], pixels: usize) -> Vec<u8> {
        match self {
            // The high 8 bits are whole bytes: the first and last of each three.
            Packing::GigE { .. } => (0..pixels)
                .map(|pixel| bytes[pixel / 2 * 3 + (pixel % 2) * 2])
                .collect(),
            Packing::Lsb { bits } => {
                let bits = usize::from(bits);
                (0..pixels)
                    .map(|pixel| {
                        let offset = pixel * bits;
                        let byte = offset / 8;
                        let word = u32::from(bytes[byte])
                            | u32::from(bytes.get(byte + 1).copied().unwrap_or(0)) << 8
                            | u32::from(bytes.get(byte + 2).copied().unwrap_or(0)) << 16;
                        let sample = (word >> (offset % 8)) & ((1 << bits) - 1);
                        (sample >> (bits - 8)) as u8
                    })
                    .collect()
            }
        }
    }
}

impl RawLayout {
    /// Bytes `pixels` pixels take in this layout (rows follow each other without padding).
    pub fn bytes_for(self, pixels: u64) -> u64 {
        match self {
            RawLayout::Bgr8 | RawLayout::Rgb8 => pixels * 3,
            RawLayout::Gray8 | RawLayout::Bayer(_) => pixels,
            RawLayout::Gray16 { .. } | RawLayout::Bayer16 { .. } => pixels * 2,
            RawLayout::GrayPacked { packing } | RawLayout::BayerPacked { packing, .. } => {
                packing.bytes_for(pixels)
            }
        }
    }
}

/// The 2x2 cell of a Bayer mosaic, read from its top-left pixel along the first row, then the
/// second (RGGB: red at (0,0), green at (1,0) and (0,1), blue at (1,1)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BayerPattern {
    Rggb,
    Bggr,
    Grbg,
    Gbrg,
}

impl BayerPattern {
    /// The channel (0 blue, 1 green, 2 red) this cell has at `row`, `column`.
    fn channel_at(self, row: usize, column: usize) -> usize {
        let cell: [[usize; 2]; 2] = match self {
            BayerPattern::Rggb => [[2, 1], [1, 0]],
            BayerPattern::Bggr => [[0, 1], [1, 2]],
            BayerPattern::Grbg => [[1, 2], [0, 1]],
            BayerPattern::Gbrg => [[1, 0], [2, 1]],
        };
        cell[row % 2][column % 2]
    }

    /// OpenCV's edge-aware demosaicing for this cell (OpenCV 4's names that say the cell as
    /// sensors do; its older `BayerBG` ones name it from the second row). Edge-aware, not
    /// bilinear: bilinear leaves colour fringes along sharp edges, which the closed loop
    /// segments as thin objects of their own (a 254x2 one along the fridge's shelf edge).
    fn demosaic_code(self) -> i32 {
        match self {
            BayerPattern::Rggb => opencv::imgproc::COLOR_BayerRGGB2BGR_EA,
            BayerPattern::Bggr => opencv::imgproc::COLOR_BayerBGGR2BGR_EA,
            BayerPattern::Grbg => opencv::imgproc::COLOR_BayerGRBG2BGR_EA,
            BayerPattern::Gbrg => opencv::imgproc::COLOR_BayerGBRG2BGR_EA,
        }
    }
}

/// The width and height a PNG or JPEG file claims, read from its header without decoding (the
/// size [`decode`] checks and would allocate); refused like [`decode`] refuses it.
pub fn claimed_size(bytes: &[u8]) -> Result<(u32, u32), VisionError> {
    let (width, height) =
        encoded_dimensions(bytes).ok_or_else(|| VisionError::UnsupportedImage {
            reason: "not a PNG or JPEG file (or its header is damaged)".into(),
        })?;
    check_pixels(width, height)?;
    Ok((width, height))
}

/// Decodes a PNG or JPEG file into 8-bit BGR (grey images are expanded), checking the size the
/// file claims before decoding.
pub fn decode(bytes: &[u8]) -> Result<Mat, VisionError> {
    let invalid = |reason: String| VisionError::UnsupportedImage { reason };
    claimed_size(bytes)?;
    let image = imgcodecs::imdecode(&Vector::from_slice(bytes), imgcodecs::IMREAD_COLOR)
        .map_err(|error| invalid(format!("cannot decode the image: {error}")))?;
    if image.empty() {
        return Err(invalid(
            "the image decodes to nothing (truncated or corrupt file)".into(),
        ));
    }
    Ok(image)
}

/// Wraps raw pixels (rows without padding) as 8-bit BGR, after checking their length (and, for
/// a Bayer mosaic, that it is whole cells). The 8-bit layouts are read in place and written
/// once, into the answered image; the 16-bit ones are first scaled to 8 bits.
pub fn from_raw(
    bytes: &[u8],
    width: u32,
    height: u32,
    layout: RawLayout,
) -> Result<Mat, VisionError> {
    check_pixels(width, height)?;
    if let RawLayout::Gray16 { bits } | RawLayout::Bayer16 { bits, .. } = layout
        && !(9..=16).contains(&bits)
    {
        return Err(VisionError::UnsupportedImage {
            reason: format!("16-bit pixels have 9..16 significant bits, not {bits}"),
        });
    }
    if let RawLayout::GrayPacked { packing } | RawLayout::BayerPacked { packing, .. } = layout
        && !matches!(packing.bits(), 10 | 12)
    {
        return Err(VisionError::UnsupportedImage {
            reason: format!("packed pixels have 10 or 12 bits, not {}", packing.bits()),
        });
    }
    let channels: u64 = if matches!(layout, RawLayout::Bgr8 | RawLayout::Rgb8) {
        3
    } else {
        1
    };
    if matches!(
        layout,
        RawLayout::Bayer(_) | RawLayout::Bayer16 { .. } | RawLayout::BayerPacked { .. }
    ) && (!width.is_multiple_of(2) || !height.is_multiple_of(2))
    {
        return Err(VisionError::UnsupportedImage {
            reason: format!(
                "a Bayer mosaic is whole 2x2 cells: width and height must be even, got {width}x{height}"
            ),
        });
    }
    let pixels = u64::from(width) * u64::from(height);
    let expected = layout.bytes_for(pixels);
    if bytes.len() as u64 != expected {
        return Err(VisionError::UnsupportedImage {
            reason: format!(
                "a {width}x{height} image in this layout needs {expected} bytes, got {}",
                bytes.len()
            ),
        });
    }
    let scaled: Vec<u8>;
    let (bytes, layout) = match layout {
        RawLayout::Gray16 { bits } => {
            scaled = to_8_bits(bytes, bits);
            (scaled.as_slice(), RawLayout::Gray8)
        }
        RawLayout::Bayer16 { pattern, bits } => {
            scaled = to_8_bits(bytes, bits);
            (scaled.as_slice(), RawLayout::Bayer(pattern))
        }
        RawLayout::GrayPacked { packing } => {
            scaled = packing.to_8_bits(bytes, pixels as usize);
            (scaled.as_slice(), RawLayout::Gray8)
        }
        RawLayout::BayerPacked { pattern, packing } => {
            scaled = packing.to_8_bits(bytes, pixels as usize);
            (scaled.as_slice(), RawLayout::Bayer(pattern))
        }
        _ => (bytes, layout),
    };
    let flat = Mat::from_slice(bytes)?;
    let shaped = flat.reshape(channels as i32, height as i32)?;
    let mut image = Mat::default();
    let convert = |code: i32, image: &mut Mat| opencv::imgproc::cvt_color(&shaped, image, code, 0);
    match layout {
        RawLayout::Bgr8 => shaped.copy_to(&mut image)?,
        RawLayout::Rgb8 => convert(opencv::imgproc::COLOR_RGB2BGR, &mut image)?,
        RawLayout::Gray8 => convert(opencv::imgproc::COLOR_GRAY2BGR, &mut image)?,
        RawLayout::Bayer(pattern) => convert(pattern.demosaic_code(), &mut image)?,
        RawLayout::Gray16 { .. }
        | RawLayout::Bayer16 { .. }
        | RawLayout::GrayPacked { .. }
        | RawLayout::BayerPacked { .. } => unreachable!("scaled above"),
    }
    Ok(image)
}

/// Little-endian 16-bit samples with `bits` significant bits, as their top 8.
fn to_8_bits(bytes: &[u8], bits: u8) -> Vec<u8> {
    let shift = u32::from(bits) - 8;
    bytes
        .chunks_exact(2)
        .map(|word| (u16::from_le_bytes([word[0], word[1]]) >> shift).min(255) as u8)
        .collect()
}

/// What a colour sensor with this cell reads out of an 8-bit BGR image: one channel per pixel,
/// row-major. For clients and tests that have a colour image and want to send it as a camera
/// would (the inverse, up to interpolation, of [`from_raw`] with [`RawLayout::Bayer`]).
pub fn to_bayer(image: &Mat, pattern: BayerPattern) -> Result<Vec<u8>, VisionError> {
    if image.typ() != opencv::core::CV_8UC3 {
        return Err(VisionError::UnsupportedImage {
            reason: format!("expected 8-bit BGR (CV_8UC3), got type {}", image.typ()),
        });
    }
    let mut mosaic = Vec::with_capacity(image.total());
    for row in 0..image.rows() {
        let pixels = image.at_row::<opencv::core::Vec3b>(row)?;
        mosaic.extend(
            pixels
                .iter()
                .enumerate()
                .map(|(column, pixel)| pixel[pattern.channel_at(row as usize, column)]),
        );
    }
    Ok(mosaic)
}

fn check_pixels(width: u32, height: u32) -> Result<(), VisionError> {
    let pixels = u64::from(width) * u64::from(height);
    if width == 0 || height == 0 || pixels > MAX_DECODED_PIXELS {
        return Err(VisionError::UnsupportedImage {
            reason: format!(
                "the image is {width}x{height}; allowed are 1 to {MAX_DECODED_PIXELS} pixels"
            ),
        });
    }
    Ok(())
}

/// Width and height from a PNG's IHDR chunk or a JPEG's frame header.
fn encoded_dimensions(bytes: &[u8]) -> Option<(u32, u32)> {
    const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    let be32 = |at: usize| -> Option<u32> {
        Some(u32::from_be_bytes(bytes.get(at..at + 4)?.try_into().ok()?))
    };
    if bytes.starts_with(PNG_SIGNATURE) && bytes.get(12..16) == Some(b"IHDR") {
        return Some((be32(16)?, be32(20)?));
    }
    jpeg_dimensions(bytes)
}

/// The size in a JPEG's first frame header, found the way libjpeg finds it (jdmarker.c), so
/// that no marker sequence can show this check one size and the decoder another: bytes before
/// a marker are skipped, as are `FF` fill bytes; TEM and RSTn carry no length; every other
/// marker before the frame header is skipped by its length. What libjpeg would refuse (a
/// second SOI, a scan before the frame, an unknown marker, a length under 2) is refused here
/// too, and so is a file that ends first.
fn jpeg_dimensions(bytes: &[u8]) -> Option<(u32, u32)> {
    let be16 = |at: usize| -> Option<usize> {
        Some(usize::from(u16::from_be_bytes([
            *bytes.get(at)?,
            *bytes.get(at + 1)?,
        ])))
    };
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return None;
    }
    let mut at = 2;
    loop {
        // next_marker(): discard anything up to an FF, then the FF fill bytes; FF 00 is a
        // stuffed zero, not a marker.
        let marker = loop {
            while *bytes.get(at)? != 0xFF {
                at += 1;
            }
            while *bytes.get(at)? == 0xFF {
                at += 1;
            }
            let marker = bytes[at];
            at += 1;
            if marker != 0 {
                break marker;
            }
        };
        match marker {
            // Start of frame: every SOFn (C0..CF but DHT C4, JPG C8, DAC CC).
            0xC0..=0xCF if ![0xC4, 0xC8, 0xCC].contains(&marker) => {
                // Where the decoder takes its size from; a file too short for it is refused.
                let height = be16(at + 3)?;
                let width = be16(at + 5)?;
                return Some((width as u32, height as u32));
            }
            // TEM and RST0..7 stand alone.
            0x01 | 0xD0..=0xD7 => {}
            // A second SOI, end of image or a scan before any frame header: libjpeg stops.
            0xD8..=0xDA => return None,
            // DHT, DAC, DQT, DNL, DRI, APP0..15, COM: a length, then data.
            0xC4 | 0xCC | 0xDB..=0xDD | 0xE0..=0xEF | 0xFE => {
                let length = be16(at)?;
                if length < 2 {
                    return None;
                }
                at += length;
            }
            // JPG, DHP, EXP, JPGn and the reserved markers: libjpeg refuses them.
            _ => return None,
        }
    }
}

#[cfg(test)]
mod tests;
