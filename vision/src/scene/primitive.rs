//! An object's collision primitive, in MoveIt's conventions (`shape_msgs/SolidPrimitive`): a
//! cylinder along its own z axis, a box with its edges along its axes, both centred on their
//! pose, so a planner can take them as they come.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::frames::UncertainTransform;
use crate::segment::ObjectClass;
use crate::stereo::camera_model::PinholeIntrinsics;
use crate::stereo::reconstruct::ReconstructedObject;

/// The shape, sized in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A bottle or a glass: upright, its z axis from the bottom to the top.
    Cylinder { radius_m: f64, height_m: f64 },
    /// A handle's bar (x along the bar) or a container (its own axes).
    Box { size_m: Vector3<f64> },
}

impl Shape {
    /// How close two objects of this shape can stand: any two observations whose reference
    /// points are nearer than this are the same object, whatever their covariances say (two
    /// bottles touching are a diameter apart; two bars a bar's thickness).
    pub fn exclusion_radius_m(&self) -> f64 {
        match self {
            Shape::Cylinder { radius_m, .. } => *radius_m,
            Shape::Box { size_m } => 0.5 * size_m.min(),
        }
    }
}

/// A shape placed in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    pub shape: Shape,
    /// `base_T_primitive`: its centre and axes.
    pub pose: Isometry3<f64>,
}

/// Objects thinner than this in an image are not sized from it (a segmentation sliver).
const MIN_EXTENT_M: f64 = 0.002;

/// The primitive of a reconstructed object, from its feature points (a bottle's top neck and
/// bottom give its axis and height, a handle's ends its bar) and its left box's width at the
/// object's depth (a bottle's diameter, a bar's thickness). `None` when the points that place
/// it are missing.
pub fn of_reconstructed(
    object: &ReconstructedObject,
    left: &PinholeIntrinsics,
    base_t_camera: &UncertainTransform,
) -> Option<Primitive> {
    let named = |name: &str| {
        object
            .points
            .iter()
            .find(|point| point.name == name)
            .map(|point| {
                base_t_camera
                    .transform
                    .transform_point(&point.position_m.into())
                    .coords
            })
    };
    let depth = object.position_m.z;
    let bbox = object.left.object.bbox;
    let across = |pixels: i32, focal: f64| (f64::from(pixels) * depth / focal).max(MIN_EXTENT_M);
    let (a, b, shape) = match object.class {
        ObjectClass::Bottle | ObjectClass::Glass => {
            let (bottom, top) = (named("bottom")?, named("top_neck")?);
            let shape = Shape::Cylinder {
                radius_m: 0.5 * across(bbox.width, left.fx),
                height_m: (top - bottom).norm().max(MIN_EXTENT_M),
            };
            (bottom, top, shape)
        }
        ObjectClass::Handle => {
            let (left_end, right_end) = (named("left_end")?, named("right_end")?);
            let thickness = across(bbox.height, left.fy);
            let shape = Shape::Box {
                size_m: Vector3::new(
                    (right_end - left_end).norm().max(MIN_EXTENT_M),
                    thickness,
                    thickness,
                ),
            };
            (left_end, right_end, shape)
        }
    };
    // The primitive's own axis (z of a cylinder, x of a bar) along a → b.
    let along = match shape {
        Shape::Cylinder { .. } => Vector3::z(),
        Shape::Box { .. } => Vector3::x(),
    };
    let rotation = UnitQuaternion::rotation_between(&along, &(b - a)).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
    });
    let centre = 0.5 * (a + b);
    Some(Primitive {
        shape,
        pose: Isometry3::from_parts(Translation3::from(centre), rotation),
    })
}
