//! Feature points of segmented objects, from the shape of their mask: where a gripper goes
//! and what stereo reconstruction triangulates.
//!
//! A bottle seen from slightly above shows the far half of its top opening and the near half
//! of its base as elliptic ends of the silhouette. The top-neck point is the centre of the
//! top, so it sits half an ellipse below the silhouette's top: the ellipse's height follows
//! from the area the rounded end is missing against a square end (for a half ellipse of
//! semi-axes a and b that is (2 - pi/2) a b), which needs no calibration.

use nalgebra::Point2;
use opencv::prelude::*;

use super::SegmentedObject;
use crate::VisionError;
use crate::sim::ObjectClass;

/// A named point of an object in image coordinates (subpixel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeaturePoint {
    pub name: &'static str,
    pub position: Point2<f64>,
}

/// Area a half ellipse lacks against its bounding half rectangle, per a*b.
const HALF_ELLIPSE_DEFICIT: f64 = 2.0 - std::f64::consts::FRAC_PI_2;

/// Extent of the mask in one row.
#[derive(Debug, Clone, Copy)]
struct RowSpan {
    first: usize,
    last: usize,
}

impl RowSpan {
    fn width(self) -> f64 {
        (self.last - self.first + 1) as f64
    }
    fn middle(self) -> f64 {
        (self.first + self.last) as f64 / 2.0
    }
}

fn row_spans(mask: &Mat) -> Result<Vec<Option<RowSpan>>, VisionError> {
    let columns = mask.cols() as usize;
    let data = mask.data_bytes()?;
    Ok(data
        .chunks_exact(columns.max(1))
        .map(|row| {
            let first = row.iter().position(|value| *value != 0)?;
            let last = row.iter().rposition(|value| *value != 0)?;
            Some(RowSpan { first, last })
        })
        .collect())
}

/// The feature points of `object` as an instance of `class`: a bottle's `top_neck` and
/// `bottom`, a handle's `middle`, `left_end` and `right_end`, anything else's `centroid`.
pub fn feature_points(
    object: &SegmentedObject,
    class: ObjectClass,
) -> Result<Vec<FeaturePoint>, VisionError> {
    let origin = Point2::new(f64::from(object.bbox.x), f64::from(object.bbox.y));
    let spans = row_spans(&object.mask)?;
    let points = match class {
        ObjectClass::Bottle | ObjectClass::Glass => bottle_points(&spans),
        ObjectClass::Handle => handle_points(&object.mask)?,
    };
    let points = points.unwrap_or_else(|| {
        vec![FeaturePoint {
            name: "centroid",
            position: object.centroid - origin.coords,
        }]
    });
    Ok(points
        .into_iter()
        .map(|point| FeaturePoint {
            name: point.name,
            position: point.position + origin.coords,
        })
        .collect())
}

/// Centre of an elliptic end of a vertical silhouette: `rows` runs from the end inwards.
/// Returns (x, distance of the ellipse centre from the silhouette's end edge).
fn elliptic_end(rows: &[RowSpan]) -> Option<(f64, f64)> {
    if rows.len() < 4 {
        return None;
    }
    // The full width of this end: the median over the rows beyond the rounded part.
    let look = rows.len().min(24);
    let mut widths: Vec<f64> = rows[look / 3..look]
        .iter()
        .map(|span| span.width())
        .collect();
    widths.sort_by(f64::total_cmp);
    let full = widths[widths.len() / 2];
    let semi_major = full / 2.0;
    // An ellipse seen from any elevation is no deeper than it is wide; a row within a pixel of
    // the full width ends the rounded part (noise nibbles single pixels off the edges).
    let deepest = (semi_major.ceil() as usize + 1).min(look);
    let mut deficit = 0.0;
    for span in &rows[..deepest] {
        let missing = full - span.width();
        if missing <= 1.0 {
            break;
        }
        deficit += missing;
    }
    let semi_minor = deficit / (HALF_ELLIPSE_DEFICIT * semi_major);
    let below = (semi_minor.ceil() as usize + 1).min(rows.len() - 1);
    let x = rows[below..(below + 4).min(rows.len())]
        .iter()
        .map(|span| span.middle())
        .sum::<f64>()
        / (below + 4).min(rows.len()).saturating_sub(below).max(1) as f64;
    Some((x, semi_minor))
}

fn bottle_points(spans: &[Option<RowSpan>]) -> Option<Vec<FeaturePoint>> {
    let top = spans.iter().position(Option::is_some)?;
    let bottom = spans.iter().rposition(Option::is_some)?;
    let rows: Vec<RowSpan> = spans[top..=bottom].iter().flatten().copied().collect();
    let (top_x, top_depth) = elliptic_end(&rows)?;
    let reversed: Vec<RowSpan> = rows.iter().rev().copied().collect();
    let (bottom_x, bottom_depth) = elliptic_end(&reversed)?;
    // Pixel centres are whole numbers: the top edge of row `top` is at top - 0.5.
    Some(vec![
        FeaturePoint {
            name: "top_neck",
            position: Point2::new(top_x, top as f64 - 0.5 + top_depth),
        },
        FeaturePoint {
            name: "bottom",
            position: Point2::new(bottom_x, bottom as f64 + 0.5 - bottom_depth),
        },
    ])
}

fn handle_points(mask: &Mat) -> Result<Option<Vec<FeaturePoint>>, VisionError> {
    let (rows, columns) = (mask.rows() as usize, mask.cols() as usize);
    let data = mask.data_bytes()?;
    let column_middle = |column: usize| -> Option<f64> {
        let filled: Vec<usize> = (0..rows)
            .filter(|row| data[row * columns + column] != 0)
            .collect();
        let (first, last) = (*filled.first()?, *filled.last()?);
        Some((first + last) as f64 / 2.0)
    };
    let occupied: Vec<usize> = (0..columns)
        .filter(|column| column_middle(*column).is_some())
        .collect();
    let (Some(&left), Some(&right)) = (occupied.first(), occupied.last()) else {
        return Ok(None);
    };
    let average = |range: std::ops::Range<usize>| {
        let values: Vec<f64> = range.filter_map(column_middle).collect();
        values.iter().sum::<f64>() / values.len().max(1) as f64
    };
    let left_y = average(left..(left + 3).min(right + 1));
    let right_y = average(right.saturating_sub(2).max(left)..right + 1);
    // The ends are where the silhouette's extreme pixel edges are, half a pixel out.
    let left_end = Point2::new(left as f64 - 0.5, left_y);
    let right_end = Point2::new(right as f64 + 0.5, right_y);
    Ok(Some(vec![
        FeaturePoint {
            name: "middle",
            position: Point2::from((left_end.coords + right_end.coords) / 2.0),
        },
        FeaturePoint {
            name: "left_end",
            position: left_end,
        },
        FeaturePoint {
            name: "right_end",
            position: right_end,
        },
    ]))
}
