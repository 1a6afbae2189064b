//! The fallbacks when a silhouette model does not fit: a bottle's depth from the disparity of
//! its silhouette's middle line, a handle's ends moved from its rims to its axis.

use nalgebra::{Matrix3x4, Point2};
use opencv::prelude::*;

use super::ReconstructedPoint;
use super::geometry::{reprojection_rms, triangulate};
use crate::VisionError;
use crate::stereo::camera_model::StereoExtrinsics;

/// A bottle is a solid of revolution standing straight: row by row, the middle of its
/// silhouette is its axis' projection in either view, so the disparity of the middles over the
/// body's rows (a straight line in the row, since the axis is straight) pins the depth far better
/// than the two feature points alone. Each point keeps its left position and gets the fitted
/// disparity at its row; then it is triangulated again.
pub(super) fn refine_by_axis_disparity(
    left: &crate::segment::SegmentedObject,
    right: &crate::segment::SegmentedObject,
    points: &mut [ReconstructedPoint],
    projections: &(Matrix3x4<f64>, Matrix3x4<f64>),
    stereo: &StereoExtrinsics,
) -> Result<(), VisionError> {
    let middle =
        |object: &crate::segment::SegmentedObject, y: i32| -> Result<Option<f64>, VisionError> {
            let row = y - object.bbox.y;
            if row < 0 || row >= object.bbox.height {
                return Ok(None);
            }
            let columns = object.bbox.width as usize;
            let data = object.mask.data_bytes()?;
            let line = &data[row as usize * columns..(row as usize + 1) * columns];
            let first = line.iter().position(|value| *value != 0);
            let last = line.iter().rposition(|value| *value != 0);
            Ok(first
                .zip(last)
                .map(|(first, last)| f64::from(object.bbox.x) + (first + last) as f64 / 2.0))
        };
    let (top, height) = (left.bbox.y, left.bbox.height);
    let mut samples = Vec::new();
    // The body: below the neck and shoulders, above the rounded bottom edge.
    for y in top + height * 2 / 5..top + height * 19 / 20 {
        if let (Some(l), Some(r)) = (middle(left, y)?, middle(right, y)?) {
            samples.push((f64::from(y), l - r));
        }
    }
    if samples.len() < 10 {
        return Ok(());
    }
    // Least squares d = a + b y.
    let count = samples.len() as f64;
    let (sum_y, sum_d) = samples
        .iter()
        .fold((0.0, 0.0), |(y, d), sample| (y + sample.0, d + sample.1));
    let (mean_y, mean_d) = (sum_y / count, sum_d / count);
    let (covariance, variance) = samples.iter().fold((0.0, 0.0), |(c, v), (y, d)| {
        (c + (y - mean_y) * (d - mean_d), v + (y - mean_y).powi(2))
    });
    let slope = if variance > f64::EPSILON {
        covariance / variance
    } else {
        0.0
    };
    for point in points.iter_mut() {
        let disparity = mean_d + slope * (point.left.y - mean_y);
        let right = Point2::new(point.left.x - disparity, point.right.y);
        let position = triangulate(projections, point.left, right);
        point.right = right;
        point.reprojection_error_px = reprojection_rms(projections, &position, point.left, right);
        point.position_m = stereo.rectification_left.transpose() * position;
    }
    Ok(())
}

/// A handle is a bar of round section: the silhouette's ends are not its axis' ends but the
/// rims of its end faces nearest to or farthest from each camera (which one depends on which
/// side of the camera the end lies), so the two views see different points and the
/// disparity is off by up to a pixel. From a first triangulation and the bar's radius (its
/// image thickness), move each view's end point to where the axis end projects, triangulate
/// again, and put the middle halfway between the ends.
pub(super) fn correct_bar_ends(
    points: &mut [ReconstructedPoint],
    projections: &(Matrix3x4<f64>, Matrix3x4<f64>),
    stereo: &StereoExtrinsics,
    thickness_px: f64,
) {
    let focal = projections.0[(0, 0)];
    let centres = [projections.0[(0, 2)], projections.1[(0, 2)]];
    // Camera centres in the rectified frame: the left at the origin, the right at +B on x.
    let baseline = -projections.1[(0, 3)] / focal;
    let camera_x = [0.0, baseline];
    for (name, outward) in [("left_end", -1.0), ("right_end", 1.0)] {
        let Some(index) = points.iter().position(|point| point.name == name) else {
            continue;
        };
        let end = stereo.rectification_left * points[index].position_m;
        if end.z <= f64::EPSILON {
            continue;
        }
        let radius = thickness_px / 2.0 * end.z / focal;
        let mut corrected = [points[index].left, points[index].right];
        for (view, pixel) in corrected.iter_mut().enumerate() {
            let offset = end.x - camera_x[view];
            // The extreme point toward `outward` lies at the nearest depth when the end is on
            // that side of the camera, else at the farthest.
            let depth = if offset * outward > 0.0 {
                end.z - radius
            } else {
                end.z + radius
            };
            pixel.x = centres[view] + (pixel.x - centres[view]) * depth / end.z;
        }
        let position = triangulate(projections, corrected[0], corrected[1]);
        points[index].left = corrected[0];
        points[index].right = corrected[1];
        points[index].reprojection_error_px =
            reprojection_rms(projections, &position, corrected[0], corrected[1]);
        points[index].position_m = stereo.rectification_left.transpose() * position;
    }
    let end = |name: &str| {
        points
            .iter()
            .find(|point| point.name == name)
            .map(|point| point.position_m)
    };
    if let (Some(left), Some(right)) = (end("left_end"), end("right_end"))
        && let Some(middle) = points.iter_mut().find(|point| point.name == "middle")
    {
        middle.position_m = (left + right) / 2.0;
    }
}
