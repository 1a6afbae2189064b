//! The scene for people: a top view (base x, y) and a side view (base x, z) of every object's
//! collision primitive at one scale, with a grid in millimetres, as a self-contained SVG (what
//! an HMI shows beside the camera, and what an integrator compares with the cell).

use std::fmt::Write;

use nalgebra::{Point3, Vector3};

use super::{SceneObject, Shape};
use crate::plot::{escape, svg_start};
use crate::segment::ObjectClass;

const PANEL: f64 = 360.0;
const MARGIN: f64 = 36.0;
/// Space shown around the objects, metres; and the least span shown (an empty or one-object
/// scene still shows where it is).
const PAD_M: f64 = 0.05;
const MIN_SPAN_M: f64 = 0.3;
/// Points on each end circle of a cylinder's outline.
const CIRCLE_POINTS: usize = 24;

/// Both views side by side; `title` above them.
pub fn scene_svg(objects: &[SceneObject], title: &str) -> String {
    let outlines: Vec<Vec<Vector3<f64>>> = objects.iter().map(outline).collect();
    let all: Vec<Vector3<f64>> = outlines.iter().flatten().copied().collect();
    let range = |axis: usize| {
        let (low, high) = all
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(low, high), point| {
                (low.min(point[axis]), high.max(point[axis]))
            });
        if low.is_finite() {
            (low - PAD_M, high + PAD_M)
        } else {
            (-0.15, 0.15)
        }
    };
    let ranges = [range(0), range(1), range(2)];
    let span = ranges
        .iter()
        .map(|(low, high)| high - low)
        .fold(MIN_SPAN_M, f64::max);
    let width = 2.0 * PANEL + 3.0 * MARGIN;
    let height = PANEL + 2.0 * MARGIN + 20.0;
    let mut svg = svg_start(width, height, MARGIN, title);
    for (panel, (vertical, name)) in [
        (1, "top view: x → right, y ↑"),
        (2, "side view: x → right, z ↑"),
    ]
    .into_iter()
    .enumerate()
    {
        let left = MARGIN + panel as f64 * (PANEL + MARGIN);
        let top = MARGIN + 20.0;
        // Centred on the objects, one scale for both axes and both views.
        let centre = |axis: usize| 0.5 * (ranges[axis].0 + ranges[axis].1);
        let scale = PANEL / span;
        let u = |x: f64| left + PANEL / 2.0 + (x - centre(0)) * scale;
        let v = |value: f64| top + PANEL / 2.0 - (value - centre(vertical)) * scale;
        let _ = write!(
            svg,
            r##"<rect x="{left}" y="{top}" width="{PANEL}" height="{PANEL}" fill="none" stroke="#888"/><text x="{left}" y="{:.1}">{name}</text>"##,
            top - 6.0
        );
        grid(
            &mut svg,
            left,
            top,
            scale,
            centre(0),
            centre(vertical),
            span,
        );
        for (object, points) in objects.iter().zip(&outlines) {
            let flat: Vec<(f64, f64)> = points.iter().map(|p| (u(p.x), v(p[vertical]))).collect();
            let hull = convex_hull(flat);
            let path: Vec<String> = hull.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
            let (fill, stroke, dash) = if object.is_stale() {
                ("none", "#999", r##" stroke-dasharray="4 3""##)
            } else {
                (colour(object.class), "#222", "")
            };
            let _ = write!(
                svg,
                r##"<polygon points="{}" fill="{fill}" fill-opacity="0.55" stroke="{stroke}"{dash}><title>{}</title></polygon>"##,
                path.join(" "),
                escape(&object.id)
            );
            let reference = object.position.position;
            let _ = write!(
                svg,
                r##"<circle cx="{:.1}" cy="{:.1}" r="2" fill="black"/><text x="{:.1}" y="{:.1}">{}{}</text>"##,
                u(reference.x),
                v(reference[vertical]),
                u(reference.x) + 4.0,
                v(reference[vertical]) - 4.0,
                escape(&object.id),
                if object.is_stale() { " (stale)" } else { "" }
            );
        }
    }
    if objects.is_empty() {
        let _ = write!(
            svg,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#666">the scene is empty</text>"##,
            width / 2.0,
            height / 2.0
        );
    }
    svg.push_str("</svg>");
    svg
}

/// Grid lines every 50 or 100 mm, labelled in mm of the base frame.
fn grid(
    svg: &mut String,
    left: f64,
    top: f64,
    scale: f64,
    centre_u: f64,
    centre_v: f64,
    span: f64,
) {
    let step = if span > 0.8 {
        0.2
    } else if span > 0.4 {
        0.1
    } else {
        0.05
    };
    let first = |centre: f64| ((centre - span / 2.0) / step).ceil() as i64;
    let last = |centre: f64| ((centre + span / 2.0) / step).floor() as i64;
    for k in first(centre_u)..=last(centre_u) {
        let x = left + PANEL / 2.0 + (k as f64 * step - centre_u) * scale;
        let _ = write!(
            svg,
            r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{:.1}" stroke="#eee"/><text x="{x:.1}" y="{:.1}" text-anchor="middle" fill="#666">{:.0}</text>"##,
            top + PANEL,
            top + PANEL + 13.0,
            k as f64 * step * 1e3
        );
    }
    for k in first(centre_v)..=last(centre_v) {
        let y = top + PANEL / 2.0 - (k as f64 * step - centre_v) * scale;
        let _ = write!(
            svg,
            r##"<line x1="{left}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#eee"/><text x="{:.1}" y="{:.1}" text-anchor="end" fill="#666">{:.0}</text>"##,
            left + PANEL,
            left - 3.0,
            y + 4.0,
            k as f64 * step * 1e3
        );
    }
}

fn colour(class: ObjectClass) -> &'static str {
    match class {
        ObjectClass::Bottle => "#2e7d32",
        ObjectClass::Glass => "#0277bd",
        ObjectClass::Handle => "#ef6c00",
    }
}

/// Points on the primitive's surface, in the base frame, whose hull in any view is its outline:
/// a cylinder's two end circles, a box's eight corners.
fn outline(object: &SceneObject) -> Vec<Vector3<f64>> {
    let pose = object.primitive.pose;
    let local: Vec<Point3<f64>> = match object.primitive.shape {
        Shape::Cylinder { radius_m, height_m } => (0..CIRCLE_POINTS)
            .flat_map(|k| {
                let angle = k as f64 / CIRCLE_POINTS as f64 * std::f64::consts::TAU;
                let (x, y) = (radius_m * angle.cos(), radius_m * angle.sin());
                [
                    Point3::new(x, y, -height_m / 2.0),
                    Point3::new(x, y, height_m / 2.0),
                ]
            })
            .collect(),
        Shape::Box { size_m } => (0..8)
            .map(|corner| {
                let sign = |bit: usize| if corner >> bit & 1 == 1 { 0.5 } else { -0.5 };
                Point3::new(sign(0) * size_m.x, sign(1) * size_m.y, sign(2) * size_m.z)
            })
            .collect(),
    };
    local.iter().map(|point| (pose * point).coords).collect()
}

/// The convex hull (Andrew's monotone chain), counter-clockwise.
pub(super) fn convex_hull(mut points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(2 * points.len());
    for pass in [points.clone(), points.iter().rev().copied().collect()] {
        let start = hull.len();
        for point in pass {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], point) <= 0.0
            {
                hull.pop();
            }
            hull.push(point);
        }
        hull.pop();
    }
    hull
}
