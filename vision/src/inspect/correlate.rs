//! matchTemplate's normalised scores at a handful of positions, from exact integer sums.
//!
//! A finer pyramid level of `locate` looks at ±2 px around the coarser peak: 25 positions of
//! a template that may be 800x600. OpenCV's matchTemplate transforms the whole template and
//! window (a DFT) for them; the sums Σ patch·template, Σ patch and Σ patch² over 25 positions
//! are a few million byte products, several times faster, and exact before the one division.
//!
//! Only Σ patch·template needs a pass per position. Σ patch and Σ patch² are the sums over
//! each position's rectangle, which neighbouring positions share but for a column or a row,
//! so they come from one pass over the searched area (per row, the sum under each position's
//! columns, sliding; then those added over each position's rows). The products are taken by
//! the CPU's multiply-add of 16-bit pairs (SSE2's `pmaddwd`), 8 at a time, 16 with AVX2: the
//! compiler's own vectorisation of the byte loop managed about a quarter of that.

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
    let (template_sum, template_squares) = (0..height)
        .map(|row| sum_and_squares(template.row(row)))
        .fold((0u64, 0u64), |(sum, squares), (row_sum, row_squares)| {
            (sum + row_sum, squares + row_squares)
        });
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
    let (left, top) = (positions.x as usize, positions.y as usize);
    let (across, down) = (positions.width as usize, positions.height as usize);
    let patches = patch_sums(&image, positions, width, height);
    let (template_sum, template_squares) = (template_sum as f64, template_squares as f64);
    let mut scores = everywhere(0.0)?;
    for dy in 0..down {
        for dx in 0..across {
            let x = left + dx;
            let products: u64 = (0..height)
                .map(|row| dot(&image.row(top + dy + row)[x..x + width], template.row(row)))
                .sum();
            let (sum, squares) = patches[dy * across + dx];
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
            *scores.at_2d_mut::<f32>(dy as i32, dx as i32)? = score as f32;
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

/// Σ patch and Σ patch² at every position, row by row of positions.
fn patch_sums(image: &Rows<'_>, positions: Rect, width: usize, height: usize) -> Vec<(u64, u64)> {
    let (left, top) = (positions.x as usize, positions.y as usize);
    let (across, down) = (positions.width as usize, positions.height as usize);
    // Per image row, the sums under each position's columns (`across` of them a row): the
    // first span added up, the next ones by the column that enters and the one that leaves.
    let mut spans = Vec::with_capacity(across * (down + height - 1));
    for row in top..top + down + height - 1 {
        let row = &image.row(row)[left..left + across + width - 1];
        let mut span = sum_and_squares(&row[..width]);
        spans.push(span);
        for (&leaving, &entering) in row.iter().zip(&row[width..]) {
            let (leaving, entering) = (u64::from(leaving), u64::from(entering));
            span = (
                span.0 + entering - leaving,
                span.1 + entering * entering - leaving * leaving,
            );
            spans.push(span);
        }
    }
    // A position's sums: its column span on each of its rows, added.
    (0..down)
        .flat_map(|dy| (0..across).map(move |dx| (dy, dx)))
        .map(|(dy, dx)| {
            (dy..dy + height)
                .map(|row| spans[row * across + dx])
                .fold((0, 0), |(sum, squares), span| {
                    (sum + span.0, squares + span.1)
                })
        })
        .collect()
}

/// Σ value and Σ value² of a row of bytes.
fn sum_and_squares(row: &[u8]) -> (u64, u64) {
    row.iter().fold((0u64, 0u64), |(sum, squares), &value| {
        let value = u64::from(value);
        (sum + value, squares + value * value)
    })
}

/// Σ a·b of two rows of bytes of the same length.
fn dot(a: &[u8], b: &[u8]) -> u64 {
    debug_assert_eq!(a.len(), b.len());
    // A 32-bit lane gets one pair of products of each 8 bytes (16 with AVX2): up to 16,384
    // pairs fit it, so longer rows are taken in pieces.
    const PIECE: usize = 8 * 16_384;
    a.chunks(PIECE)
        .zip(b.chunks(PIECE))
        .map(|(a, b)| dot_piece(a, b))
        .sum()
}

#[cfg(target_arch = "x86_64")]
fn dot_piece(a: &[u8], b: &[u8]) -> u64 {
    let avx2 = std::arch::is_x86_feature_detected!("avx2");
    #[allow(
        unsafe_code,
        reason = "calling a function compiled for a CPU feature needs unsafe; the CPU was checked"
    )]
    // SAFETY: `dot_avx2` requires only AVX2, which this CPU has (checked above); `dot_sse2`
    // requires SSE2, which every x86-64 CPU has.
    unsafe {
        if avx2 { dot_avx2(a, b) } else { dot_sse2(a, b) }
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn dot_piece(a: &[u8], b: &[u8]) -> u64 {
    dot_bytes(a, b)
}

/// The plain sum of products, for what is left after the last whole block.
fn dot_bytes(a: &[u8], b: &[u8]) -> u64 {
    a.iter()
        .zip(b)
        .map(|(&a, &b)| u64::from(a) * u64::from(b))
        .sum()
}

/// 16 bytes a step: widened to two vectors of 16-bit lanes, each multiplied-and-added in
/// pairs into four 32-bit lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
#[allow(
    unsafe_code,
    reason = "SIMD loads read through pointers; each reads one whole chunk of 16 bytes"
)]
fn dot_sse2(a: &[u8], b: &[u8]) -> u64 {
    use std::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_loadu_si128, _mm_madd_epi16, _mm_setzero_si128,
        _mm_storeu_si128, _mm_unpackhi_epi8, _mm_unpacklo_epi8,
    };
    let (a_blocks, b_blocks) = (a.chunks_exact(16), b.chunks_exact(16));
    let rest = dot_bytes(a_blocks.remainder(), b_blocks.remainder());
    let zero = _mm_setzero_si128();
    let mut lanes = _mm_setzero_si128();
    for (a, b) in a_blocks.zip(b_blocks) {
        // SAFETY: `a` and `b` are 16 bytes long (chunks_exact), all that one load reads.
        let (a, b) = unsafe {
            (
                _mm_loadu_si128(a.as_ptr().cast::<__m128i>()),
                _mm_loadu_si128(b.as_ptr().cast::<__m128i>()),
            )
        };
        let low = _mm_madd_epi16(_mm_unpacklo_epi8(a, zero), _mm_unpacklo_epi8(b, zero));
        let high = _mm_madd_epi16(_mm_unpackhi_epi8(a, zero), _mm_unpackhi_epi8(b, zero));
        lanes = _mm_add_epi32(lanes, _mm_add_epi32(low, high));
    }
    let mut sums = [0u32; 4];
    // SAFETY: `sums` is 16 bytes, all that one store writes.
    unsafe { _mm_storeu_si128(sums.as_mut_ptr().cast::<__m128i>(), lanes) };
    sums.iter().map(|&sum| u64::from(sum)).sum::<u64>() + rest
}

/// As [`dot_sse2`], 16 bytes widened into one vector of 16-bit lanes a step.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(
    unsafe_code,
    reason = "SIMD loads read through pointers; each reads one whole chunk of 16 bytes"
)]
fn dot_avx2(a: &[u8], b: &[u8]) -> u64 {
    use std::arch::x86_64::{
        __m128i, __m256i, _mm_loadu_si128, _mm256_add_epi32, _mm256_cvtepu8_epi16,
        _mm256_madd_epi16, _mm256_setzero_si256, _mm256_storeu_si256,
    };
    let (a_blocks, b_blocks) = (a.chunks_exact(16), b.chunks_exact(16));
    let rest = dot_bytes(a_blocks.remainder(), b_blocks.remainder());
    let mut lanes = _mm256_setzero_si256();
    for (a, b) in a_blocks.zip(b_blocks) {
        // SAFETY: `a` and `b` are 16 bytes long (chunks_exact), all that one load reads.
        let (a, b) = unsafe {
            (
                _mm_loadu_si128(a.as_ptr().cast::<__m128i>()),
                _mm_loadu_si128(b.as_ptr().cast::<__m128i>()),
            )
        };
        let products = _mm256_madd_epi16(_mm256_cvtepu8_epi16(a), _mm256_cvtepu8_epi16(b));
        lanes = _mm256_add_epi32(lanes, products);
    }
    let mut sums = [0u32; 8];
    // SAFETY: `sums` is 32 bytes, all that one store writes.
    unsafe { _mm256_storeu_si256(sums.as_mut_ptr().cast::<__m256i>(), lanes) };
    sums.iter().map(|&sum| u64::from(sum)).sum::<u64>() + rest
}

#[cfg(test)]
mod tests {
    use opencv::core::{CV_8U, Mat, Rect};
    use opencv::prelude::*;
    use proptest::prelude::*;

    use super::super::locate::MatchMethod;
    use super::super::peak::peak;
    use super::{direct_scores, dot};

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
            (rows, columns, image) in (6i32..24, 6i32..60).prop_flat_map(|(rows, columns)| {
                (Just(rows), Just(columns), proptest::collection::vec(prop_oneof![Just(0u8), Just(200u8), any::<u8>()], (rows * columns) as usize))
            }),
            template_rows in 2i32..6,
            // Past 16 columns the SIMD blocks run, and past 32 a remainder after them.
            template_columns in prop_oneof![2i32..6, 16i32..40],
            at in (0i32..4, 0i32..4),
            coefficient in any::<bool>(),
        ) {
            let image = grey_image(rows, columns, &image);
            let template_columns = template_columns.min(columns);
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

    proptest! {
        /// The SIMD products equal the plain sum, for every length (whole blocks of 16 and a
        /// remainder) and for bytes up to 255.
        #[test]
        fn products_are_the_plain_sum(
            pairs in proptest::collection::vec((prop_oneof![Just(255u8), any::<u8>()], any::<u8>()), 0..300)
        ) {
            let (a, b): (Vec<u8>, Vec<u8>) = pairs.into_iter().unzip();
            let plain: u64 = a.iter().zip(&b).map(|(&a, &b)| u64::from(a) * u64::from(b)).sum();
            prop_assert_eq!(dot(&a, &b), plain);
            // The SSE2 version too, which a CPU with AVX2 never picks.
            #[cfg(target_arch = "x86_64")]
            {
                #[allow(unsafe_code, reason = "a test of the SSE2 version itself")]
                // SAFETY: every x86-64 CPU has SSE2.
                let sse2 = unsafe { super::dot_sse2(&a, &b) };
                prop_assert_eq!(sse2, plain);
            }
        }
    }

    /// A row longer than a 32-bit lane can sum in one go, all at the largest product.
    #[test]
    fn a_row_of_a_million_bright_pixels_does_not_overflow() {
        let row = vec![255u8; 1 << 20];
        assert_eq!(dot(&row, &row), (1u64 << 20) * 255 * 255);
    }
}
