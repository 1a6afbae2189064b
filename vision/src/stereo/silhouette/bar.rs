//! A bar (the tray's handle): the convex hull of its two end discs, whose projections give its
//! silhouette's ends in each view exactly.

use nalgebra::{DVector, Point2, Vector3};
use opencv::prelude::*;

use super::edges::{column_edges, row_edges};
use super::fit::{Fitted, Loss, robust_fit};
use super::{Camera, View, across};
use crate::VisionError;
use crate::segment::SegmentedObject;

/// Points on each end disc of a bar's model.
pub(super) const DISC_POINTS: usize = 48;

/// A convex polygon's extent along the line where coordinate `across` (0: x, 1: y) is `at`:
/// the lowest and highest value of the other coordinate on it.
pub(super) fn hull_extent(hull: &[Point2<f64>], across: usize, at: f64) -> Option<(f64, f64)> {
    let along = 1 - across;
    let mut low = f64::INFINITY;
    let mut high = f64::NEG_INFINITY;
    for (index, a) in hull.iter().enumerate() {
        let b = hull[(index + 1) % hull.len()];
        let (a_at, b_at) = (a[across] - at, b[across] - at);
        if a_at * b_at > 0.0 || (a[across] - b[across]).abs() < 1e-12 {
            continue;
        }
        let value = a[along] + (b[along] - a[along]) * (at - a[across]) / (b[across] - a[across]);
        low = low.min(value);
        high = high.max(value);
    }
    (low <= high).then_some((low, high))
}

/// Andrew's monotone chain.
pub(super) fn convex_hull(mut points: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(points.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for point in ordered {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], point) <= 0.0
            {
                hull.pop();
            }
            hull.push(*point);
        }
        hull.pop();
    }
    hull
}

/// The silhouette of a bar of radius `radius` from `a` to `b` (the convex hull of its end
/// discs) as `camera` sees it.
pub(super) fn bar_hull(
    camera: &Camera,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    radius: f64,
) -> Vec<Point2<f64>> {
    let axis = (b - a).normalize();
    let (u, w) = across(&axis);
    let points = [a, b]
        .into_iter()
        .flat_map(|centre| {
            (0..DISC_POINTS).filter_map(move |k| {
                let angle = std::f64::consts::TAU * k as f64 / DISC_POINTS as f64;
                camera.project(&(centre + (u * angle.cos() + w * angle.sin()) * radius))
            })
        })
        .collect();
    convex_hull(points)
}

/// A bar's thickness in pixels: the median height of its mask's columns over its middle half;
/// where the radius starts from, and how far from the ends columns count as its long edges.
pub(super) fn mask_thickness(object: &SegmentedObject) -> Result<f64, VisionError> {
    let (columns, rows) = (object.bbox.width as usize, object.bbox.height as usize);
    let data = object.mask.data_bytes()?;
    let mut heights: Vec<usize> = (columns / 4..columns * 3 / 4)
        .map(|column| {
            (0..rows)
                .filter(|row| data[row * columns + column] != 0)
                .count()
        })
        .filter(|height| *height > 0)
        .collect();
    heights.sort_unstable();
    Ok(heights
        .get(heights.len() / 2)
        .map_or(f64::from(object.bbox.height), |height| *height as f64))
}

/// Fits a bar (its two end centres and its radius) to both views' silhouettes: the end discs'
/// projections must reach exactly where each view's silhouette ends, row by row, and the hull's
/// top and bottom where each column's edges are. `ends` are the first triangulation's left and
/// right end (rectified frame), the fit's start.
pub(crate) fn fit_bar(
    views: [View<'_>; 2],
    ends: [Vector3<f64>; 2],
) -> Result<Option<Fitted>, VisionError> {
    let cameras = [views[0].camera(), views[1].camera()];
    let focal = views[0].projection[(0, 0)];
    let middle_depth = (ends[0].z + ends[1].z) / 2.0;
    if middle_depth <= f64::EPSILON {
        return Ok(None);
    }
    let thickness_px = mask_thickness(views[0].object)?;
    let radius = thickness_px / 2.0 * middle_depth / focal;
    // Observations (view, across axis, at, high side?, observed): the rows where each side's
    // silhouette is an end disc (within a few pixels of the silhouette's extreme on that side)
    // fix the ends; the top and bottom edges of the columns between fix the bar's height.
    let mut observations: Vec<(usize, usize, f64, bool, f64)> = Vec::new();
    for (index, view) in views.iter().enumerate() {
        let rows = row_edges(view.image, &view.object.mask, view.object.bbox.tl())?;
        let extreme_left = rows
            .iter()
            .filter_map(|row| row.left)
            .fold(f64::INFINITY, f64::min);
        let extreme_right = rows
            .iter()
            .filter_map(|row| row.right)
            .fold(f64::NEG_INFINITY, f64::max);
        for row in &rows {
            if let Some(x) = row.left.filter(|x| *x < extreme_left + 3.0) {
                observations.push((index, 1, row.y, false, x));
            }
            if let Some(x) = row.right.filter(|x| *x > extreme_right - 3.0) {
                observations.push((index, 1, row.y, true, x));
            }
        }
        let inner = (
            extreme_left + 2.0 * thickness_px,
            extreme_right - 2.0 * thickness_px,
        );
        for column in column_edges(view.image, view.object)? {
            if column.y < inner.0 || column.y > inner.1 {
                continue;
            }
            for (value, high) in [(column.left, false), (column.right, true)] {
                if let Some(value) = value {
                    observations.push((index, 0, column.y, high, value));
                }
            }
        }
    }
    let start = DVector::from_vec(vec![
        ends[0].x, ends[0].y, ends[0].z, ends[1].x, ends[1].y, ends[1].z, radius,
    ]);
    let at = |p: &DVector<f64>| {
        (
            Vector3::new(p[0], p[1], p[2]),
            Vector3::new(p[3], p[4], p[5]),
        )
    };
    // A line the model's silhouette does not reach counts as a fixed miss; it never happens
    // near the answer.
    let residuals = |p: &DVector<f64>| -> Vec<f64> {
        let (a, b) = at(p);
        let hulls = [
            bar_hull(&cameras[0], &a, &b, p[6]),
            bar_hull(&cameras[1], &a, &b, p[6]),
        ];
        observations
            .iter()
            .map(|(index, across, line, high, observed)| {
                match hull_extent(&hulls[*index], *across, *line) {
                    Some((low, top)) => observed - if *high { top } else { low },
                    None => 10.0,
                }
            })
            .collect()
    };
    // The ends and the long edges count alike, however many rows and columns each has.
    let ends_count = observations.iter().filter(|o| o.1 == 1).count().max(1) as f64;
    let sides_count = observations.iter().filter(|o| o.1 == 0).count().max(1) as f64;
    let importance: Vec<f64> = observations
        .iter()
        .map(|o| {
            if o.1 == 1 {
                1.0
            } else {
                ends_count / sides_count
            }
        })
        .collect();
    let Some((fitted, scale, inverse, inliers)) =
        robust_fit(start, residuals, &importance, Loss::Huber)
    else {
        return Ok(None);
    };
    let (a, b) = at(&fitted);
    // The middle's depth is the mean of the ends' (parameters 2 and 5).
    let variance =
        (inverse[(2, 2)] + inverse[(5, 5)] + 2.0 * inverse[(2, 5)]) / 4.0 * scale * scale;
    Ok(Some(Fitted {
        points: vec![("middle", (a + b) / 2.0), ("left_end", a), ("right_end", b)],
        depth_sigma_m: variance.max(0.0).sqrt(),
        inliers,
    }))
}
