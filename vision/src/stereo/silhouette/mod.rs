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

use nalgebra::{Matrix3, Matrix3x4, Point2, Vector3};
use opencv::core::Mat;

use crate::segment::SegmentedObject;

mod bar;
mod edges;
mod fit;
mod standing;

pub(crate) use bar::fit_bar;
pub(crate) use standing::{Upright, fit_standing};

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

#[cfg(test)]
mod tests;
