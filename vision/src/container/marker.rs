//! Recognising a container's model image (a planar, textured marker) in a frame with SIFT.
//!
//! The model's keypoints and descriptors are computed once ([`MarkerModel::new`]); a detection
//! then costs one SIFT pass over the frame (or a search region of it), a brute-force match with
//! Lowe's ratio test plus a cross-check, and a RANSAC homography. A homography that RANSAC
//! accepts can still be nonsense (a handful of inliers, a quad folded through infinity, a
//! mirror image), so it is checked before anyone builds a pose on it.

use nalgebra::{Matrix3, Point2, Vector3};
use opencv::calib3d;
use opencv::core::{DMatch, KeyPoint, Mat, NORM_L2, Point2f, Rect, Vector, no_array};
use opencv::features2d::{BFMatcher, SIFT};
use opencv::prelude::*;

use super::refine;
use crate::corners::grey;
use crate::{Cancel, VisionError};

/// A model image with fewer features than this cannot be told apart from clutter reliably.
pub const MIN_MODEL_FEATURES: usize = 40;
/// Fewest RANSAC inliers accepted as a detection.
pub const MIN_INLIERS: usize = 12;
/// Lowe's ratio: the best match must be clearly better than the second best.
const RATIO: f32 = 0.75;
/// RANSAC's inlier distance in frame pixels.
const RANSAC_THRESHOLD_PX: f64 = 4.0;
/// Smallest area (px²) and side (px) of the detected quad: anything smaller is not a marker
/// a pose could be measured from.
const MIN_QUAD_AREA_PX2: f64 = 400.0;
const MIN_QUAD_SIDE_PX: f64 = 8.0;
/// Frames (or search regions) larger than this are searched at half resolution first (or one
/// level coarser than [`MAX_SEARCH_PIXELS`] demands), which is about four times cheaper (SIFT's
/// first octave doubles the image); the finest level within the budget is tried when that
/// finds nothing. Position accuracy comes from the correlation refinement at full resolution
/// either way.
const COARSE_ABOVE_PX: i32 = 640;
/// Most features kept per image: bounds the cost of a highly textured frame.
const MAX_FEATURES: i32 = 4000;
/// Most pixels SIFT is run on in one search. Its first octave doubles the image and keeps six
/// blurred float copies and their differences, about 200 bytes per input pixel: 1.5 MP costs
/// ~300 MB, a whole 14 MP frame ~3 GB. Larger regions are halved until they fit; the
/// correlation refinement restores full-resolution accuracy.
pub const MAX_SEARCH_PIXELS: i64 = 1_500_000;
/// Largest model image accepted (its features are computed at full resolution, once, when the
/// container is created and at every start).
pub const MAX_MODEL_PIXELS: i64 = 2_000_000;

/// How many times a search region is halved before SIFT runs on it: the fewest that bring it
/// to [`MAX_SEARCH_PIXELS`].
fn search_level(region: Rect) -> u32 {
    let mut pixels = i64::from(region.width) * i64::from(region.height);
    let mut level = 0;
    while pixels > MAX_SEARCH_PIXELS {
        pixels /= 4;
        level += 1;
    }
    level
}

/// The model image's features, computed once.
#[derive(Debug)]
pub struct MarkerModel {
    width: u32,
    height: u32,
    /// Grey levels, for the correlation refinement.
    grey: Mat,
    keypoints: Vec<Point2<f64>>,
    descriptors: Mat,
}

/// Why a marker was not accepted in a frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error("only {found} SIFT features where the marker was searched, {needed} needed")]
    TooFewFeatures { found: usize, needed: usize },
    #[error(
        "only {found} distinctive matches (ratio test and cross-check), {needed} needed: the marker is not in view, too small or too blurred"
    )]
    TooFewMatches { found: usize, needed: usize },
    #[error("only {found} of {matches} matches agree on one homography, {needed} needed")]
    TooFewInliers {
        found: usize,
        matches: usize,
        needed: usize,
    },
    #[error("the homography maps the marker to a mirror image: a false detection")]
    Mirrored,
    #[error("the homography is degenerate: {0}")]
    Degenerate(String),
}

/// Point pairs (model pixel, frame pixel).
pub type Correspondences = Vec<(Point2<f64>, Point2<f64>)>;

/// A marker found in a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Model pixels to frame pixels.
    pub homography: Matrix3<f64>,
    /// The model image's corners in the frame: top-left, top-right, bottom-right, bottom-left
    /// (the outer edges of the model's corner pixels).
    pub corners: [Point2<f64>; 4],
    /// The model's centre in the frame.
    pub center: Point2<f64>,
    /// Matches that passed the ratio test and the cross-check.
    pub matches: usize,
    /// The RANSAC inliers as (model pixel, frame pixel).
    pub inliers: Correspondences,
    /// RMS distance of the inliers from the homography's prediction, frame pixels.
    pub homography_rms_px: f64,
    /// Correspondences (model pixel, frame pixel) from the correlation refinement
    /// ([`super::refine`]), which also refitted `homography`; empty when it could not run.
    pub refined: Correspondences,
}

impl MarkerModel {
    /// Computes the model's SIFT features. Refuses a model with fewer than
    /// [`MIN_MODEL_FEATURES`], with the count found.
    pub fn new(image: &Mat) -> Result<Self, VisionError> {
        if image.empty() || image.depth() != opencv::core::CV_8U {
            return Err(VisionError::UnsupportedImage {
                reason: "the model image must be a non-empty 8-bit image".into(),
            });
        }
        let pixels = i64::from(image.cols()) * i64::from(image.rows());
        if pixels > MAX_MODEL_PIXELS {
            return Err(VisionError::UnsupportedImage {
                reason: format!(
                    "the model image is {}x{} ({pixels} pixels); at most {MAX_MODEL_PIXELS} are \
                     accepted: crop it to the marker or scale it down",
                    image.cols(),
                    image.rows()
                ),
            });
        }
        let grey = grey(image)?;
        let (keypoints, descriptors) = features(&grey)?;
        if keypoints.len() < MIN_MODEL_FEATURES {
            return Err(VisionError::TooFewModelFeatures {
                found: keypoints.len(),
                minimum: MIN_MODEL_FEATURES,
            });
        }
        Ok(Self {
            width: image.cols() as u32,
            height: image.rows() as u32,
            grey,
            keypoints,
            descriptors,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn feature_count(&self) -> usize {
        self.keypoints.len()
    }

    /// The model's corners in its own pixel coordinates, in [`Detection::corners`] order.
    pub fn corners(&self) -> [Point2<f64>; 4] {
        let (right, bottom) = (f64::from(self.width) - 0.5, f64::from(self.height) - 0.5);
        [
            Point2::new(-0.5, -0.5),
            Point2::new(right, -0.5),
            Point2::new(right, bottom),
            Point2::new(-0.5, bottom),
        ]
    }

    /// Looks for the marker in `image`, or only inside `region` of it. The outer error is a
    /// failure to compute (a bad image) or `Cancelled`, checked between the feature search,
    /// the matching and the refinement; the inner one says why the marker was not accepted.
    pub fn detect(
        &self,
        image: &Mat,
        region: Option<Rect>,
        cancel: &Cancel,
    ) -> Result<Result<Detection, Rejection>, VisionError> {
        let region = match region {
            Some(region) => {
                crate::segment::check_roi(region, image.cols(), image.rows())?;
                region
            }
            None => Rect::new(0, 0, image.cols(), image.rows()),
        };
        let frame_grey = grey(image)?;
        let finest = search_level(region);
        let coarse = if region.width.max(region.height) > COARSE_ABOVE_PX {
            finest.max(1)
        } else {
            finest
        };
        if coarse > finest {
            let found = self.detect_in(&frame_grey, region, coarse, cancel)?;
            if found.is_ok() {
                return Ok(found);
            }
        }
        self.detect_in(&frame_grey, region, finest, cancel)
    }

    /// One detection attempt, on the region halved `level` times.
    fn detect_in(
        &self,
        frame_grey: &Mat,
        region: Rect,
        level: u32,
        cancel: &Cancel,
    ) -> Result<Result<Detection, Rejection>, VisionError> {
        cancel.check()?;
        let mut view = Mat::roi(frame_grey, region)?.try_clone()?;
        for _ in 0..level {
            let mut halved = Mat::default();
            opencv::imgproc::pyr_down_def(&view, &mut halved)?;
            view = halved;
        }
        let (mut frame_points, frame_descriptors) = features(&view)?;
        // Pixel centres: at level k, pixel i covers full-resolution pixels 2^k i .. 2^k (i+1) - 1.
        let factor = f64::from(1u32 << level);
        for point in &mut frame_points {
            point.x = factor * point.x + (factor - 1.0) / 2.0;
            point.y = factor * point.y + (factor - 1.0) / 2.0;
        }
        for point in &mut frame_points {
            point.x += f64::from(region.x);
            point.y += f64::from(region.y);
        }
        if frame_points.len() < MIN_INLIERS {
            return Ok(Err(Rejection::TooFewFeatures {
                found: frame_points.len(),
                needed: MIN_INLIERS,
            }));
        }
        cancel.check()?;
        let pairs = mutual_ratio_matches(&self.descriptors, &frame_descriptors)?;
        cancel.check()?;
        if pairs.len() < MIN_INLIERS {
            return Ok(Err(Rejection::TooFewMatches {
                found: pairs.len(),
                needed: MIN_INLIERS,
            }));
        }
        let model: Vector<Point2f> = pairs
            .iter()
            .map(|(model, _)| to_f32(self.keypoints[*model]))
            .collect();
        let frame: Vector<Point2f> = pairs
            .iter()
            .map(|(_, frame)| to_f32(frame_points[*frame]))
            .collect();
        let mut mask = Mat::default();
        let homography = calib3d::find_homography(
            &model,
            &frame,
            &mut mask,
            calib3d::RANSAC,
            RANSAC_THRESHOLD_PX,
        )?;
        if homography.empty() {
            return Ok(Err(Rejection::Degenerate(
                "RANSAC found no consistent homography".into(),
            )));
        }
        let homography = from_opencv(&homography)?;
        // OpenCV's overall sign is arbitrary; make the model's centre map with a positive third
        // coordinate, so that "in front" has one meaning in the checks.
        let centre = Point2::new(f64::from(self.width) / 2.0, f64::from(self.height) / 2.0);
        let homography = if (homography * centre.to_homogeneous()).z < 0.0 {
            -homography
        } else {
            homography
        };
        let inliers: Correspondences = mask
            .data_bytes()?
            .iter()
            .zip(&pairs)
            .filter(|(inlier, _)| **inlier != 0)
            .map(|(_, (model, frame))| (self.keypoints[*model], frame_points[*frame]))
            .collect();
        if inliers.len() < MIN_INLIERS {
            return Ok(Err(Rejection::TooFewInliers {
                found: inliers.len(),
                matches: pairs.len(),
                needed: MIN_INLIERS,
            }));
        }
        let corners = match check_homography(&homography, &self.corners()) {
            Ok(corners) => corners,
            Err(rejection) => return Ok(Err(rejection)),
        };
        cancel.check()?;
        let (homography, corners, refined) =
            match refine::refine(&self.blurred_for(&corners)?, frame_grey, &homography)? {
                Some((refined_homography, pairs)) => {
                    match check_homography(&refined_homography, &self.corners()) {
                        Ok(refined_corners) => (refined_homography, refined_corners, pairs),
                        Err(_) => (homography, corners, Vec::new()),
                    }
                }
                None => (homography, corners, Vec::new()),
            };
        let squared: f64 = inliers
            .iter()
            .filter_map(|(model, frame)| {
                apply(&homography, model).map(|mapped| (mapped - frame).norm_squared())
            })
            .sum();
        let center = apply(
            &homography,
            &Point2::new(
                (f64::from(self.width) - 1.0) / 2.0,
                (f64::from(self.height) - 1.0) / 2.0,
            ),
        )
        .unwrap_or(corners[0]);
        Ok(Ok(Detection {
            homography,
            corners,
            center,
            matches: pairs.len(),
            homography_rms_px: (squared / inliers.len() as f64).sqrt(),
            inliers,
            refined,
        }))
    }

    /// The model's grey image blurred to the resolution it has in the frame, so that warping it
    /// down to frame scale does not alias.
    fn blurred_for(&self, corners: &[Point2<f64>; 4]) -> Result<Mat, VisionError> {
        let frame_width = (corners[1] - corners[0])
            .norm()
            .max((corners[2] - corners[3]).norm());
        let scale = f64::from(self.width) / frame_width.max(1.0);
        if scale <= 1.0 {
            return Ok(self.grey.clone());
        }
        let mut blurred = Mat::default();
        opencv::imgproc::gaussian_blur_def(
            &self.grey,
            &mut blurred,
            opencv::core::Size::new(0, 0),
            0.5 * (scale * scale - 1.0).sqrt(),
        )?;
        Ok(blurred)
    }
}

/// SIFT keypoint positions and descriptors of an 8-bit grey image.
fn features(grey: &Mat) -> Result<(Vec<Point2<f64>>, Mat), VisionError> {
    let mut sift = SIFT::create(MAX_FEATURES, 3, 0.04, 10.0, 1.6)?;
    let mut keypoints = Vector::<KeyPoint>::new();
    let mut descriptors = Mat::default();
    sift.detect_and_compute(grey, &no_array(), &mut keypoints, &mut descriptors, false)?;
    let points = keypoints
        .iter()
        .map(|keypoint| {
            let point = keypoint.pt();
            Point2::new(f64::from(point.x), f64::from(point.y))
        })
        .collect();
    Ok((points, descriptors))
}

/// Index pairs (model, frame) where the model feature's best match passes the ratio test and
/// the frame feature's own best match is that model feature (the cross-check).
fn mutual_ratio_matches(model: &Mat, frame: &Mat) -> Result<Vec<(usize, usize)>, VisionError> {
    let matcher = BFMatcher::new(NORM_L2, false)?;
    let mut forward = Vector::<Vector<DMatch>>::new();
    matcher.knn_train_match(model, frame, &mut forward, 2, &no_array(), false)?;
    let mut backward = Vector::<DMatch>::new();
    matcher.train_match(frame, model, &mut backward, &no_array())?;
    let best_model_of_frame: Vec<i32> = {
        let mut best = vec![-1; frame.rows().max(0) as usize];
        for found in &backward {
            if let Some(slot) = best.get_mut(found.query_idx as usize) {
                *slot = found.train_idx;
            }
        }
        best
    };
    let mut pairs = Vec::new();
    for candidates in &forward {
        if candidates.len() < 2 {
            continue;
        }
        let (best, second) = (candidates.get(0)?, candidates.get(1)?);
        if best.distance >= RATIO * second.distance {
            continue;
        }
        if best_model_of_frame.get(best.train_idx as usize) == Some(&best.query_idx) {
            pairs.push((best.query_idx as usize, best.train_idx as usize));
        }
    }
    Ok(pairs)
}

/// Maps the model's corners through `homography` and refuses what no real view of a planar
/// marker produces: a corner at or beyond the horizon, a mirrored quad, or one too small to
/// measure.
pub fn check_homography(
    homography: &Matrix3<f64>,
    model_corners: &[Point2<f64>; 4],
) -> Result<[Point2<f64>; 4], Rejection> {
    let mut corners = [Point2::origin(); 4];
    for (mapped, corner) in corners.iter_mut().zip(model_corners) {
        *mapped = apply(homography, corner).ok_or_else(|| {
            Rejection::Degenerate("a marker corner maps to or beyond the horizon".into())
        })?;
    }
    let area = 0.5
        * (0..4)
            .map(|index| {
                let (a, b) = (corners[index], corners[(index + 1) % 4]);
                a.x * b.y - b.x * a.y
            })
            .sum::<f64>();
    // Image coordinates have y down in both the model and the frame, so a true view keeps the
    // corners' turning direction (a positive area here); a mirror image reverses it. Corners in
    // front of the horizon always make a convex quad, so no other shape check is needed.
    if area < 0.0 {
        return Err(Rejection::Mirrored);
    }
    let shortest = (0..4)
        .map(|index| (corners[(index + 1) % 4] - corners[index]).norm())
        .fold(f64::INFINITY, f64::min);
    if area < MIN_QUAD_AREA_PX2 || shortest < MIN_QUAD_SIDE_PX {
        return Err(Rejection::Degenerate(format!(
            "the marker would be {area:.0} px² with a {shortest:.1} px side: too small to measure"
        )));
    }
    Ok(corners)
}

/// Applies a homography; `None` when the point maps to or beyond the horizon.
pub fn apply(homography: &Matrix3<f64>, point: &Point2<f64>) -> Option<Point2<f64>> {
    let mapped = homography * Vector3::new(point.x, point.y, 1.0);
    (mapped.z > f64::EPSILON).then(|| Point2::new(mapped.x / mapped.z, mapped.y / mapped.z))
}

fn from_opencv(matrix: &Mat) -> Result<Matrix3<f64>, VisionError> {
    let mut values = [0.0; 9];
    for (index, value) in values.iter_mut().enumerate() {
        *value = *matrix.at_2d::<f64>(index as i32 / 3, index as i32 % 3)?;
    }
    Ok(Matrix3::from_row_slice(&values))
}

fn to_f32(point: Point2<f64>) -> Point2f {
    Point2f::new(point.x as f32, point.y as f32)
}
