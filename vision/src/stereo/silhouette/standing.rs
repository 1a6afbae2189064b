//! An upright solid of revolution (a bottle's body and neck, a glass's cone) fitted around an
//! unknown axis: every silhouette ray grazes it, so its distance from the axis is the radius
//! there; its ends placed where the end circles project onto the top and bottom edges.

use nalgebra::{DVector, Point2, Vector3};

use super::edges::{RowEdges, column_edges, row_edges};
use super::fit::{Fitted, Loss, closest_on_line, robust_fit};
use super::{Camera, View, across};
use crate::VisionError;

/// Pixels by which the median disparities of a body's two sides may differ before the larger
/// is taken for a nearer object's edge. Perspective alone makes them differ by up to 2 px at
/// the shelf's distances; an occluder near enough to hide a side is ten or more nearer.
pub(super) const OCCLUSION_DISPARITY_PX: f64 = 4.0;

/// The upright solids of revolution fitted (a name of their own: `sim::Standing` is where the
/// simulator places one).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Upright {
    /// A bottle's body: below the shoulders, above the rounded base.
    Bottle,
    /// A glass: a cone, below the rim's ellipse, above the base's.
    Glass,
}

impl Upright {
    /// The bands of rows fitted, as fractions of the silhouette's height from its top: the
    /// first is the body (radius parameter 4, the glass's taper parameter 5), a bottle's
    /// second its neck (radius parameter 5), which pins the axis' tilt over the whole height.
    fn bands(self) -> &'static [(f64, f64)] {
        match self {
            Upright::Bottle => &[(0.45, 0.94), (0.03, 0.15)],
            Upright::Glass => &[(0.15, 0.88)],
        }
    }
}

/// A feature point from a first triangulation: its name, its position (rectified frame) and
/// its pixels in the left and right views.
pub(crate) type Seed = (&'static str, Vector3<f64>, [Point2<f64>; 2]);

/// Fits the axis of an upright solid of revolution to both views' edges and places the
/// `initial` points (top first, then bottom, from a first triangulation) on it: each where its
/// left and right rays pass closest to the axis. The first point's depth σ is reported.
pub(crate) fn fit_standing(
    kind: Upright,
    views: [View<'_>; 2],
    initial: &[Seed],
) -> Result<Option<Fitted>, VisionError> {
    let cameras = [views[0].camera(), views[1].camera()];
    let focal = views[0].projection[(0, 0)];
    // Per view, per band: the rows' edges.
    let mut bands: Vec<Vec<Vec<RowEdges>>> = Vec::new();
    for view in &views {
        let bbox = view.object.bbox;
        let all = row_edges(view.image, &view.object.mask, view.object.bbox.tl())?;
        bands.push(
            kind.bands()
                .iter()
                .map(|(from, to)| {
                    let row = |share: f64| f64::from(bbox.y) + share * f64::from(bbox.height);
                    all.iter()
                        .filter(|edges| edges.y >= row(*from) && edges.y <= row(*to))
                        .copied()
                        .collect()
                })
                .collect(),
        );
    }
    let edges = [&bands[0][0], &bands[1][0]];
    // Occlusion: an edge covered by a nearer object has that object's disparity, larger than
    // this one's, so where the two sides disagree the smaller disparity is this object's.
    let disparities = |side: fn(&RowEdges) -> Option<f64>| -> Option<f64> {
        let mut values: Vec<f64> = edges[0]
            .iter()
            .filter_map(|row| {
                let other = edges[1].iter().find(|other| other.y == row.y)?;
                Some(side(row)? - side(other)?)
            })
            .collect();
        values.sort_by(f64::total_cmp);
        (!values.is_empty()).then(|| values[values.len() / 2])
    };
    let (Some(left), Some(right)) = (disparities(|row| row.left), disparities(|row| row.right))
    else {
        return Ok(None);
    };
    let disparity = left.min(right);
    // A side hidden behind a nearer object shows that object's edge, with its disparity: those
    // edges are left out of the body's fit (a robust loss alone, from a start between the two,
    // settles on a tilted axis that splits the difference). One side still pins the depth:
    // shifting both views' tangent rays by a wrong radius moves the axis sideways, hardly in
    // depth.
    let hidden = (left - right).abs() > OCCLUSION_DISPARITY_PX;
    let (keep_left, keep_right) = (!hidden || left < right, !hidden || right < left);
    let baseline = (cameras[1].centre - cameras[0].centre).norm();
    if disparity <= 0.0 || initial.len() < 2 {
        return Ok(None);
    }
    // Start from the first triangulation moved along the left rays to the occlusion-free depth.
    let depth = focal * baseline / disparity;
    let scaled: Vec<Vector3<f64>> = initial
        .iter()
        .map(|(_, point, _)| point * (depth / point.z.max(f64::EPSILON)))
        .collect();
    let (top_point, bottom_point) = (scaled[0], scaled[1]);
    let axis = (top_point - bottom_point).normalize();
    if axis.y.abs() < 0.5 {
        return Ok(None);
    }
    // Parameters: the axis crosses the plane y = y0 at (qx, y0, qz); its direction is
    // (a, -1, c) normalised; its radius is r0 at that crossing and grows by k per metre up.
    let y0 = bottom_point.y;
    // The widest rows of a band (the least occluded) give its radius.
    let band_radius = |band: usize, share: f64| -> Option<f64> {
        let mut widths: Vec<f64> = bands
            .iter()
            .flat_map(|view| {
                view[band]
                    .iter()
                    .filter_map(|row| Some(row.right? - row.left?))
            })
            .collect();
        widths.sort_by(f64::total_cmp);
        let widest = widths
            .get((widths.len() as f64 * share) as usize)
            .copied()?;
        Some(widest / 2.0 * depth / focal)
    };
    let Some(radius_prior) = band_radius(0, 0.9) else {
        return Ok(None);
    };
    let tapers = matches!(kind, Upright::Glass);
    let second = if tapers {
        0.0
    } else {
        match band_radius(1, 0.5) {
            Some(radius) => radius,
            None => return Ok(None),
        }
    };
    let start = DVector::from_vec(vec![
        bottom_point.x,
        bottom_point.z,
        axis.x / -axis.y,
        axis.z / -axis.y,
        radius_prior,
        second,
    ]);
    let observations: Vec<(usize, usize, Vector3<f64>)> = bands
        .iter()
        .enumerate()
        .flat_map(|(index, view)| {
            let camera = cameras[index];
            view.iter().enumerate().flat_map(move |(band, rows)| {
                rows.iter().flat_map(move |row| {
                    let body = band == 0;
                    [
                        row.left.filter(|_| keep_left || !body),
                        row.right.filter(|_| keep_right || !body),
                    ]
                    .into_iter()
                    .flatten()
                    .map(move |x| (index, band, camera.ray(x, row.y)))
                })
            })
        })
        .collect();
    let line = |p: &DVector<f64>| {
        (
            Vector3::new(p[0], y0, p[1]),
            Vector3::new(p[2], -1.0, p[3]).normalize(),
        )
    };
    // The model's radius in a band (0: the body, 1: a bottle's neck) at `t` along the axis.
    let radius_at = |p: &DVector<f64>, band: usize, t: f64| match (band, tapers) {
        (0, true) => p[4] + p[5] * t,
        (0, false) => p[4],
        _ => p[5],
    };
    // Residuals in pixels at the object's depth, so that one scale suits every view; the
    // radius prior counts as a few rows, enough to settle a side hidden in both views.
    let to_px = focal / depth;
    let residuals = |p: &DVector<f64>| -> Vec<f64> {
        let (point, direction) = line(p);
        let mut out: Vec<f64> = observations
            .iter()
            .map(|(index, band, ray)| {
                let (t, distance) =
                    closest_on_line(&point, &direction, &cameras[*index].centre, ray);
                (distance - radius_at(p, *band, t)) * to_px
            })
            .collect();
        out.push((p[4] - radius_prior) * to_px * 0.3);
        out
    };
    let importance = vec![1.0; observations.len() + 1];
    let Some((fitted, scale, inverse, inliers)) =
        robust_fit(start, residuals, &importance, Loss::Tukey)
    else {
        return Ok(None);
    };
    let place = |p: &DVector<f64>, pixels: &[Point2<f64>; 2]| -> Vector3<f64> {
        let (point, direction) = line(p);
        let along: f64 = cameras
            .iter()
            .zip(pixels)
            .map(|(camera, pixel)| {
                closest_on_line(
                    &point,
                    &direction,
                    &camera.centre,
                    &camera.ray(pixel.x, pixel.y),
                )
                .0
            })
            .sum::<f64>()
            / 2.0;
        point + direction * along
    };
    // The ends: each end circle's projection reaches the silhouette's measured top (bottom)
    // edge, averaged over the views; where no view measures that edge, the point goes where
    // its feature pixels' rays pass closest to the axis.
    let mut end_edges: [Vec<(Camera, f64)>; 2] = [Vec::new(), Vec::new()];
    for (view, camera) in views.iter().zip(&cameras) {
        let columns = column_edges(view.image, view.object)?;
        for (index, end) in End::BOTH.into_iter().enumerate() {
            let start = place(&fitted, &initial[index].2);
            end_edges[index].extend(end_edge(&columns, camera, &start, end));
        }
    }
    let end_point = |p: &DVector<f64>, index: usize| -> Vector3<f64> {
        let pixels = &initial[index].2;
        let start = place(p, pixels);
        let end = End::BOTH[index];
        let (point, direction) = line(p);
        // A bottle's top is its neck's; every other end is the body's.
        let band = usize::from(matches!((kind, end), (Upright::Bottle, End::Top)));
        let radius = |t: f64| radius_at(p, band, t);
        let t0 = (start - point).dot(&direction);
        let along: Vec<f64> = end_edges[index]
            .iter()
            .filter_map(|(camera, edge)| {
                end_along(camera, &point, &direction, radius, end, *edge, t0)
            })
            .collect();
        if along.is_empty() {
            start
        } else {
            point + direction * (along.iter().sum::<f64>() / along.len() as f64)
        }
    };
    let points: Vec<(&'static str, Vector3<f64>)> = initial
        .iter()
        .enumerate()
        .map(|(index, (name, _, pixels))| {
            let position = if index < 2 {
                end_point(&fitted, index)
            } else {
                place(&fitted, pixels)
            };
            (*name, position)
        })
        .collect();
    // The first point's depth: its gradient over the parameters through the covariance.
    let base_depth = end_point(&fitted, 0).z;
    let gradient = DVector::from_iterator(
        fitted.len(),
        (0..fitted.len()).map(|column| {
            let step = 1e-7 * (1.0 + fitted[column].abs());
            let mut moved = fitted.clone();
            moved[column] += step;
            (end_point(&moved, 0).z - base_depth) / step
        }),
    );
    let variance = (gradient.transpose() * &inverse * &gradient)[(0, 0)] * scale * scale;
    Ok(Some(Fitted {
        points,
        depth_sigma_m: variance.max(0.0).sqrt(),
        inliers,
    }))
}

/// An end of an upright solid: its top (seen from above, the far rim of the top face makes the
/// silhouette's top edge) or its bottom (the near rim of the base makes the bottom edge).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum End {
    Top,
    Bottom,
}

impl End {
    /// In the order of a fit's seed points: top first.
    const BOTH: [End; 2] = [End::Top, End::Bottom];
}

/// Columns either side of an end's middle whose edges are measured: the end's outline is flat
/// there to a twentieth of a pixel.
pub(super) const END_HALF_COLUMNS: f64 = 2.0;

/// Angles at which an end circle is projected to find its extreme row (then refined between
/// them).
pub(super) const END_CIRCLE_POINTS: usize = 48;

/// The silhouette's subpixel edge at `end` among a view's `columns` (their edges: the median
/// over the columns next to where `near`, a first estimate of the end's centre, projects), with
/// the view's camera; `None` where no column's edge could be measured.
pub(super) fn end_edge(
    columns: &[RowEdges],
    camera: &Camera,
    near: &Vector3<f64>,
    end: End,
) -> Option<(Camera, f64)> {
    let middle = camera.project(near)?;
    let mut edges: Vec<f64> = columns
        .iter()
        .filter(|column| (column.y - middle.x).abs() <= END_HALF_COLUMNS)
        .filter_map(|column| match end {
            End::Top => column.left,
            End::Bottom => column.right,
        })
        .collect();
    if edges.is_empty() {
        return None;
    }
    edges.sort_by(f64::total_cmp);
    Some((*camera, edges[edges.len() / 2]))
}

/// Where along the axis (point, direction) the circle of `radius(t)` around it, at `t`, projects
/// with its extreme row (top: the least y, bottom: the greatest) on `edge`; Newton's method from
/// `t0`. `None` when it does not settle (the circle behind the camera, a degenerate view).
pub(super) fn end_along(
    camera: &Camera,
    point: &Vector3<f64>,
    direction: &Vector3<f64>,
    radius: impl Fn(f64) -> f64,
    end: End,
    edge: f64,
    t0: f64,
) -> Option<f64> {
    let (u, v) = across(direction);
    // The extreme row over the circle: the best of a few angles, then the parabola through it
    // and its neighbours (the row is smooth in the angle, near a quadratic at its extreme).
    let sign = match end {
        End::Top => 1.0,
        End::Bottom => -1.0,
    };
    let extreme = |t: f64| -> Option<f64> {
        let centre = point + direction * t;
        let r = radius(t);
        let row = |angle: f64| {
            camera
                .project(&(centre + (u * angle.cos() + v * angle.sin()) * r))
                .map(|pixel| sign * pixel.y)
        };
        let step = std::f64::consts::TAU / END_CIRCLE_POINTS as f64;
        let rows: Vec<f64> = (0..END_CIRCLE_POINTS)
            .map(|index| row(step * index as f64))
            .collect::<Option<_>>()?;
        let best = (0..rows.len()).min_by(|a, b| rows[*a].total_cmp(&rows[*b]))?;
        let (before, here, after) = (
            rows[(best + rows.len() - 1) % rows.len()],
            rows[best],
            rows[(best + 1) % rows.len()],
        );
        let curvature = before - 2.0 * here + after;
        let offset = if curvature > 1e-12 {
            (0.5 * (before - after) / curvature).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        Some(sign * row(step * (best as f64 + offset))?)
    };
    let mut t = t0;
    for _ in 0..8 {
        let step = 1e-4;
        let (here, ahead) = (extreme(t)?, extreme(t + step)?);
        let slope = (ahead - here) / step;
        if slope.abs() < 1e-9 {
            return None;
        }
        let change = (here - edge) / slope;
        t -= change;
        if change.abs() < 1e-7 {
            return Some(t);
        }
    }
    // A last check that it has settled to a hundredth of a pixel.
    ((extreme(t)? - edge).abs() < 0.01).then_some(t)
}
