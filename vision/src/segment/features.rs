//! Feature points of segmented objects, from the shape of their mask: where a gripper goes
//! and what stereo reconstruction triangulates.
//!
//! A bottle seen from slightly above shows the far half of its top opening and the near half
//! of its base as elliptic ends of the silhouette (or the near half of the top, when the top
//! is above the camera). The top-neck point is the centre of the top, so it sits half an
//! ellipse inside the silhouette's end: a half ellipse is fitted to the row widths of each end,
//! which needs no calibration.

use nalgebra::Point2;
use opencv::core::Mat;
use opencv::prelude::*;

use super::SegmentedObject;
use crate::VisionError;
use crate::segment::ObjectClass;

/// A named point of an object in image coordinates (subpixel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeaturePoint {
    pub name: &'static str,
    pub position: Point2<f64>,
}

/// Extent of the mask in one row: its first and last set column.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RowSpan {
    pub first: usize,
    pub last: usize,
}

impl RowSpan {
    fn width(self) -> f64 {
        (self.last - self.first + 1) as f64
    }
    fn middle(self) -> f64 {
        (self.first + self.last) as f64 / 2.0
    }
}

/// Each row's span of an 8-bit mask; `None` for an empty row.
pub(crate) fn row_spans(mask: &Mat) -> Result<Vec<Option<RowSpan>>, VisionError> {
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
    let mask = &object.mask;
    let spans = row_spans(mask)?;
    let points = match class {
        ObjectClass::Bottle | ObjectClass::Glass => bottle_points(&spans),
        ObjectClass::Handle => handle_points(mask)?,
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

/// Widths further than this from the model count this much at most: one stray or missing
/// row (noise, anti-aliasing) must not drag the fit.
const OUTLIER_WIDTH_PX: f64 = 4.0;

/// Marks a row past an end's rounded part in [`elliptic_end`]'s shape table (a factor is
/// otherwise in 0..=1).
const PAST_END: f64 = -1.0;

/// What an end fit looks at: the silhouette's full width (the median of the rows a little
/// way in) and the widths of the rows the end's rounding can reach; `None` for fewer than six
/// rows.
fn end_widths(rows: &[RowSpan]) -> Option<(f64, Vec<f64>)> {
    if rows.len() < 6 {
        return None;
    }
    let look = rows.len().min(32);
    let mut widths: Vec<f64> = rows[look / 3..look]
        .iter()
        .map(|span| span.width())
        .collect();
    widths.sort_by(f64::total_cmp);
    let full = widths[widths.len() / 2];
    let depth_limit = (full / 2.0).ceil() as usize + 3;
    let observed = rows[..depth_limit.min(rows.len())]
        .iter()
        .map(|span| span.width())
        .collect();
    Some((full, observed))
}

/// The x of an end's axis: the middle of the four rows just past its rounding.
fn end_axis_x(rows: &[RowSpan], semi_along: f64) -> f64 {
    let from = (semi_along.ceil() as usize + 1).min(rows.len() - 1);
    let to = (from + 4).min(rows.len());
    rows[from..to].iter().map(|span| span.middle()).sum::<f64>() / (to - from).max(1) as f64
}

/// Fits a half ellipse to the end of a vertical silhouette. `rows` runs from the end inwards.
/// Returns (x of the end's axis, distance of the ellipse centre from the outer edge of the
/// first row). The ellipse has semi-axes a (across, at most half the width further in, less
/// where the end is chamfered) and b (along); its start may sit up to half a row inside the
/// first row, which carries the partial coverage of anti-aliased edges.
fn elliptic_end(rows: &[RowSpan]) -> Option<(f64, f64)> {
    let (full, observed) = end_widths(rows)?;
    // A grid search over (across, along, start). The half-ellipse's shape along the rows does
    // not depend on the across semi-axis, so each (along, start) pair computes its square roots
    // once and scores all across values with them; the winner is the first minimum in the
    // order (across, along, start), exactly as a search with across outermost would find it.
    let across_steps: [f64; 11] =
        std::array::from_fn(|step| full / 2.0 * (0.88 + 0.012 * step as f64));
    let mut shape = vec![0.0; observed.len()];
    // (error, across step, along step, start step, centre, semi_along)
    let mut best = (f64::INFINITY, usize::MAX, 0, 0, 0.0, 0.0);
    for along_step in 1..=(full * 5.0) as i32 {
        let semi_along = 0.1 * f64::from(along_step);
        for start_step in -5..=5 {
            let start = 0.1 * f64::from(start_step);
            // Per row: 0 before the start, the ellipse's relative width on it, or PAST_END
            // beyond the rounded end (where the side may keep widening, a chamfer).
            for (index, factor) in shape.iter_mut().enumerate() {
                let distance = index as f64 + 0.5 - start;
                *factor = if distance <= 0.0 {
                    0.0
                } else if distance >= semi_along {
                    PAST_END
                } else {
                    let u = (semi_along - distance) / semi_along;
                    (1.0 - u * u).sqrt()
                };
            }
            for (across_step, semi_across) in across_steps.iter().enumerate() {
                // The terms are never negative, so once the running sum passes the best error
                // this candidate cannot win (nor tie): stop summing. The sum is taken in the
                // same order either way, so the winner is the same as with full sums.
                let mut error = 0.0;
                for (width, factor) in observed.iter().zip(&shape) {
                    let model = if *factor == PAST_END {
                        if *width > 2.0 * semi_across {
                            *width
                        } else {
                            2.0 * semi_across
                        }
                    } else {
                        2.0 * semi_across * factor
                    };
                    error += (width - model).abs().min(OUTLIER_WIDTH_PX).powi(2);
                    if error > best.0 {
                        break;
                    }
                }
                let earlier = (across_step, along_step, start_step) < (best.1, best.2, best.3);
                if error < best.0 || (error == best.0 && earlier) {
                    best = (
                        error,
                        across_step,
                        along_step,
                        start_step,
                        start + semi_along,
                        semi_along,
                    );
                }
            }
        }
    }
    let (.., centre, semi_along) = best;
    Some((end_axis_x(rows, semi_along), centre))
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
    let column_height = |column: usize| {
        (0..rows)
            .filter(|row| data[row * columns + column] != 0)
            .count()
    };
    let mut heights: Vec<usize> = (0..columns)
        .map(column_height)
        .filter(|height| *height > 0)
        .collect();
    heights.sort_unstable();
    let typical = heights.get(heights.len() / 2).copied().unwrap_or(0);
    // A column belongs to the bar when it holds most of the bar's height and so does a
    // neighbour: noise pixels stuck to an end do not.
    let tall = |column: usize| column < columns && column_height(column) * 5 >= typical * 3;
    let occupied: Vec<usize> = (0..columns)
        .filter(|column| tall(*column) && ((*column > 0 && tall(column - 1)) || tall(column + 1)))
        .collect();
    let (Some(&left), Some(&right)) = (occupied.first(), occupied.last()) else {
        return Ok(None);
    };
    let average = |range: std::ops::Range<usize>| {
        let values: Vec<f64> = range.filter_map(column_middle).collect();
        values.iter().sum::<f64>() / values.len().max(1) as f64
    };
    // The bar is straight: its centre line, taken over its middle half where noise at the
    // ends cannot reach, gives the ends' height better than the ends' own columns.
    let quarter = (right - left) / 4;
    let centre_line = average(left + quarter..right + 1 - quarter);
    let (left_y, right_y) = (centre_line, centre_line);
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

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// The end fit as first written, across outermost and every square root taken in the
    /// innermost loop: the definition the faster search must reproduce bit for bit.
    /// (What it looks at and where it reads the axis are shared: only the search is compared.)
    fn reference_elliptic_end(rows: &[RowSpan]) -> Option<(f64, f64)> {
        let (full, observed) = end_widths(rows)?;
        let mut best = (f64::INFINITY, 0.0, 0.0);
        for across_step in 0..=10 {
            let semi_across = full / 2.0 * (0.88 + 0.012 * f64::from(across_step));
            for along_step in 1..=(full * 5.0) as i32 {
                let semi_along = 0.1 * f64::from(along_step);
                for start_step in -5..=5 {
                    let start = 0.1 * f64::from(start_step);
                    let error: f64 = observed
                        .iter()
                        .enumerate()
                        .map(|(index, width)| {
                            let distance = index as f64 + 0.5 - start;
                            let model = if distance <= 0.0 {
                                0.0
                            } else if distance >= semi_along {
                                // Past the rounded end the side may keep widening (a chamfer).
                                if *width > 2.0 * semi_across {
                                    *width
                                } else {
                                    2.0 * semi_across
                                }
                            } else {
                                let u = (semi_along - distance) / semi_along;
                                2.0 * semi_across * (1.0 - u * u).sqrt()
                            };
                            (width - model).abs().min(OUTLIER_WIDTH_PX).powi(2)
                        })
                        .sum();
                    if error < best.0 {
                        best = (error, start + semi_along, semi_along);
                    }
                }
            }
        }
        let (_, centre, semi_along) = best;
        Some((end_axis_x(rows, semi_along), centre))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        #[test]
        fn the_end_fit_equals_its_definition(
            full in 8usize..70,
            rounding in proptest::collection::vec(0usize..40, 6..50),
            offset in 0usize..6,
        ) {
            // A vertical end: rows widen from a point to `full`, with noise in the widths.
            let rows: Vec<RowSpan> = rounding
                .iter()
                .enumerate()
                .map(|(index, noise)| {
                    let width = (2 + index * 6 + noise % 5).min(full + noise % 3);
                    let first = 100 + offset + (full - width.min(full)) / 2;
                    RowSpan { first, last: first + width - 1 }
                })
                .collect();
            let fast = elliptic_end(&rows);
            let reference = reference_elliptic_end(&rows);
            prop_assert_eq!(
                fast.map(|(x, centre)| (x.to_bits(), centre.to_bits())),
                reference.map(|(x, centre)| (x.to_bits(), centre.to_bits()))
            );
        }
    }
}
