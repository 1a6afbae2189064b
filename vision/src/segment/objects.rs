//! From a hue interval to objects: the interval's mask, its connected components, and each
//! component's size, place and shape (log-scaled Hu moments).

use nalgebra::Point2;
use opencv::core::{self, Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use super::runs::{Component, components, mask_components};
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
    let table: Vec<u8> = interval_table(start, width)
        .iter()
        .map(|&inside| if inside { 255 } else { 0 })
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
    interval_components(plane, start, width, min_area_px)?
        .iter()
        .map(|component| interval_object(plane, component, start, width))
        .collect()
}

/// The components of the interval's mask (in the ROI's coordinates), without their shapes:
/// what a caller needs to choose among them before paying for [`interval_object`].
pub fn interval_components(
    plane: &HuePlane,
    start: u8,
    width: u8,
    min_area_px: u32,
) -> Result<Vec<Component>, VisionError> {
    let table = interval_table(start, width).map(|inside| if inside { 0xFF } else { 0u8 });
    let (hue, chromatic) = (&plane.hue, &plane.chromatic);
    // The chromatic mask is 0 or 255, so one AND says both.
    components(hue.rows(), hue.cols(), min_area_px, |row, bytes| {
        let (hues, chromas) = (hue.at_row::<u8>(row)?, chromatic.at_row::<u8>(row)?);
        for ((byte, hue), chroma) in bytes.iter_mut().zip(hues).zip(chromas) {
            *byte = table[usize::from(*hue)] & *chroma;
        }
        Ok(())
    })
}

/// One of [`interval_components`] as an object in image coordinates, with its shape.
pub fn interval_object(
    plane: &HuePlane,
    component: &Component,
    start: u8,
    width: u8,
) -> Result<SegmentedObject, VisionError> {
    let mut object = object_of(component)?;
    object.start = start;
    object.width = width;
    object.bbox.x += plane.roi.x;
    object.bbox.y += plane.roi.y;
    object.centroid.x += f64::from(plane.roi.x);
    object.centroid.y += f64::from(plane.roi.y);
    Ok(object)
}

/// The 8-connected components of any 8-bit mask (non-zero is foreground) with at least
/// `min_area_px` pixels, largest first, in the mask's coordinates; the interval is left at
/// [0, 0]. For shapes that come from elsewhere than a hue interval (a threshold, a drawing).
pub fn objects_in_mask(mask: &Mat, min_area_px: u32) -> Result<Vec<SegmentedObject>, VisionError> {
    mask_components(mask, min_area_px)?
        .iter()
        .map(object_of)
        .collect()
}

/// Whether each hue (0..255; OpenCV's hues end at 179) lies in [start, start + width].
fn interval_table(start: u8, width: u8) -> [bool; 256] {
    let mut table = [false; 256];
    for (hue, inside) in table.iter_mut().enumerate().take(180) {
        *inside = interval_contains(start, width, hue as u8);
    }
    table
}

/// A component's shape: its silhouette (holes filled), the silhouette's Hu moments and area.
fn object_of(component: &Component) -> Result<SegmentedObject, VisionError> {
    let silhouette = fill_holes(&component.mask()?)?;
    let moments = imgproc::moments(&silhouette, true)?;
    let mut hu = [0.0; 7];
    imgproc::hu_moments(moments, &mut hu)?;
    Ok(SegmentedObject {
        start: 0,
        width: 0,
        area_px: component.area_px,
        bbox: component.bbox,
        centroid: Point2::new(component.centroid.0, component.centroid.1),
        hu_moments: hu.map(log_scale),
        silhouette_area_px: core::count_non_zero(&silhouette)? as u32,
        mask: silhouette,
    })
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
