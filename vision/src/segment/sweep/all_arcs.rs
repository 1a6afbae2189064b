//! The sweep for any width: every covering arc of each eligible pixel's 3x3 neighbourhood,
//! enumerated directly (the shortest-arc shortcut holds only below 90).

use opencv::core::{BORDER_CONSTANT, Mat, Point, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::{HUE_STEPS, HuePlane};
use crate::VisionError;

/// 3x3 erosion with everything outside the image counting as 0.
fn erode_with_empty_border(mask: &Mat) -> Result<Mat, VisionError> {
    let kernel =
        imgproc::get_structuring_element(imgproc::MORPH_RECT, Size::new(3, 3), Point::new(-1, -1))?;
    let mut eroded = Mat::default();
    imgproc::erode(
        mask,
        &mut eroded,
        &kernel,
        Point::new(-1, -1),
        1,
        BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(eroded)
}

/// Any width: every covering arc of each eligible pixel's neighbourhood.
pub(super) fn count_all_arcs(
    plane: &HuePlane,
    max_width: u8,
    arcs: &mut [[u32; HUE_STEPS]],
) -> Result<(), VisionError> {
    let (rows, columns) = (plane.hue.rows() as usize, plane.hue.cols() as usize);
    let hue = plane.hue.data_bytes()?;
    // A pixel can be interior only if it and its 8 neighbours are chromatic and in the ROI.
    let eligible = erode_with_empty_border(&plane.chromatic)?;
    let eligible = eligible.data_bytes()?;
    let mut hues = [0u8; 9];
    for row in 1..rows.saturating_sub(1) {
        for column in 1..columns.saturating_sub(1) {
            if eligible[row * columns + column] == 0 {
                continue;
            }
            let mut count = 0;
            for neighbour_row in row - 1..=row + 1 {
                for neighbour_column in column - 1..=column + 1 {
                    hues[count] = hue[neighbour_row * columns + neighbour_column];
                    count += 1;
                }
            }
            hues.sort_unstable();
            let mut distinct = hues.to_vec();
            distinct.dedup();
            for (index, start) in distinct.iter().enumerate() {
                // The arc starting at `start` runs forward to the hue before it, circularly.
                let end = distinct[(index + distinct.len() - 1) % distinct.len()];
                let length =
                    (i32::from(end) - i32::from(*start)).rem_euclid(HUE_STEPS as i32) as usize;
                if length <= usize::from(max_width) {
                    arcs[length][usize::from(*start)] += 1;
                }
            }
        }
    }
    Ok(())
}
