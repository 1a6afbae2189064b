//! 3D reconstruction of recognised objects from a stereo pair: segment and recognise in the
//! left image, find the same object in the right image (same rows after rectification, same
//! class, a compatible hue and size, positive disparity), compute its feature points in both
//! views and triangulate them.
//!
//! Work happens in rectified coordinates. A camera whose calibration is already rectified and
//! free of distortion (the synthetic one) is used as it is; any other pair is rectified first,
//! and the pixel coordinates reported are then those of the rectified images.

use nalgebra::{Matrix3x4, Matrix4, Point2, Vector3, Vector4};
use opencv::calib3d;
use opencv::core::{Mat, Rect, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;
use crate::stereo::camera_model::{CameraCalibration, StereoExtrinsics, to_opencv};
use crate::segment::{
    Candidate, SegmentParams, ShapeClassifier, ShapeFeatures, ThresholdMode, expand_within,
    feature_points, interval_contains, segment,
};
use crate::stereo::silhouette::{self, Upright, View};
use crate::sim::ObjectClass;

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

/// Reconstructs the recognised objects of `roi` (left image coordinates).
pub fn reconstruct(
    left: &Mat,
    right: &Mat,
    calibration: &CameraCalibration,
    roi: Rect,
    params: &SegmentParams,
    classifier: &ShapeClassifier,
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
    let segmentation = segment(&left, roi, params)?;
    let mut objects = Vec::new();
    let mut unmatched = Vec::new();
    for candidate in segmentation.candidates {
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
        let mut partner = find_partner(&right, search, params, &candidate, class, classifier)?;
        if partner.is_none() && params.mode == ThresholdMode::ClosedLoop {
            let fixed = SegmentParams {
                mode: ThresholdMode::OpenLoop {
                    start: candidate.object.start,
                    width: candidate.object.width,
                },
                ..*params
            };
            partner = find_partner(&right, search, &fixed, &candidate, class, classifier)?;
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
            });
        }
        let views = || {
            [
                View {
                    image: &left,
                    object: &candidate.object,
                    projection: projections.0,
                },
                View {
                    image: &right,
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
        let depth_sigma_m = match &fitted {
            Some(fit) => fit.depth_sigma_m.hypot(MODEL_DEPTH_SIGMA_M),
            None => {
                position_m.z.powi(2) / (focal * baseline) * std::f64::consts::SQRT_2 * row_sigma
            }
        };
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
        });
    }
    Ok(Reconstruction {
        objects,
        unmatched,
        rectified_right: right,
    })
}

/// The object of `class` in the right image's `search` region that is `candidate` seen from
/// the right: same hues, same rows and size, and to the left (positive disparity).
fn find_partner(
    right: &Mat,
    search: Rect,
    params: &SegmentParams,
    candidate: &Candidate,
    class: ObjectClass,
    classifier: &ShapeClassifier,
) -> Result<Option<Candidate>, VisionError> {
    let bbox = candidate.object.bbox;
    Ok(segment(right, search, params)?
        .candidates
        .into_iter()
        .filter(|other| classifier.classify(&ShapeFeatures::of(&other.object)).class == Some(class))
        .filter(|other| {
            // Both views' intervals hold the object's hue, so they share steps; the closed
            // loop may centre them differently (a partly hidden object's view with more of
            // its occluder moves the minimum), so their centres are not compared.
            let (a, b) = (&other.object, &candidate.object);
            interval_contains(a.start, a.width, b.start)
                || interval_contains(b.start, b.width, a.start)
        })
        .filter(|other| {
            let (a, b) = (other.object.bbox, bbox);
            let ratio = f64::from(a.height) / f64::from(b.height.max(1));
            (0.75..=1.33).contains(&ratio)
                && (a.y - b.y).abs() <= ROW_TOLERANCE_PX
                && ((a.y + a.height) - (b.y + b.height)).abs() <= ROW_TOLERANCE_PX
                && other.object.centroid.x < candidate.object.centroid.x - MIN_DISPARITY_PX
        })
        .min_by_key(|other| {
            let (a, b) = (other.object.bbox, bbox);
            (a.y - b.y).abs() + ((a.y + a.height) - (b.y + b.height)).abs()
        }))
}

/// A bottle is a solid of revolution standing straight: row by row, the middle of its
/// silhouette is its axis' projection in either view, so the disparity of the middles over the
/// body's rows (a straight line in the row, since the axis is straight) pins the depth far better
/// than the two feature points alone. Each point keeps its left position and gets the fitted
/// disparity at its row; then it is triangulated again.
fn refine_by_axis_disparity(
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
fn correct_bar_ends(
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

/// The pair in rectified coordinates (as it is when the calibration says it already is).
fn rectified(
    left: &Mat,
    right: &Mat,
    calibration: &CameraCalibration,
    stereo: &StereoExtrinsics,
) -> Result<(Mat, Mat), VisionError> {
    let identity = nalgebra::Matrix3::identity();
    let already = calibration
        .left
        .distortion
        .iter()
        .all(|value| *value == 0.0)
        && stereo.right.distortion.iter().all(|value| *value == 0.0)
        && stereo.rectification_left == identity
        && stereo.rectification_right == identity
        && stereo.projection_left.fixed_view::<3, 3>(0, 0) == calibration.left.camera_matrix()
        && stereo.projection_right.fixed_view::<3, 3>(0, 0) == stereo.right.camera_matrix();
    if already {
        return Ok((left.try_clone()?, right.try_clone()?));
    }
    let size = Size::new(left.cols(), left.rows());
    let remap = |image: &Mat,
                 camera: nalgebra::Matrix3<f64>,
                 distortion: &[f64],
                 rectification: nalgebra::Matrix3<f64>,
                 projection: Matrix3x4<f64>|
     -> Result<Mat, VisionError> {
        let (mut map_x, mut map_y) = (Mat::default(), Mat::default());
        calib3d::init_undistort_rectify_map(
            &to_opencv(&camera)?,
            &Mat::from_slice(distortion)?,
            &to_opencv(&rectification)?,
            &to_opencv(&projection)?,
            size,
            opencv::core::CV_32FC1,
            &mut map_x,
            &mut map_y,
        )?;
        let mut output = Mat::default();
        imgproc::remap(
            image,
            &mut output,
            &map_x,
            &map_y,
            imgproc::INTER_LINEAR,
            opencv::core::BORDER_CONSTANT,
            opencv::core::Scalar::all(0.0),
        )?;
        Ok(output)
    };
    Ok((
        remap(
            left,
            calibration.left.camera_matrix(),
            &calibration.left.distortion,
            stereo.rectification_left,
            stereo.projection_left,
        )?,
        remap(
            right,
            stereo.right.camera_matrix(),
            &stereo.right.distortion,
            stereo.rectification_right,
            stereo.projection_right,
        )?,
    ))
}

fn project(projection: &Matrix3x4<f64>, point: &Vector3<f64>) -> Point2<f64> {
    let image = projection * Vector4::new(point.x, point.y, point.z, 1.0);
    Point2::new(image.x / image.z, image.y / image.z)
}

fn reprojection_rms(
    (left_projection, right_projection): &(Matrix3x4<f64>, Matrix3x4<f64>),
    point: &Vector3<f64>,
    left: Point2<f64>,
    right: Point2<f64>,
) -> f64 {
    let error = (project(left_projection, point) - left).norm_squared()
        + (project(right_projection, point) - right).norm_squared();
    (error / 2.0).sqrt()
}

/// Linear triangulation (the DLT's smallest singular vector), then Gauss-Newton on the
/// reprojection error in both views.
pub fn triangulate(
    projections: &(Matrix3x4<f64>, Matrix3x4<f64>),
    left: Point2<f64>,
    right: Point2<f64>,
) -> Vector3<f64> {
    let (p, q) = projections;
    let mut a = Matrix4::zeros();
    for (row, (projection, pixel)) in [(p, left), (q, right)].into_iter().enumerate() {
        a.set_row(2 * row, &(projection.row(2) * pixel.x - projection.row(0)));
        a.set_row(
            2 * row + 1,
            &(projection.row(2) * pixel.y - projection.row(1)),
        );
    }
    let svd = a.svd(false, true);
    let mut point = match svd.v_t {
        Some(v_t) => {
            let smallest = (0..4)
                .min_by(|i, j| svd.singular_values[*i].total_cmp(&svd.singular_values[*j]))
                .unwrap_or(3);
            let h = v_t.row(smallest).transpose();
            if h[3].abs() > f64::EPSILON {
                Vector3::new(h[0] / h[3], h[1] / h[3], h[2] / h[3])
            } else {
                Vector3::new(h[0], h[1], h[2])
            }
        }
        None => Vector3::zeros(),
    };
    for _ in 0..10 {
        // Residuals r (4) and their Jacobian J (4x3), numerically: the projections are smooth.
        let residual = |x: &Vector3<f64>| {
            let (l, r) = (project(p, x), project(q, x));
            Vector4::new(l.x - left.x, l.y - left.y, r.x - right.x, r.y - right.y)
        };
        let r0 = residual(&point);
        let mut jacobian = nalgebra::Matrix4x3::zeros();
        for axis in 0..3 {
            let step = 1e-6 * (1.0 + point[axis].abs());
            let mut moved = point;
            moved[axis] += step;
            jacobian.set_column(axis, &((residual(&moved) - r0) / step));
        }
        let normal = jacobian.transpose() * jacobian;
        let Some(inverse) = normal.try_inverse() else {
            break;
        };
        let update = inverse * jacobian.transpose() * r0;
        point -= update;
        if update.norm() < 1e-12 {
            break;
        }
    }
    point
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    use super::*;
    use crate::stereo::camera_model::PinholeIntrinsics;
    use crate::segment::{DEFAULT_NOISE_DISTANCE, built_in_references};
    use crate::sim::{Illumination, PanTilt, StereoRig, SyntheticStereoCamera};

    fn bumblebee() -> CameraCalibration {
        CameraCalibration::ideal_stereo(
            PinholeIntrinsics {
                width: 1024,
                height: 768,
                fx: 800.0,
                fy: 800.0,
                cx: 511.5,
                cy: 383.5,
                distortion: vec![],
            },
            0.12,
            "test",
        )
    }

    #[test]
    fn triangulation_recovers_known_points_and_degrades_with_noise_as_expected() {
        let calibration = bumblebee();
        let stereo = calibration.stereo.clone().unwrap();
        let projections = (stereo.projection_left, stereo.projection_right);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let noise = Normal::new(0.0, 0.3).unwrap();
        let mut depth_errors = Vec::new();
        for index in 0..200 {
            let point = Vector3::new(
                -0.3 + 0.003 * f64::from(index),
                -0.2 + 0.002 * f64::from(index),
                0.6 + 0.004 * f64::from(index),
            );
            let left = project(&projections.0, &point);
            let right = project(&projections.1, &point);
            let exact = triangulate(&projections, left, right);
            assert!((exact - point).norm() < 1e-9, "{exact} vs {point}");
            let noisy = |pixel: Point2<f64>, rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
                Point2::new(pixel.x + noise.sample(rng), pixel.y + noise.sample(rng))
            };
            let estimate = triangulate(&projections, noisy(left, &mut rng), noisy(right, &mut rng));
            depth_errors.push(((estimate.z - point.z) / (point.z * point.z)).powi(2));
        }
        // Depth error over Z^2 has standard deviation sqrt(2) sigma / (f B).
        let measured = (depth_errors.iter().sum::<f64>() / depth_errors.len() as f64).sqrt();
        let expected = std::f64::consts::SQRT_2 * 0.3 / (800.0 * 0.12);
        assert!(
            (measured / expected - 1.0).abs() < 0.25,
            "{measured} vs {expected}"
        );
    }

    #[test]
    fn the_synthetic_scene_is_reconstructed_within_millimetres() {
        let mut camera = SyntheticStereoCamera::new(
            StereoRig::default(),
            Illumination::OFFICE,
            PanTilt::FRIDGE_VIEW,
            3,
        )
        .unwrap();
        let pair = camera.render(1).unwrap();
        let truth = camera.ground_truth().unwrap();
        let classifier = ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE);
        let union = truth
            .iter()
            .filter_map(|object| object.left_bbox)
            .reduce(|a, b| a | b)
            .unwrap();
        let roi = expand_within(union, 30, pair.left.cols(), pair.left.rows());
        let result = reconstruct(
            &pair.left,
            &pair.right,
            camera.calibration(),
            roi,
            &SegmentParams::default(),
            &classifier,
        )
        .unwrap();
        assert!(result.unmatched.is_empty(), "{:?}", result.unmatched);
        for object in &truth {
            let found = result
                .objects
                .iter()
                .find(|found| (found.left.object.bbox & object.left_bbox.unwrap()).area() > 0)
                .unwrap_or_else(|| panic!("{} not reconstructed", object.name));
            let error = (found.position_m - object.position_m).abs();
            assert!(error.max() < 0.006, "{}: {error} off", object.name);
            if let Some(height) = found.height_m {
                assert!(
                    (height - object.height_m).abs() < 0.006,
                    "{} height {height}",
                    object.name
                );
            }
            if let Some(width) = found.width_m {
                assert!(
                    (width - object.width_m).abs() < 0.006,
                    "{} width {width}",
                    object.name
                );
            }
            assert!(found.reprojection_error_px < 2.0);
            assert!(found.depth_sigma_m > 0.0 && found.depth_sigma_m < 0.02);
        }
    }
}
