//! Depth from whole silhouettes, not from their ends.
//!
//! At 0.9 m with a 12 cm baseline, 1 mm of depth is 0.1 px of disparity, so depth needs edges
//! located to a tenth of a pixel and a model of which surface points each camera sees. Two
//! things make the naive disparity of silhouette points biased by millimetres:
//! - a mask's edge is a whole pixel: quantisation alone is up to half a pixel per view;
//! - the two cameras see different rims of a round object: a cylinder's silhouette lines are
//!   the generators where each camera's rays graze it, so a bottle's left edge in the two
//!   views comes from two different points of its surface, half a pixel apart in disparity.
//!
//! So edges are located with subpixel accuracy from the pixels' colours (the share of each
//! boundary pixel the object covers, in linear light), and a 3D model is fitted to the edges
//! of both views at once, row by row:
//! - a standing object (bottle body, glass) is a cylinder or cone around an unknown axis: every
//!   silhouette ray grazes it, so its distance from the axis is the radius there;
//! - a bar (the tray's handle) is the convex hull of its two end discs, whose projections give
//!   its silhouette's ends in each view exactly.
//!
//! Fits are robust (Tukey weights): an edge that belongs to an occluding object in front does
//! not fit the model and is ignored. Each fit reports the standard error of its depth.

use std::sync::LazyLock;

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x4, Point2, Vector3};
use opencv::core::{Mat, Point, Rect};
use opencv::prelude::*;

use crate::VisionError;
use crate::segment::{SegmentedObject, row_spans};

/// Pixels on each side of a mask's edge whose coverage is measured.
const EDGE_HALF_WINDOW: i32 = 2;
/// How far from the mask's edge the colour step is looked for, pixels.
const EDGE_SEARCH: i32 = 2;
/// The most a background sample may differ from the background's mean, as a share of the
/// object's contrast against it.
const MAX_BACKGROUND_SPREAD: f64 = 0.5;
/// The most the background's nearer and farther samples may differ on average, as a share of
/// the contrast.
const MAX_BACKGROUND_TREND: f64 = 0.1;
/// Background is sampled this far out from the mask's edge (inclusive range, pixels).
const BACKGROUND_FROM: i32 = 3;
const BACKGROUND_TO: i32 = 6;
/// Below this colour contrast (relative to the brighter side, in linear light) an edge cannot
/// be located.
const MIN_CONTRAST: f64 = 0.1;
/// Pixels by which the median disparities of a body's two sides may differ before the larger
/// is taken for a nearer object's edge. Perspective alone makes them differ by up to 2 px at
/// the shelf's distances; an occluder near enough to hide a side is ten or more nearer.
const OCCLUSION_DISPARITY_PX: f64 = 4.0;
/// Tukey's constant, in robust standard deviations.
const TUKEY: f64 = 4.685;
/// Gauss-Newton iterations of a robust fit (the weights are renewed at each).
const ITERATIONS: usize = 12;
/// The smallest residual scale assumed: edges are never located better than this.
const MIN_SCALE_PX: f64 = 0.05;
/// Points on each end disc of a bar's model.
const DISC_POINTS: usize = 48;
/// The encoding assumed of a camera's 8-bit values: gamma 2.2, as sRGB-like cameras (and the
/// simulated one) deliver.
const CAMERA_GAMMA: f64 = 2.2;

/// Linear light of each 8-bit value under [`CAMERA_GAMMA`].
static LINEAR: LazyLock<[f64; 256]> =
    LazyLock::new(|| std::array::from_fn(|value| (value as f64 / 255.0).powf(CAMERA_GAMMA)));

/// The views of one object: its rectified image, its mask and the view's projection.
pub(crate) struct View<'a> {
    pub image: &'a Mat,
    pub object: &'a SegmentedObject,
    pub projection: Matrix3x4<f64>,
}

impl View<'_> {
    fn camera(&self) -> Camera {
        Camera::of(&self.projection)
    }
}

/// A rectified camera: its centre and how pixels map to ray directions.
#[derive(Debug, Clone, Copy)]
struct Camera {
    centre: Vector3<f64>,
    inverse: Matrix3<f64>,
    projection: Matrix3x4<f64>,
}

impl Camera {
    fn of(projection: &Matrix3x4<f64>) -> Self {
        let m: Matrix3<f64> = projection.fixed_view::<3, 3>(0, 0).into_owned();
        let inverse = m.try_inverse().unwrap_or_else(Matrix3::identity);
        Self {
            centre: -(inverse * projection.column(3)),
            inverse,
            projection: *projection,
        }
    }

    fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        (self.inverse * Vector3::new(x, y, 1.0)).normalize()
    }

    fn project(&self, point: &Vector3<f64>) -> Option<Point2<f64>> {
        let image = self.projection * point.push(1.0);
        (image.z > f64::EPSILON).then(|| Point2::new(image.x / image.z, image.y / image.z))
    }
}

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

/// A fitted model's result: the named points (rectified left-camera frame, metres) and the
/// standard error of the depth of the first.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Fitted {
    pub points: Vec<(&'static str, Vector3<f64>)>,
    pub depth_sigma_m: f64,
    /// Share of the edges within three residual scales of the model (the rest were occluded
    /// or noise).
    pub inliers: f64,
}

/// How a robust fit weighs a residual of `u` robust standard deviations.
#[derive(Debug, Clone, Copy)]
enum Loss {
    /// Quadratic near zero, linear beyond: convex, so a fit from a rough start cannot lose
    /// the answer; for edges that all belong to the object.
    Huber,
    /// Redescending: far residuals weigh nothing; for edges some of which may belong to an
    /// occluding object, from a start that is already near.
    Tukey,
}

impl Loss {
    fn weight(self, u: f64) -> f64 {
        match self {
            Loss::Huber => {
                const K: f64 = 1.345;
                if u.abs() <= K { 1.0 } else { K / u.abs() }
            }
            Loss::Tukey => {
                let v = u / TUKEY;
                if v.abs() < 1.0 {
                    (1.0 - v * v).powi(2)
                } else {
                    0.0
                }
            }
        }
    }
}

/// Robust Gauss-Newton: minimises Σ importance ρ(residual / scale) over `parameters`, the
/// scale re-estimated (MAD) every iteration. Returns the parameters, the residual scale, the
/// weighted normal matrix's inverse (the parameters' covariance over the scale squared) and
/// the share of residuals within three scales.
fn robust_fit(
    mut parameters: DVector<f64>,
    residuals: impl Fn(&DVector<f64>) -> Vec<f64>,
    importance: &[f64],
    loss: Loss,
) -> Option<(DVector<f64>, f64, DMatrix<f64>, f64)> {
    let unknowns = parameters.len();
    let mut scale = f64::INFINITY;
    let mut inverse = DMatrix::identity(unknowns, unknowns);
    let mut r0 = Vec::new();
    for iteration in 0..ITERATIONS {
        r0 = residuals(&parameters);
        if r0.len() < unknowns + 2 || r0.len() != importance.len() {
            return None;
        }
        let mut sorted: Vec<f64> = r0.iter().map(|value| value.abs()).collect();
        sorted.sort_by(f64::total_cmp);
        let mad = sorted[sorted.len() / 2] * 1.4826;
        // The first pass takes every residual at a generous scale so that a far start still
        // sees where the majority lies.
        scale = if iteration == 0 {
            (mad * 3.0).max(MIN_SCALE_PX)
        } else {
            mad.max(MIN_SCALE_PX)
        };
        let weights: Vec<f64> = r0
            .iter()
            .zip(importance)
            .map(|(value, importance)| importance * loss.weight(value / scale))
            .collect();
        let mut jacobian = DMatrix::zeros(r0.len(), unknowns);
        for column in 0..unknowns {
            let step = 1e-7 * (1.0 + parameters[column].abs());
            let mut moved = parameters.clone();
            moved[column] += step;
            let r1 = residuals(&moved);
            if r1.len() != r0.len() {
                return None;
            }
            for row in 0..r0.len() {
                jacobian[(row, column)] = (r1[row] - r0[row]) / step;
            }
        }
        let mut normal = DMatrix::zeros(unknowns, unknowns);
        let mut gradient = DVector::zeros(unknowns);
        for row in 0..r0.len() {
            let j = jacobian.row(row);
            normal += weights[row] * j.transpose() * j;
            gradient += weights[row] * r0[row] * j.transpose();
        }
        // A little damping keeps directions the data do not constrain where they started.
        let damped = &normal + DMatrix::identity(unknowns, unknowns) * (normal.trace() * 1e-9);
        inverse = damped.clone().try_inverse()?;
        let update = &inverse * gradient;
        parameters -= &update;
        if update.norm() < 1e-10 {
            break;
        }
    }
    let inliers =
        r0.iter().filter(|value| value.abs() < 3.0 * scale).count() as f64 / r0.len().max(1) as f64;
    Some((parameters, scale, inverse, inliers))
}

/// The closest point on the line (point, direction) to the ray from `centre` along `ray`, and
/// the distance between the two lines.
fn closest_on_line(
    point: &Vector3<f64>,
    direction: &Vector3<f64>,
    centre: &Vector3<f64>,
    ray: &Vector3<f64>,
) -> (f64, f64) {
    let w = point - centre;
    let (a, b, c) = (direction.dot(direction), direction.dot(ray), ray.dot(ray));
    let (d, e) = (direction.dot(&w), ray.dot(&w));
    let denominator = a * c - b * b;
    let t = if denominator.abs() > 1e-15 {
        (b * e - c * d) / denominator
    } else {
        0.0
    };
    let cross = direction.cross(ray);
    let distance = if cross.norm() > 1e-15 {
        w.dot(&cross).abs() / cross.norm()
    } else {
        (w - ray * (e / c)).norm()
    };
    (t, distance)
}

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
enum End {
    Top,
    Bottom,
}

impl End {
    /// In the order of a fit's seed points: top first.
    const BOTH: [End; 2] = [End::Top, End::Bottom];
}

/// Columns either side of an end's middle whose edges are measured: the end's outline is flat
/// there to a twentieth of a pixel.
const END_HALF_COLUMNS: f64 = 2.0;
/// Angles at which an end circle is projected to find its extreme row (then refined between
/// them).
const END_CIRCLE_POINTS: usize = 48;

/// The silhouette's subpixel edge at `end` among a view's `columns` (their edges: the median
/// over the columns next to where `near`, a first estimate of the end's centre, projects), with
/// the view's camera; `None` where no column's edge could be measured.
fn end_edge(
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
fn end_along(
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

/// A convex polygon's extent along the line where coordinate `across` (0: x, 1: y) is `at`:
/// the lowest and highest value of the other coordinate on it.
fn hull_extent(hull: &[Point2<f64>], across: usize, at: f64) -> Option<(f64, f64)> {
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

/// [`row_edges`] of the columns: the top (`left`) and bottom (`right`) edges of each column,
/// `y` holding the column's x. Only the object's neighbourhood is transposed, not the frame.
fn column_edges(image: &Mat, object: &SegmentedObject) -> Result<Vec<RowEdges>, VisionError> {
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

/// Andrew's monotone chain.
fn convex_hull(mut points: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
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

/// Two unit directions across `axis` (a unit vector), at right angles to it and each other:
/// the plane of a circle around it.
fn across(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if axis.y.abs() < 0.9 {
        Vector3::y()
    } else {
        Vector3::x()
    };
    let u = axis.cross(&helper).normalize();
    (u, axis.cross(&u))
}

/// The silhouette of a bar of radius `radius` from `a` to `b` (the convex hull of its end
/// discs) as `camera` sees it.
fn bar_hull(camera: &Camera, a: &Vector3<f64>, b: &Vector3<f64>, radius: f64) -> Vec<Point2<f64>> {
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
fn mask_thickness(object: &SegmentedObject) -> Result<f64, VisionError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A circle seen a little from above: its top row is its far rim's, above its centre's.
    /// Placed from that row, the circle's centre comes back from a start 2 cm off.
    #[test]
    fn an_end_is_placed_where_its_circle_reaches_the_edge() {
        let camera = Camera::of(&Matrix3x4::new(
            800.0, 0.0, 512.0, 0.0, 0.0, 800.0, 384.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ));
        // An axis tilted towards the camera, as the head's 15° tilt gives.
        let point = Vector3::new(-0.1, -0.05, 1.0);
        let direction = Vector3::new(0.0, -1.0, -0.27).normalize();
        let radius = |_: f64| 0.03;
        let truth = 0.12;
        // The far rim's top row, from a fine sampling of the circle.
        let centre = point + direction * truth;
        let u = direction.cross(&Vector3::x()).normalize();
        let v = direction.cross(&u);
        let top = (0..100_000)
            .map(|index| {
                let angle = std::f64::consts::TAU * f64::from(index) / 100_000.0;
                camera
                    .project(&(centre + (u * angle.cos() + v * angle.sin()) * 0.03))
                    .unwrap()
                    .y
            })
            .fold(f64::INFINITY, f64::min);
        let found = end_along(
            &camera,
            &point,
            &direction,
            radius,
            End::Top,
            top,
            truth + 0.02,
        )
        .expect("settles");
        assert!((found - truth).abs() < 1e-5, "{found} vs {truth}");
        // The top row lies above the centre's projection by the rim's apparent half-height.
        let middle = camera.project(&centre).unwrap();
        assert!(middle.y - top > 1.5, "{} vs {top}", middle.y);
    }

    #[test]
    fn the_hull_of_two_discs_spans_the_bar() {
        let camera = Camera::of(&Matrix3x4::new(
            800.0, 0.0, 512.0, 0.0, 0.0, 800.0, 384.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ));
        let hull = bar_hull(
            &camera,
            &Vector3::new(-0.1, 0.0, 1.0),
            &Vector3::new(0.1, 0.0, 1.0),
            0.01,
        );
        let (low, high) = hull_extent(&hull, 1, 384.0).unwrap();
        // The ends' rims nearest the optical axis... and the discs' own extent seen edge-on.
        assert!((low - (512.0 - 80.0)).abs() < 1.0, "{low}");
        assert!((high - (512.0 + 80.0)).abs() < 1.0, "{high}");
        assert!(hull_extent(&hull, 1, 384.0 + 7.9).is_some());
        assert!(hull_extent(&hull, 1, 384.0 + 8.1).is_none());
        let (top, bottom) = hull_extent(&hull, 0, 512.0).unwrap();
        assert!(
            (top - 376.0).abs() < 0.01 && (bottom - 392.0).abs() < 0.01,
            "{top} {bottom}"
        );
    }
}
