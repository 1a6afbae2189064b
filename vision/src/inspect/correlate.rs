//! matchTemplate's normalised scores at a handful of positions, from exact integer sums.
//!
//! A finer pyramid level of `locate` looks at ±2 px around the coarser peak: 25 positions of
//! a template that may be 800x600. OpenCV's matchTemplate transforms the whole template and
//! window (a DFT) for them; the sums Σ patch·template, Σ patch and Σ patch² over 25 positions
//! are a few million byte products, several times faster, and exact before the one division.

use opencv::core::{CV_32F, Mat, Rect, Scalar};
use opencv::prelude::*;

use super::locate::MatchMethod;
use crate::VisionError;

/// matchTemplate's scores for the template's top-left at each position of `positions`.
pub(crate) fn direct_scores(
    image: &Mat,
    template: &Mat,
    positions: Rect,
    method: MatchMethod,
) -> Result<Mat, VisionError> {
    let image = Rows::of(image)?;
    let template = Rows::of(template)?;
    let (width, height) = (template.width, template.height);
    let count = (width * height) as f64;
    let (mut template_sum, mut template_squares) = (0u64, 0u64);
    for row in 0..height {
        let (squares, sum, _) = products_and_sums(template.row(row), template.row(row));
        template_sum += sum;
        template_squares += squares;
    }
    // OpenCV's rule: a flat template matches everywhere with the mean-free correlation.
    let flat = u128::from(template_squares) * (width * height) as u128
        == u128::from(template_sum) * u128::from(template_sum);
    let everywhere = |score: f64| {
        Mat::new_rows_cols_with_default(
            positions.height,
            positions.width,
            CV_32F,
            Scalar::all(score),
        )
    };
    if flat && method == MatchMethod::CcoeffNormed {
        return Ok(everywhere(1.0)?);
    }
    let (template_sum, template_squares) = (template_sum as f64, template_squares as f64);
    let mut scores = everywhere(0.0)?;
    for dy in 0..positions.height {
        for dx in 0..positions.width {
            let (x, y) = ((positions.x + dx) as usize, (positions.y + dy) as usize);
            let (mut products, mut sum, mut squares) = (0u64, 0u64, 0u64);
            for row in 0..height {
                let (row_products, row_sum, row_squares) =
                    products_and_sums(&image.row(y + row)[x..x + width], template.row(row));
                products += row_products;
                sum += row_sum;
                squares += row_squares;
            }
            let (products, sum, squares) = (products as f64, sum as f64, squares as f64);
            let (numerator, denominator) = match method {
                MatchMethod::CcoeffNormed => (
                    products - template_sum * sum / count,
                    ((template_squares - template_sum * template_sum / count).max(0.0)
                        * (squares - sum * sum / count).max(0.0))
                    .sqrt(),
                ),
                MatchMethod::CcorrNormed => (products, (template_squares * squares).sqrt()),
            };
            // A flat patch (or template) correlates with nothing: 0, as OpenCV answers.
            let score = if denominator > 0.0 {
                (numerator / denominator).clamp(-1.0, 1.0)
            } else {
                0.0
            };
            *scores.at_2d_mut::<f32>(dy, dx)? = score as f32;
        }
    }
    Ok(scores)
}

/// An 8-bit single-channel image's rows as slices of one borrowed buffer (a copy when the
/// image is a view with gaps), so the inner loops make no call into OpenCV per row.
struct Rows<'a> {
    bytes: std::borrow::Cow<'a, [u8]>,
    width: usize,
    height: usize,
}

impl<'a> Rows<'a> {
    fn of(image: &'a Mat) -> Result<Self, VisionError> {
        let (width, height) = (image.cols() as usize, image.rows() as usize);
        let bytes = if image.is_continuous() {
            std::borrow::Cow::Borrowed(image.data_bytes()?)
        } else {
            std::borrow::Cow::Owned(image.try_clone()?.data_bytes()?.to_vec())
        };
        Ok(Self {
            bytes,
            width,
            height,
        })
    }

    fn row(&self, row: usize) -> &[u8] {
        &self.bytes[row * self.width..(row + 1) * self.width]
    }
}

/// Σ patch·template, Σ patch and Σ patch² of two rows of bytes of the same length.
fn products_and_sums(patch: &[u8], template: &[u8]) -> (u64, u64, u64) {
    // Up to 32,768 products of bytes fit an i32; wrapping operations that cannot wrap let the
    // loop vectorise in every build profile (no overflow checks) on plain SSE2.
    const CHUNK: usize = 32_768;
    let mut total = (0u64, 0u64, 0u64);
    for (patch, template) in patch.chunks(CHUNK).zip(template.chunks(CHUNK)) {
        let (mut products, mut sum, mut squares) = (0i32, 0i32, 0i32);
        for (&value, &weight) in patch.iter().zip(template) {
            let (value, weight) = (i32::from(value), i32::from(weight));
            products = products.wrapping_add(value.wrapping_mul(weight));
            sum = sum.wrapping_add(value);
            squares = squares.wrapping_add(value.wrapping_mul(value));
        }
        total.0 += u64::from(products as u32);
        total.1 += u64::from(sum as u32);
        total.2 += u64::from(squares as u32);
    }
    total
}

#[cfg(test)]
mod tests {
    use opencv::core::{CV_8U, Mat, Rect};
    use opencv::prelude::*;
    use proptest::prelude::*;

    use super::super::locate::{MatchMethod, peak};
    use super::direct_scores;

    fn grey_image(rows: i32, columns: i32, bytes: &[u8]) -> Mat {
        let mut image = Mat::new_rows_cols_with_default(rows, columns, CV_8U, 0.0.into()).unwrap();
        image.data_bytes_mut().unwrap().copy_from_slice(bytes);
        image
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

        /// The direct sums give matchTemplate's scores (to its float precision), for both
        /// methods, on templates with texture, flat ones and flat patches.
        #[test]
        fn direct_scores_are_match_templates_scores(
            (rows, columns, image) in (6i32..24, 6i32..24).prop_flat_map(|(rows, columns)| {
                (Just(rows), Just(columns), proptest::collection::vec(prop_oneof![Just(0u8), Just(200u8), any::<u8>()], (rows * columns) as usize))
            }),
            template_rows in 2i32..6,
            template_columns in 2i32..6,
            at in (0i32..4, 0i32..4),
            coefficient in any::<bool>(),
        ) {
            let image = grey_image(rows, columns, &image);
            let cut = Rect::new(
                at.0 % (columns - template_columns + 1),
                at.1 % (rows - template_rows + 1),
                template_columns,
                template_rows,
            );
            let template = Mat::roi(&image, cut).unwrap().try_clone().unwrap();
            let method = if coefficient { MatchMethod::CcoeffNormed } else { MatchMethod::CcorrNormed };
            let positions = Rect::new(0, 0, columns - template_columns + 1, rows - template_rows + 1);
            let ours = direct_scores(&image, &template, positions, method).unwrap();
            let (.., theirs) = peak(&image, &template, method).unwrap();
            for y in 0..positions.height {
                for x in 0..positions.width {
                    let (a, b) = (*ours.at_2d::<f32>(y, x).unwrap(), *theirs.at_2d::<f32>(y, x).unwrap());
                    // OpenCV answers 0 for a patch of (almost) no variance; past that
                    // the two agree to its single precision.
                    let flat = b == 0.0;
                    prop_assert!((a - b).abs() < 2e-3 || flat, "at ({x}, {y}): ours {a}, OpenCV {b}");
                }
            }
        }
    }
}
