//! Reference implementations of the sweep, straight from the definition: the pure one that
//! property tests compare against, and the obvious OpenCV loop (180 masks, each thresholded,
//! eroded and counted) that the benchmark measures the fast sweep against.

use opencv::core::{self, BORDER_CONSTANT, Mat, Point, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::{HUE_STEPS, HuePlane, interval_contains};
use crate::VisionError;

/// (segmented, interior) for every increment at `width`, pixel by pixel from the definition.
pub fn sweep_by_definition(plane: &HuePlane, width: u8) -> Result<Vec<(u32, u32)>, VisionError> {
    let (rows, columns) = (plane.hue.rows() as i64, plane.hue.cols() as i64);
    let hue = plane.hue.data_bytes()?;
    let chromatic = plane.chromatic.data_bytes()?;
    let segmented_at = |increment: u8, row: i64, column: i64| {
        if row < 0 || column < 0 || row >= rows || column >= columns {
            return false;
        }
        let index = (row * columns + column) as usize;
        chromatic[index] != 0 && interval_contains(increment, width, hue[index])
    };
    Ok((0..HUE_STEPS as u8)
        .map(|increment| {
            let (mut segmented, mut interior) = (0, 0);
            for row in 0..rows {
                for column in 0..columns {
                    if !segmented_at(increment, row, column) {
                        continue;
                    }
                    segmented += 1;
                    let all_neighbours = (-1..=1).all(|dy| {
                        (-1..=1).all(|dx| segmented_at(increment, row + dy, column + dx))
                    });
                    if all_neighbours {
                        interior += 1;
                    }
                }
            }
            (segmented, interior)
        })
        .collect())
}

/// The obvious OpenCV way: for each increment, threshold the hue (two ranges when the interval
/// wraps), AND the chromatic mask, erode with a 3x3 box (outside the ROI counts as background),
/// and count both masks.
pub fn sweep_opencv_loop(plane: &HuePlane, width: u8) -> Result<Vec<(u32, u32)>, VisionError> {
    let kernel =
        imgproc::get_structuring_element(imgproc::MORPH_RECT, Size::new(3, 3), Point::new(-1, -1))?;
    let mut counts = Vec::with_capacity(HUE_STEPS);
    let (mut low, mut high, mut in_interval, mut segmented, mut interior) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    for increment in 0..HUE_STEPS as u16 {
        let end = increment + u16::from(width);
        core::in_range(
            &plane.hue,
            &Scalar::all(f64::from(increment)),
            &Scalar::all(f64::from(end.min(179))),
            &mut low,
        )?;
        if end >= HUE_STEPS as u16 {
            core::in_range(
                &plane.hue,
                &Scalar::all(0.0),
                &Scalar::all(f64::from(end - HUE_STEPS as u16)),
                &mut high,
            )?;
            core::bitwise_or(&low, &high, &mut in_interval, &core::no_array())?;
        } else {
            std::mem::swap(&mut in_interval, &mut low);
        }
        core::bitwise_and(
            &in_interval,
            &plane.chromatic,
            &mut segmented,
            &core::no_array(),
        )?;
        imgproc::erode(
            &segmented,
            &mut interior,
            &kernel,
            Point::new(-1, -1),
            1,
            BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
        counts.push((
            core::count_non_zero(&segmented)? as u32,
            core::count_non_zero(&interior)? as u32,
        ));
    }
    Ok(counts)
}
