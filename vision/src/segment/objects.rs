//! From a hue interval to objects: the interval's mask, its connected components, and each
//! component's size, place and shape (log-scaled Hu moments).

use nalgebra::Point2;
use opencv::core::{self, CV_32S, Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use super::{HuePlane, interval_contains};
use crate::VisionError;

/// Components smaller than this are noise: a few hundred pixels is the smallest object (a
/// meal-tray handle at 1 m covers about 4000 at 1024x768).
pub const DEFAULT_MIN_OBJECT_AREA_PX: u32 = 150;

/// One connected region of an interval's mask.
#[derive(Debug, Clone)]
pub struct SegmentedObject {
    /// The hue interval [start, start + width].
    pub start: u8,
    pub width: u8,
    pub area_px: u32,
    /// In image coordinates.
    pub bbox: Rect,
    /// Centre of mass in image coordinates (pixel centres on whole numbers).
    pub centroid: Point2<f64>,
    /// Hu's seven invariants, log-scaled as -sign(h) log10 |h| so that they are of similar size
    /// and can be compared with a Euclidean distance.
    pub hu_moments: [f64; 7],
    /// Pixels inside the outline, holes (noise, highlights) filled.
    pub silhouette_area_px: u32,
    /// The object's silhouette: 255 inside its outer contour (holes filled), 0 elsewhere; the
    /// size of `bbox`. Shape features use it, since holes are noise, not shape.
    pub mask: Mat,
}

/// 255 where the plane's pixel is chromatic and its hue lies in [start, start + width].
pub fn interval_mask(plane: &HuePlane, start: u8, width: u8) -> Result<Mat, VisionError> {
    let table: Vec<u8> = (0..=255u16)
        .map(|hue| {
            if hue < 180 && interval_contains(start, width, hue as u8) {
                255
            } else {
                0
            }
        })
        .collect();
    let mut in_interval = Mat::default();
    core::lut(&plane.hue, &Mat::from_slice(&table)?, &mut in_interval)?;
    let mut mask = Mat::default();
    core::bitwise_and(&in_interval, &plane.chromatic, &mut mask, &core::no_array())?;
    Ok(mask)
}

/// The 8-connected components of the interval's mask with at least `min_area_px` pixels,
/// largest first.
pub fn objects_in_interval(
    plane: &HuePlane,
    start: u8,
    width: u8,
    min_area_px: u32,
) -> Result<Vec<SegmentedObject>, VisionError> {
    let mask = interval_mask(plane, start, width)?;
    let mut objects = objects_in_mask(&mask, min_area_px)?;
    for object in &mut objects {
        object.start = start;
        object.width = width;
        object.bbox.x += plane.roi.x;
        object.bbox.y += plane.roi.y;
        object.centroid.x += f64::from(plane.roi.x);
        object.centroid.y += f64::from(plane.roi.y);
    }
    Ok(objects)
}

/// The 8-connected components of any 8-bit mask (non-zero is foreground) with at least
/// `min_area_px` pixels, largest first, in the mask's coordinates; the interval is left at
/// [0, 0]. For shapes that come from elsewhere than a hue interval (a threshold, a drawing).
pub fn objects_in_mask(mask: &Mat, min_area_px: u32) -> Result<Vec<SegmentedObject>, VisionError> {
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let count = imgproc::connected_components_with_stats(
        &mask,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        CV_32S,
    )?;
    let mut objects = Vec::new();
    for label in 1..count {
        let area = *stats.at_2d::<i32>(label, imgproc::CC_STAT_AREA)?;
        if area < min_area_px as i32 {
            continue;
        }
        let local = Rect::new(
            *stats.at_2d::<i32>(label, imgproc::CC_STAT_LEFT)?,
            *stats.at_2d::<i32>(label, imgproc::CC_STAT_TOP)?,
            *stats.at_2d::<i32>(label, imgproc::CC_STAT_WIDTH)?,
            *stats.at_2d::<i32>(label, imgproc::CC_STAT_HEIGHT)?,
        );
        let mut component = Mat::default();
        core::compare(
            &Mat::roi(&labels, local)?,
            &Scalar::all(f64::from(label)),
            &mut component,
            core::CMP_EQ,
        )?;
        let silhouette = fill_holes(&component)?;
        let moments = imgproc::moments(&silhouette, true)?;
        let mut hu = [0.0; 7];
        imgproc::hu_moments(moments, &mut hu)?;
        objects.push(SegmentedObject {
            start: 0,
            width: 0,
            area_px: area as u32,
            bbox: local,
            centroid: Point2::new(
                *centroids.at_2d::<f64>(label, 0)?,
                *centroids.at_2d::<f64>(label, 1)?,
            ),
            hu_moments: hu.map(log_scale),
            silhouette_area_px: core::count_non_zero(&silhouette)? as u32,
            mask: silhouette,
        });
    }
    objects.sort_by_key(|object| std::cmp::Reverse(object.area_px));
    Ok(objects)
}

/// The component with its holes filled: everything inside its outer contours.
fn fill_holes(component: &Mat) -> Result<Mat, VisionError> {
    let mut contours = opencv::core::Vector::<opencv::core::Vector<opencv::core::Point>>::new();
    imgproc::find_contours(
        component,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_NONE,
        opencv::core::Point::new(0, 0),
    )?;
    let mut filled =
        Mat::zeros(component.rows(), component.cols(), opencv::core::CV_8U)?.to_mat()?;
    imgproc::draw_contours(
        &mut filled,
        &contours,
        -1,
        Scalar::all(255.0),
        imgproc::FILLED,
        imgproc::LINE_8,
        &core::no_array(),
        i32::MAX,
        opencv::core::Point::new(0, 0),
    )?;
    Ok(filled)
}

/// -sign(h) log10 |h|, with 0 for h = 0 (a degenerate shape).
fn log_scale(value: f64) -> f64 {
    if value == 0.0 {
        0.0
    } else {
        -value.signum() * value.abs().log10()
    }
}
