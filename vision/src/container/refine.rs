//! Subpixel refinement of a marker's homography by local correlation.
//!
//! SIFT positions come from blob detection across scales and wander by a few tenths of a pixel,
//! which is fine for finding the marker but, over a marker 200 px across, leaves its tilt
//! uncertain by up to a degree: a container's box reaching a metre in front of its marker then
//! projects tens of pixels off. So after RANSAC, patches of the model on a grid are warped into
//! the frame with the current homography and matched there by normalised correlation (which
//! ignores the light's gain and offset); the correlation peaks, fitted to subpixel, give
//! correspondences a few hundredths of a pixel apart, and the homography is refitted to them.

use nalgebra::{Matrix3, Point2};
use opencv::core::{BORDER_CONSTANT, Mat, Point2f, Rect, Scalar, Size, Vector, no_array};
use opencv::imgproc;
use opencv::prelude::*;

use super::marker::{Correspondences, apply};
use crate::VisionError;
use crate::inspect::locate::MatchMethod;
use crate::inspect::peak::peak;

/// Grid of patch centres over the model's interior.
const GRID_COLUMNS: usize = 12;
const GRID_ROWS: usize = 9;
/// Patch side in frame pixels, and how far (frame pixels) a patch may move.
const PATCH_PX: i32 = 25;
const SEARCH_PX: i32 = 3;
/// Patches flatter than this (grey-level standard deviation) say nothing about position.
const MIN_TEXTURE: f64 = 8.0;
/// Correlation a patch must reach to count.
const MIN_CORRELATION: f32 = 0.8;
/// Fewest agreeing patches for a refit.
const MIN_PATCHES: usize = 8;
const ROUNDS: usize = 3;

/// Grid correspondences (model pixel, frame pixel) after refinement, and the refitted
/// homography; `None` when too few patches correlate well (the RANSAC result then stands).
pub(crate) fn refine(
    model_grey: &Mat,
    frame_grey: &Mat,
    homography: &Matrix3<f64>,
) -> Result<Option<(Matrix3<f64>, Correspondences)>, VisionError> {
    let (width, height) = (f64::from(model_grey.cols()), f64::from(model_grey.rows()));
    let grid: Vec<Point2<f64>> = (0..GRID_ROWS)
        .flat_map(|row| {
            (0..GRID_COLUMNS).map(move |column| {
                Point2::new(
                    width * (0.1 + 0.8 * column as f64 / (GRID_COLUMNS - 1) as f64),
                    height * (0.1 + 0.8 * row as f64 / (GRID_ROWS - 1) as f64),
                )
            })
        })
        .collect();
    let mut current = *homography;
    let mut pairs = Vec::new();
    for _ in 0..ROUNDS {
        pairs.clear();
        for model_point in &grid {
            if let Some(frame_point) = locate(model_grey, frame_grey, &current, model_point)? {
                pairs.push((*model_point, frame_point));
            }
        }
        if pairs.len() < MIN_PATCHES {
            return Ok(None);
        }
        let source: Vector<Point2f> = pairs.iter().map(|(model, _)| to_f32(model)).collect();
        let target: Vector<Point2f> = pairs.iter().map(|(_, frame)| to_f32(frame)).collect();
        let fitted = opencv::calib3d::find_homography(&source, &target, &mut no_array(), 0, 3.0)?;
        if fitted.empty() {
            return Ok(None);
        }
        let mut values = [0.0; 9];
        for (index, value) in values.iter_mut().enumerate() {
            *value = *fitted.at_2d::<f64>(index as i32 / 3, index as i32 % 3)?;
        }
        current = Matrix3::from_row_slice(&values) / values[8];
    }
    Ok(Some((current, pairs)))
}

/// Where the model patch around `model_point` lies in the frame: the patch is rendered in the
/// frame's geometry around the homography's prediction and correlated within ±SEARCH_PX.
fn locate(
    model_grey: &Mat,
    frame_grey: &Mat,
    homography: &Matrix3<f64>,
    model_point: &Point2<f64>,
) -> Result<Option<Point2<f64>>, VisionError> {
    let Some(predicted) = apply(homography, model_point) else {
        return Ok(None);
    };
    let half = PATCH_PX / 2;
    let (px, py) = (predicted.x.round() as i32, predicted.y.round() as i32);
    let window = Rect::new(
        px - half - SEARCH_PX,
        py - half - SEARCH_PX,
        PATCH_PX + 2 * SEARCH_PX,
        PATCH_PX + 2 * SEARCH_PX,
    );
    if window.x < 0
        || window.y < 0
        || window.x + window.width > frame_grey.cols()
        || window.y + window.height > frame_grey.rows()
    {
        return Ok(None);
    }
    // Frame pixel (x, y) of the patch is frame (px - half + x, py - half + y): map the patch's
    // pixels back into the model through the inverse homography.
    let Some(inverse) = homography.try_inverse() else {
        return Ok(None);
    };
    let shift = Matrix3::new(
        1.0,
        0.0,
        f64::from(px - half),
        0.0,
        1.0,
        f64::from(py - half),
        0.0,
        0.0,
        1.0,
    );
    let patch_to_model = inverse * shift;
    let mut patch = Mat::default();
    imgproc::warp_perspective(
        model_grey,
        &mut patch,
        &crate::stereo::camera_model::to_opencv(&patch_to_model)?,
        Size::new(PATCH_PX, PATCH_PX),
        imgproc::INTER_LINEAR | imgproc::WARP_INVERSE_MAP,
        BORDER_CONSTANT,
        Scalar::default(),
    )?;
    let (mut mean, mut deviation) = (Mat::default(), Mat::default());
    opencv::core::mean_std_dev(&patch, &mut mean, &mut deviation, &no_array())?;
    if *deviation.at::<f64>(0)? < MIN_TEXTURE {
        return Ok(None);
    }
    let view = Mat::roi(frame_grey, window)?;
    let (at, best, scores) = peak(&view, &patch, MatchMethod::CcoeffNormed)?;
    if best < MIN_CORRELATION
        || at.x == 0
        || at.y == 0
        || at.x == scores.cols() - 1
        || at.y == scores.rows() - 1
    {
        return Ok(None);
    }
    let score =
        |x: i32, y: i32| -> Result<f64, VisionError> { Ok(f64::from(*scores.at_2d::<f32>(y, x)?)) };
    // A parabola through the peak and its neighbours, per axis.
    let vertex = crate::subpixel::parabola_vertex;
    let best = f64::from(best);
    let dx = vertex(score(at.x - 1, at.y)?, best, score(at.x + 1, at.y)?);
    let dy = vertex(score(at.x, at.y - 1)?, best, score(at.x, at.y + 1)?);
    // Score (SEARCH_PX, SEARCH_PX) means the patch sits exactly where predicted.
    let offset_x = f64::from(at.x - SEARCH_PX) + dx;
    let offset_y = f64::from(at.y - SEARCH_PX) + dy;
    // The patch's frame pixel `half` is frame (px, py); the model point maps to `predicted`.
    Ok(Some(Point2::new(
        predicted.x + offset_x,
        predicted.y + offset_y,
    )))
}

fn to_f32(point: &Point2<f64>) -> Point2f {
    Point2f::new(point.x as f32, point.y as f32)
}
