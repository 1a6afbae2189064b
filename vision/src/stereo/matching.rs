//! Sparse stereo matching of strong corners along rectified rows: the check that matching and
//! subpixel code hold on images nobody here made (the Middlebury pairs), and the building block
//! for matching textured points.
//!
//! Each corner of the left image (Shi-Tomasi, refined to subpixel) is searched for on the same
//! row of the right image by normalised cross-correlation of a square patch, over the disparity
//! range; the peak is refined to subpixel with a parabola through its neighbours. A match is
//! kept when its peak is high, clearly above any other peak, and the right patch finds the left
//! one again (left-right consistency).

use nalgebra::Point2;
use opencv::core::{Mat, Point2f, Rect, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;
use crate::corners::{grey, refine_to_subpixel};

/// One corner matched across the pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerMatch {
    /// Where the corner is in the left image (subpixel).
    pub left: Point2<f64>,
    /// Left x minus right x, subpixel.
    pub disparity: f64,
    /// Normalised cross-correlation at the peak, -1..1.
    pub score: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchParams {
    pub max_corners: usize,
    pub max_disparity: u32,
    /// Half the side of the correlation patch.
    pub half_patch: i32,
    /// Peaks below this correlation are not matches.
    pub min_score: f64,
    /// A second peak (more than 2 px away) above this share of the best makes the match ambiguous.
    pub max_second_peak: f64,
    /// Left-right consistency, pixels.
    pub max_round_trip_px: f64,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            max_corners: 800,
            max_disparity: 128,
            half_patch: 7,
            min_score: 0.85,
            max_second_peak: 0.95,
            max_round_trip_px: 1.0,
        }
    }
}

/// The correlation of `template` along the strip, best first: (offset of the best, its score,
/// the best score more than 2 px away from it, the scores).
fn correlate(
    template: &impl opencv::core::ToInputArray,
    strip: &impl opencv::core::ToInputArray,
) -> Result<(usize, f64, f64, Vec<f32>), VisionError> {
    let mut scores = Mat::default();
    imgproc::match_template(
        strip,
        template,
        &mut scores,
        imgproc::TM_CCOEFF_NORMED,
        &opencv::core::no_array(),
    )?;
    let values: Vec<f32> = scores.data_typed::<f32>()?.to_vec();
    let (best, best_score) = values
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(index, score)| (index, f64::from(*score)))
        .unwrap_or((0, f64::NEG_INFINITY));
    let second = values
        .iter()
        .enumerate()
        .filter(|(index, _)| index.abs_diff(best) > 2)
        .map(|(_, score)| f64::from(*score))
        .fold(f64::NEG_INFINITY, f64::max);
    Ok((best, best_score, second, values))
}

/// The parabola's vertex through the peak and its neighbours, as an offset in -0.5..0.5.
fn subpixel(values: &[f32], best: usize) -> f64 {
    if best == 0 || best + 1 >= values.len() {
        return 0.0;
    }
    let (a, b, c) = (
        f64::from(values[best - 1]),
        f64::from(values[best]),
        f64::from(values[best + 1]),
    );
    let denominator = a - 2.0 * b + c;
    if denominator.abs() < 1e-12 {
        0.0
    } else {
        (0.5 * (a - c) / denominator).clamp(-0.5, 0.5)
    }
}

/// Matches the left image's strong corners in the right image of a rectified pair.
pub fn match_corners(
    left: &Mat,
    right: &Mat,
    params: &MatchParams,
) -> Result<Vec<CornerMatch>, VisionError> {
    if left.size()? != right.size()? {
        return Err(VisionError::UnsupportedImage {
            reason: "the left and right images differ in size".into(),
        });
    }
    let (left, right) = (grey(left)?, grey(right)?);
    let mut corners = Vector::<Point2f>::new();
    imgproc::good_features_to_track(
        &left,
        &mut corners,
        params.max_corners as i32,
        0.01,
        10.0,
        &opencv::core::no_array(),
        3,
        false,
        0.04,
    )?;
    if corners.is_empty() {
        return Ok(Vec::new());
    }
    refine_to_subpixel(&left, &mut corners, 5)?;
    let h = params.half_patch;
    let side = 2 * h + 1;
    let (width, height) = (left.cols(), left.rows());
    let max_disparity = params.max_disparity as i32;
    let mut matches = Vec::new();
    for corner in corners.iter() {
        let (x, y) = (corner.x.round() as i32, corner.y.round() as i32);
        if x - h < 0 || y - h < 0 || x + h >= width || y + h >= height {
            continue;
        }
        let template = Mat::roi(&left, Rect::new(x - h, y - h, side, side))?;
        // Right x from x - max_disparity to x: the strip's first offset is the largest disparity.
        let strip_left = (x - max_disparity - h).max(0);
        let strip = Mat::roi(
            &right,
            Rect::new(strip_left, y - h, x + h + 1 - strip_left, side),
        )?;
        let (best, score, second, values) = correlate(&template, &strip)?;
        if score < params.min_score || second > params.max_second_peak * score {
            continue;
        }
        let right_x = f64::from(strip_left + h) + best as f64 + subpixel(&values, best);
        // Back from the right patch into the left row.
        let right_centre = strip_left + h + best as i32;
        let back_template = Mat::roi(&right, Rect::new(right_centre - h, y - h, side, side))?;
        let back_right = (right_centre + max_disparity + h).min(width - 1);
        let back_strip = Mat::roi(
            &left,
            Rect::new(
                right_centre - h,
                y - h,
                back_right - (right_centre - h) + 1,
                side,
            ),
        )?;
        let (back_best, _, _, back_values) = correlate(&back_template, &back_strip)?;
        let left_again =
            f64::from(right_centre) + back_best as f64 + subpixel(&back_values, back_best);
        if (left_again - f64::from(x)).abs() > params.max_round_trip_px {
            continue;
        }
        matches.push(CornerMatch {
            left: Point2::new(f64::from(corner.x), f64::from(corner.y)),
            // The patch sits on the corner's whole pixel: measure from there.
            disparity: f64::from(x) - right_x,
            score,
        });
    }
    Ok(matches)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::test_support::opencv_sample as sample;

    /// Middlebury's aloe pair against its ground-truth disparity, to a fraction of a pixel.
    /// The truth is stored in whole pixels, so even exact disparities would differ from it by
    /// up to 0.5 px (0.25 on average, half of them within 0.25): the figures below are near that
    /// floor. Measured: 565 corners where the truth is known, mean |d - truth| 0.54 px, 95th
    /// percentile 0.81 px, 48 % within 0.25 px, 98.8 % within 1 px.
    #[test]
    fn aloe_corners_match_the_ground_truth_disparity() {
        let left = sample("aloeL.jpg", opencv::imgcodecs::IMREAD_COLOR);
        let right = sample("aloeR.jpg", opencv::imgcodecs::IMREAD_COLOR);
        let truth = sample("aloeGT.png", opencv::imgcodecs::IMREAD_GRAYSCALE);
        let params = MatchParams {
            max_disparity: 255,
            ..MatchParams::default()
        };
        let matches = match_corners(&left, &right, &params).unwrap();
        let mut errors: Vec<f64> = matches
            .iter()
            .filter_map(|found| {
                let (x, y) = (found.left.x.round() as i32, found.left.y.round() as i32);
                let expected = f64::from(*truth.at_2d::<u8>(y, x).unwrap());
                (expected != 0.0).then(|| (found.disparity - expected).abs())
            })
            .collect();
        errors.sort_by(f64::total_cmp);
        let checked = errors.len();
        assert!(
            checked >= 200,
            "only {checked} corners matched where the truth is known"
        );
        let share = |limit: f64| {
            errors.iter().filter(|error| **error <= limit).count() as f64 / checked as f64
        };
        let mean = errors.iter().sum::<f64>() / checked as f64;
        let p95 = errors[checked * 95 / 100];
        let summary = format!(
            "{checked} corners: mean {mean:.3} px, p95 {p95:.3} px, {:.1} % within 0.25 px, {:.1} % within 1 px",
            100.0 * share(0.25),
            100.0 * share(1.0)
        );
        assert!(share(1.0) >= 0.97, "{summary}");
        assert!(mean <= 0.6, "{summary}");
        assert!(p95 <= 0.9, "{summary}");
        assert!(share(0.25) >= 0.45, "{summary}");
    }
}
