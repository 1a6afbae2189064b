//! Silhouette edges located to a fraction of a pixel from the boundary pixels' colours: the
//! share of each boundary pixel the object covers, in linear light.

use std::sync::LazyLock;

use nalgebra::Vector3;
use opencv::core::{Mat, Point, Rect};
use opencv::prelude::*;

use crate::VisionError;
use crate::segment::{SegmentedObject, row_spans};

/// Pixels on each side of a mask's edge whose coverage is measured.
pub(super) const EDGE_HALF_WINDOW: i32 = 2;

/// How far from the mask's edge the colour step is looked for, pixels.
pub(super) const EDGE_SEARCH: i32 = 2;

/// The most a background sample may differ from the background's mean, as a share of the
/// object's contrast against it.
pub(super) const MAX_BACKGROUND_SPREAD: f64 = 0.5;

/// The most the background's nearer and farther samples may differ on average, as a share of
/// the contrast.
pub(super) const MAX_BACKGROUND_TREND: f64 = 0.1;

/// Background is sampled this far out from the mask's edge (inclusive range, pixels).
pub(super) const BACKGROUND_FROM: i32 = 3;

pub(super) const BACKGROUND_TO: i32 = 6;

/// Below this colour contrast (relative to the brighter side, in linear light) an edge cannot
/// be located.
pub(super) const MIN_CONTRAST: f64 = 0.1;

/// The encoding assumed of a camera's 8-bit values: gamma 2.2, as sRGB-like cameras (and the
/// simulated one) deliver.
pub(super) const CAMERA_GAMMA: f64 = 2.2;

/// Linear light of each 8-bit value under [`CAMERA_GAMMA`].
pub(super) static LINEAR: LazyLock<[f64; 256]> =
    LazyLock::new(|| std::array::from_fn(|value| (value as f64 / 255.0).powf(CAMERA_GAMMA)));

/// One row of a silhouette with its edges located to a fraction of a pixel: the left and right
/// boundaries in image coordinates (pixel centres on whole numbers), where measurable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RowEdges {
    pub y: f64,
    pub left: Option<f64>,
    pub right: Option<f64>,
}

/// The subpixel edges of a silhouette in `image` (8-bit BGR, [`CAMERA_GAMMA`]), row by row:
/// `mask` (8-bit, non-zero inside) has its top-left pixel at `origin` of the image. A boundary
/// pixel's colour is a mix of the object's and the background's in linear light; the share of
/// the object's, summed over a few pixels across the edge, is how far the object reaches into
/// them.
pub(crate) fn row_edges(
    image: &Mat,
    mask: &Mat,
    origin: Point,
) -> Result<Vec<RowEdges>, VisionError> {
    let (columns, rows) = (image.cols(), image.rows());
    let data = image.data_bytes()?;
    let table = &*LINEAR;
    let pixel = |x: i32, y: i32| -> Vector3<f64> {
        let index = ((y * columns + x) * 3) as usize;
        Vector3::new(
            table[usize::from(data[index])],
            table[usize::from(data[index + 1])],
            table[usize::from(data[index + 2])],
        )
    };
    let spans: Vec<Option<(i32, i32)>> = row_spans(mask)?
        .into_iter()
        .map(|span| span.map(|span| (origin.x + span.first as i32, origin.x + span.last as i32)))
        .collect();
    let bbox = Rect::new(origin.x, origin.y, mask.cols(), mask.rows());
    // The object's own colour: the inside of its rows, clear of the edges.
    let (mut sum, mut count) = (Vector3::zeros(), 0.0);
    for (row, span) in spans.iter().enumerate() {
        let Some((first, last)) = span else { continue };
        let y = bbox.y + row as i32;
        for x in first + BACKGROUND_FROM..=last - BACKGROUND_FROM {
            sum += pixel(x, y);
            count += 1.0;
        }
    }
    if count < 1.0 {
        return Ok(Vec::new());
    }
    let colour = sum / count;
    let inside = |x: i32| (0..columns).contains(&x);
    // How far into the edge's pixels the object reaches, from its mask's outermost pixel
    // `edge` in the direction `outward` (-1: left, 1: right); `None` where it cannot be told.
    let coverage = |y: i32, mask_edge: i32, outward: i32| -> Option<(i32, f64)> {
        // The mask may end a pixel or two off the colour step (its interval takes in a
        // shadow, or misses a mixed pixel): the step is where the colour changes most, two
        // pixels on either side averaged against noise.
        let step_at = |x: i32| -> Option<f64> {
            let (a, b, c, d) = (x - outward, x, x + outward, x + 2 * outward);
            if ![a, b, c, d].into_iter().all(inside) {
                return None;
            }
            Some(((pixel(a, y) + pixel(b, y)) - (pixel(c, y) + pixel(d, y))).norm())
        };
        let edge = (-EDGE_SEARCH..=EDGE_SEARCH)
            .filter_map(|shift| {
                let x = mask_edge + shift;
                step_at(x).map(|strength| (x, strength))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))?
            .0;
        let samples: Vec<Vector3<f64>> = (BACKGROUND_FROM..=BACKGROUND_TO)
            .map(|step| edge + outward * step)
            .filter(|x| inside(*x))
            .map(|x| pixel(x, y))
            .collect();
        if samples.len() < 2 {
            return None;
        }
        let background = samples.iter().sum::<Vector3<f64>>() / samples.len() as f64;
        let contrast = colour - background;
        if contrast.norm() < MIN_CONTRAST * colour.norm().max(background.norm()) {
            return None;
        }
        // A background that changes within its samples (a wall's corner, a neighbour) would
        // bias the coverage: such rows are left out.
        let spread = samples
            .iter()
            .map(|sample| (sample - background).dot(&contrast).abs() / contrast.norm_squared())
            .fold(0.0, f64::max);
        // A slope across the samples (a wall's edge a few pixels off) is worse: the pixels next
        // to the edge differ from the mean by about the slope, and every one of them counts
        // in the coverage.
        let half = samples.len() / 2;
        let trend = ((samples[..half].iter().sum::<Vector3<f64>>() / half as f64
            - samples[half..].iter().sum::<Vector3<f64>>() / (samples.len() - half) as f64)
            .dot(&contrast)
            / contrast.norm_squared())
        .abs();
        if spread > MAX_BACKGROUND_SPREAD || trend > MAX_BACKGROUND_TREND {
            return None;
        }
        let mut covered = 0.0;
        for step in -EDGE_HALF_WINDOW..=EDGE_HALF_WINDOW {
            let x = (edge + step).clamp(0, columns - 1);
            covered += (pixel(x, y) - background).dot(&contrast) / contrast.norm_squared();
        }
        Some((edge, covered))
    };
    let window = f64::from(EDGE_HALF_WINDOW) + 0.5;
    Ok(spans
        .iter()
        .enumerate()
        .filter_map(|(row, span)| {
            let (first, last) = (*span)?;
            let y = bbox.y + row as i32;
            if last - first < 2 * EDGE_HALF_WINDOW + 2 || !(0..rows).contains(&y) {
                return None;
            }
            Some(RowEdges {
                y: f64::from(y),
                left: coverage(y, first, -1)
                    .map(|(edge, covered)| f64::from(edge) + window - covered),
                right: coverage(y, last, 1)
                    .map(|(edge, covered)| f64::from(edge) - window + covered),
            })
        })
        .collect())
}

/// [`row_edges`] of the columns: the top (`left`) and bottom (`right`) edges of each column,
/// `y` holding the column's x. Only the object's neighbourhood is transposed, not the frame.
pub(super) fn column_edges(
    image: &Mat,
    object: &SegmentedObject,
) -> Result<Vec<RowEdges>, VisionError> {
    let reach = BACKGROUND_TO + EDGE_SEARCH + EDGE_HALF_WINDOW;
    let bbox = object.bbox;
    let near = Rect::new(
        bbox.x - reach,
        bbox.y - reach,
        bbox.width + 2 * reach,
        bbox.height + 2 * reach,
    ) & Rect::new(0, 0, image.cols(), image.rows());
    let mut image_t = Mat::default();
    opencv::core::transpose(&Mat::roi(image, near)?, &mut image_t)?;
    let mut mask_t = Mat::default();
    opencv::core::transpose(&object.mask, &mut mask_t)?;
    let origin = Point::new(bbox.y - near.y, bbox.x - near.x);
    Ok(row_edges(&image_t, &mask_t, origin)?
        .into_iter()
        .map(|column| RowEdges {
            y: column.y + f64::from(near.x),
            left: column.left.map(|top| top + f64::from(near.y)),
            right: column.right.map(|bottom| bottom + f64::from(near.y)),
        })
        .collect())
}
