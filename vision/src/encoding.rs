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

#[cfg(test)]
mod tests {
    use opencv::core::{CV_8UC3, Mat, Rect, Scalar};

    use super::*;

    #[test]
    fn png_round_trips_exactly_and_raw_has_no_padding() {
        let mut image =
            Mat::new_rows_cols_with_default(4, 5, CV_8UC3, Scalar::new(10.0, 20.0, 30.0, 0.0))
                .unwrap();
        *image.at_2d_mut::<opencv::core::Vec3b>(1, 2).unwrap() =
            opencv::core::Vec3b::from([1, 2, 3]);
        let png = encode(&image, ImageFormat::Png).unwrap();
        let decoded =
            imgcodecs::imdecode(&Vector::from_slice(&png), imgcodecs::IMREAD_COLOR).unwrap();
        assert_eq!(decoded.data_bytes().unwrap(), image.data_bytes().unwrap());

        let view = Mat::roi(&image, Rect::new(1, 1, 3, 2)).unwrap();
        let raw = encode(&view, ImageFormat::Raw).unwrap();
        assert_eq!(raw.len(), 3 * 2 * 3);
        assert_eq!(&raw[3..6], &[1, 2, 3]);
    }

    #[test]
    fn rejects_float_images() {
        let image = Mat::new_rows_cols_with_default(2, 2, opencv::core::CV_32FC3, Scalar::all(0.0))
            .unwrap();
        assert!(matches!(
            encode(&image, ImageFormat::Png),
            Err(VisionError::UnsupportedImage { .. })
        ));
    }
}
