//! 3D reconstruction of recognised objects from a stereo pair: segment and recognise in the
//! left image, find the same object in the right image (same rows after rectification, same
//! class, a compatible hue and size, positive disparity), compute its feature points in both
//! views and triangulate them.
//!
//! Work happens in rectified coordinates. A camera whose calibration is already rectified and
//! free of distortion (the synthetic one) is used as it is; any other pair is rectified first,
//! and the pixel coordinates reported are then those of the rectified images.

use nalgebra::{Matrix3, Point2, Vector3};
use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use crate::segment::ObjectClass;
use crate::segment::{
    Candidate, SMOOTHING_KERNEL_PX, SegmentParams, ShapeClassifier, ShapeFeatures, ThresholdMode,
    expand_within, feature_points, segment_with_cancel, smoothed,
};
use crate::stereo::camera_model::CameraCalibration;
use crate::stereo::silhouette::{self, Upright, View};
use crate::{Cancel, VisionError};

mod geometry;
mod pairing;
mod refine;

pub use geometry::triangulate;
use geometry::{project, rectified, reprojection_rms, stereo_covariance};
use pairing::find_partner;
use refine::{correct_bar_ends, refine_by_axis_disparity};

/// How far apart the rows of one object may lie in the two rectified views, in pixels.
const ROW_TOLERANCE_PX: i32 = 6;
/// The nearest object reconstructed, in metres: it bounds the disparity searched.
const NEAREST_M: f64 = 0.3;
/// Margin around the right-image search band, in pixels.
const SEARCH_MARGIN_PX: i32 = 20;
/// Less disparity than this is a point at infinity (or the same image twice), not an object.
const MIN_DISPARITY_PX: f64 = 1.0;
/// Smallest assumed localisation error of a feature point, in pixels.
const MIN_POINT_SIGMA_PX: f64 = 0.25;
/// A silhouette fit that keeps fewer of the edges than this is not trusted.
const MIN_FIT_INLIERS: f64 = 0.5;
/// The depth error a silhouette fit's own statistics do not see (model and rendering
/// mismatch), added in quadrature to its standard error. Chosen on the tuning layouts, where
/// every depth error then falls within 2σ (99 % on the evaluation layouts).
const MODEL_DEPTH_SIGMA_M: f64 = 0.0005;

/// One feature point seen in both views.
#[derive(Debug, Clone, PartialEq)]
pub struct ReconstructedPoint {
    pub name: &'static str,
    /// In the rectified left and right images.
    pub left: Point2<f64>,
    pub right: Point2<f64>,
    /// In the left camera's optical frame (x right, y down, z forward), metres.
    pub position_m: Vector3<f64>,
    /// RMS over both views of the refined point's reprojection, pixels.
    pub reprojection_error_px: f64,
    /// Of `position_m` (m², the same frame): its pixels' localisation sideways, its depth's
    /// standard error along the line of sight.
    pub covariance: Matrix3<f64>,
}

#[derive(Debug, Clone)]
pub struct ReconstructedObject {
    pub class: ObjectClass,
    pub confidence: f64,
    pub left: Candidate,
    pub right_bbox: Rect,
    pub points: Vec<ReconstructedPoint>,
    /// A bottle's top-neck point (the centre of its top), a handle's middle.
    pub position_m: Vector3<f64>,
    /// Bottles: top-neck to bottom.
    pub height_m: Option<f64>,
    /// Handles: left end to right end.
    pub width_m: Option<f64>,
    /// RMS over the object's points.
    pub reprojection_error_px: f64,
    /// Standard error of `position_m`'s depth, from the disparity's: the points' row mismatch
    /// between the views estimates how well they are located.
    pub depth_sigma_m: f64,
    /// Of `position_m` (m², the left eye's optical frame): `depth_sigma_m` along the line of
    /// sight, the points' localisation across it.
    pub covariance: Matrix3<f64>,
}

/// A recognised left object without a partner in the right view.
#[derive(Debug, Clone)]
pub struct UnmatchedObject {
    pub class: ObjectClass,
    pub left: Candidate,
    pub reason: String,
}

#[derive(Debug, Clone)]
pub struct Reconstruction {
    pub objects: Vec<ReconstructedObject>,
    pub unmatched: Vec<UnmatchedObject>,
    /// The rectified right image the objects were matched in: the coordinates of their right
    /// boxes and points.
    pub rectified_right: Mat,
}

/// Reconstructs the recognised objects of `roi` (left image coordinates), checking `cancel`
/// between the segmentations and the objects.
pub fn reconstruct(
    left: &Mat,
    right: &Mat,
    calibration: &CameraCalibration,
    roi: Rect,
    params: &SegmentParams,
    classifier: &ShapeClassifier,
    cancel: &Cancel,
) -> Result<Reconstruction, VisionError> {
    let stereo = calibration
        .stereo
        .as_ref()
        .ok_or_else(|| VisionError::UnsupportedImage {
            reason: "the calibration is of a mono camera; reconstruction needs a stereo one".into(),
        })?;
    if left.size()? != right.size()? {
        return Err(VisionError::UnsupportedImage {
            reason: format!(
                "the left image is {}x{} but the right one {}x{}",
                left.cols(),
                left.rows(),
                right.cols(),
                right.rows()
            ),
        });
    }
    let (left, right) = rectified(left, right, calibration, stereo)?;
    let projections = (stereo.projection_left, stereo.projection_right);
    let focal = stereo.projection_left[(0, 0)];
    let baseline = -stereo.projection_right[(0, 3)] / focal;
    let max_disparity = (focal * baseline / NEAREST_M).ceil() as i32;
    cancel.check()?;
    let segmentation = segment_with_cancel(&left, roi, params, cancel)?;
    let mut objects = Vec::new();
    let mut unmatched = Vec::new();
    // The right view is segmented as the left was (the dim-light attempt's parameters when the
    // left needed them).
    let params = &segmentation.params;
    // Their silhouettes' edges too: a faded object's colour step is lost in the noise of the
    // single pixels the mean was for.
    let smoothed_views = if params.smooth {
        let whole = Rect::new(0, 0, left.cols(), left.rows());
        Some((smoothed(&left, whole)?, smoothed(&right, whole)?))
    } else {
        None
    };
    let (view_left, view_right) = smoothed_views
        .as_ref()
        .map_or((&left, &right), |(left, right)| (left, right));
    for candidate in segmentation.candidates {
        cancel.check()?;
        let verdict = classifier.classify(&ShapeFeatures::of(&candidate.object));
        let Some(class) = verdict.class else {
            continue;
        };
        let bbox = candidate.object.bbox;
        let band = Rect::new(
            bbox.x - max_disparity,
            bbox.y - ROW_TOLERANCE_PX,
            bbox.width + max_disparity,
            bbox.height + 2 * ROW_TOLERANCE_PX,
        );
        let search = expand_within(band, SEARCH_MARGIN_PX, right.cols(), right.rows());
        // The same parameters in both views: open loop looks for the same fixed interval. The
        // closed loop over the right band (other objects in it, another noise) may not find
        // this object's minimum; then the interval that segmented it on the left is tried.
        let mut partner = find_partner(
            &right, search, params, &candidate, class, classifier, cancel,
        )?;
        if partner.is_none() && params.mode == ThresholdMode::ClosedLoop {
            let fixed = SegmentParams {
                mode: ThresholdMode::OpenLoop {
                    start: candidate.object.start,
                    width: candidate.object.width,
                },
                ..*params
            };
            partner = find_partner(
                &right, search, &fixed, &candidate, class, classifier, cancel,
            )?;
        }
        let Some(partner) = partner else {
            unmatched.push(UnmatchedObject {
                class,
                left: candidate,
                reason:
                    "no object of the same class, hue and size on the same rows of the right image"
                        .into(),
            });
            continue;
        };
        let left_points = feature_points(&candidate.object, class)?;
        let right_points = feature_points(&partner.object, class)?;
        let mut points = Vec::new();
        for point in &left_points {
            let Some(other) = right_points.iter().find(|other| other.name == point.name) else {
                continue;
            };
            let rectified_point = triangulate(&projections, point.position, other.position);
            let position_m = stereo.rectification_left.transpose() * rectified_point;
            points.push(ReconstructedPoint {
                name: point.name,
                left: point.position,
                right: other.position,
                position_m,
                reprojection_error_px: reprojection_rms(
                    &projections,
                    &rectified_point,
                    point.position,
                    other.position,
                ),
                // Set once the object's localisation and depth error are known.
                covariance: Matrix3::zeros(),
            });
        }
        let views = || {
            [
                View {
                    image: view_left,
                    object: &candidate.object,
                    projection: projections.0,
                },
                View {
                    image: view_right,
                    object: &partner.object,
                    projection: projections.1,
                },
            ]
        };
        let in_rectified = |name: &str| {
            points
                .iter()
                .find(|point| point.name == name)
                .map(|point| (stereo.rectification_left * point.position_m, point))
        };
        let fitted = match class {
            ObjectClass::Bottle | ObjectClass::Glass => {
                let kind = if class == ObjectClass::Glass {
                    Upright::Glass
                } else {
                    Upright::Bottle
                };
                let initial: Vec<_> = ["top_neck", "bottom"]
                    .into_iter()
                    .filter_map(|name| {
                        in_rectified(name).map(|(position, point)| {
                            (point.name, position, [point.left, point.right])
                        })
                    })
                    .collect();
                silhouette::fit_standing(kind, views(), &initial)?
            }
            ObjectClass::Handle => match (in_rectified("left_end"), in_rectified("right_end")) {
                (Some((a, _)), Some((b, _))) => silhouette::fit_bar(views(), [a, b])?,
                _ => None,
            },
        };
        let fitted = fitted.filter(|fit| fit.inliers >= MIN_FIT_INLIERS);
        match &fitted {
            Some(fit) => {
                for (name, position) in &fit.points {
                    let Some(point) = points.iter_mut().find(|point| point.name == *name) else {
                        continue;
                    };
                    let projected = project(&projections.1, position);
                    point.right = Point2::new(projected.x, point.right.y);
                    point.reprojection_error_px =
                        reprojection_rms(&projections, position, point.left, point.right);
                    point.position_m = stereo.rectification_left.transpose() * position;
                }
            }
            None if class == ObjectClass::Handle => correct_bar_ends(
                &mut points,
                &projections,
                stereo,
                f64::from(partner.object.bbox.height),
            ),
            None => refine_by_axis_disparity(
                &candidate.object,
                &partner.object,
                &mut points,
                &projections,
                stereo,
            )?,
        }
        let named = |name: &str| {
            points
                .iter()
                .find(|point| point.name == name)
                .map(|point| point.position_m)
        };
        let (position_m, height_m, width_m) = match class {
            ObjectClass::Bottle | ObjectClass::Glass => (
                named("top_neck"),
                named("top_neck")
                    .zip(named("bottom"))
                    .map(|(a, b)| (a - b).norm()),
                None,
            ),
            ObjectClass::Handle => (
                named("middle"),
                None,
                named("left_end")
                    .zip(named("right_end"))
                    .map(|(a, b)| (a - b).norm()),
            ),
        };
        let in_front = points.iter().all(|point| {
            point.left.x - point.right.x >= MIN_DISPARITY_PX
                && point.position_m.iter().all(|value| value.is_finite())
                && point.position_m.z > 0.0
        });
        if !in_front {
            unmatched.push(UnmatchedObject {
                class,
                left: candidate,
                reason: format!(
                    "its match in the right image has less than {MIN_DISPARITY_PX} px disparity: no depth"
                ),
            });
            continue;
        }
        let Some(position_m) = position_m.or_else(|| points.first().map(|point| point.position_m))
        else {
            unmatched.push(UnmatchedObject {
                class,
                left: candidate,
                reason: "its feature points were not found in both views".into(),
            });
            continue;
        };
        let reprojection_error_px = (points
            .iter()
            .map(|point| point.reprojection_error_px.powi(2))
            .sum::<f64>()
            / points.len().max(1) as f64)
            .sqrt();
        let row_sigma = (points
            .iter()
            .map(|point| (point.left.y - point.right.y).powi(2))
            .sum::<f64>()
            / (2.0 * points.len().max(1) as f64))
            .sqrt()
            .max(MIN_POINT_SIGMA_PX);
        // Z = f B / d: dZ = Z^2 / (f B) dd, with the disparity's error sqrt(2) times a point's.
        // The fit's standard error takes its rows' residuals as independent; after the
        // dim-light mean each row shares its noise with its neighbours', so the fit has about
        // a kernel's height fewer independent rows than it counts.
        let shared_rows = if params.smooth {
            f64::from(SMOOTHING_KERNEL_PX).sqrt()
        } else {
            1.0
        };
        let fitted_sigma = fitted
            .as_ref()
            .map(|fit| (fit.depth_sigma_m * shared_rows).hypot(MODEL_DEPTH_SIGMA_M));
        let depth_sigma = |position: &Vector3<f64>| {
            fitted_sigma.unwrap_or_else(|| {
                position.z.powi(2) / (focal * baseline) * std::f64::consts::SQRT_2 * row_sigma
            })
        };
        let covariance = |position: &Vector3<f64>| {
            stereo_covariance(
                position,
                &stereo.rectification_left,
                focal,
                row_sigma,
                depth_sigma(position),
            )
        };
        for point in &mut points {
            point.covariance = covariance(&point.position_m);
        }
        let depth_sigma_m = depth_sigma(&position_m);
        objects.push(ReconstructedObject {
            class,
            confidence: verdict.confidence,
            right_bbox: partner.object.bbox,
            left: candidate,
            points,
            position_m,
            height_m,
            width_m,
            reprojection_error_px,
            depth_sigma_m,
            covariance: covariance(&position_m),
        });
    }
    Ok(Reconstruction {
        objects,
        unmatched,
        rectified_right: right,
    })
}

#[cfg(test)]
mod tests;
