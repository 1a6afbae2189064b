//! The FRIEND-like fridge scene: geometry of the fridge, two bottles and a meal tray with a handle.
//!
//! Coordinates are metres in the head frame: the frame of the left eye when the pan-tilt head is
//! at pan 0, tilt 0 (x right, y down, z forward). The head turns about the left eye's centre.

use nalgebra::{Rotation3, Vector3};

use std::sync::Arc;

use opencv::core::Mat;

use super::layout::{Layout, Mount, Shading, Standing, Tray};
use super::{ObjectClass, Reflectance, label};
use rovis_vision::VisionError;
use rovis_vision::container::ContainerGeometry;

/// Number of points on each ring of a solid of revolution: enough that the polygonal silhouette
/// of a 4 cm bottle at 1 m deviates from the true circle by far less than a pixel.
const RING_POINTS: usize = 48;

/// Something drawn into the image.
#[derive(Debug, Clone)]
pub(crate) enum Primitive {
    /// A planar convex polygon, drawn only when its front side (`normal`) faces the camera.
    Face {
        corners: Vec<Vector3<f64>>,
        normal: Vector3<f64>,
        reflectance: Reflectance,
    },
    /// A planar image (linear reflectance, CV_32FC3) stretched over four corners: the image's
    /// top-left, top-right, bottom-right and bottom-left. Drawn only when its front faces the
    /// camera and it lies wholly in front of the eye.
    Texture {
        corners: [Vector3<f64>; 4],
        normal: Vector3<f64>,
        image: Arc<Mat>,
    },
    /// A solid of revolution: rings of `profile` (distance along `axis` from `base`, radius).
    /// Its silhouette is the union of the convex hulls of consecutive rings' projections, which
    /// is exact for the piecewise-conical surface the profile describes.
    Revolution {
        base: Vector3<f64>,
        axis: Vector3<f64>,
        profile: Vec<(f64, f64)>,
        reflectance: Reflectance,
    },
}

impl Primitive {
    /// A point inside the primitive, for painter's ordering within a layer.
    pub(crate) fn centroid(&self) -> Vector3<f64> {
        match self {
            Primitive::Face { corners, .. } => {
                corners.iter().sum::<Vector3<f64>>() / corners.len().max(1) as f64
            }
            Primitive::Texture { corners, .. } => corners.iter().sum::<Vector3<f64>>() / 4.0,
            Primitive::Revolution {
                base,
                axis,
                profile,
                ..
            } => {
                let length = profile.last().map_or(0.0, |(distance, _)| *distance);
                base + axis * (length / 2.0)
            }
        }
    }

    /// Points on the rings of a solid of revolution, ring by ring (empty for faces).
    pub(crate) fn rings(&self) -> Vec<Vec<Vector3<f64>>> {
        let Primitive::Revolution {
            base,
            axis,
            profile,
            ..
        } = self
        else {
            return Vec::new();
        };
        let helper = if axis.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let u = axis.cross(&helper).normalize();
        let w = axis.cross(&u);
        profile
            .iter()
            .map(|(distance, radius)| {
                let centre = base + axis * *distance;
                (0..RING_POINTS)
                    .map(|k| {
                        let angle = std::f64::consts::TAU * k as f64 / RING_POINTS as f64;
                        centre + (u * angle.cos() + w * angle.sin()) * *radius
                    })
                    .collect()
            })
            .collect()
    }
}

/// An object whose ground truth the scene knows.
#[derive(Debug, Clone)]
pub(crate) struct SceneObject {
    pub name: &'static str,
    pub class: ObjectClass,
    pub primitive: Primitive,
    /// Named feature points in the head frame.
    pub points: Vec<(&'static str, Vector3<f64>)>,
    pub height_m: f64,
    pub width_m: f64,
}

/// A container's marker: where the model image hangs in the scene.
#[derive(Debug, Clone)]
pub(crate) struct SceneMarker {
    pub container: &'static str,
    /// The image's corners in the head frame, in [`Primitive::Texture`] order.
    pub corners: [Vector3<f64>; 4],
    pub geometry: ContainerGeometry,
}

/// The scene as layers drawn in order; within a layer, far primitives are drawn first.
#[derive(Debug, Clone)]
pub(crate) struct Scene {
    pub background: Reflectance,
    pub shading: Shading,
    pub layers: Vec<Vec<Primitive>>,
    pub objects: Vec<SceneObject>,
    pub markers: Vec<SceneMarker>,
}

/// Height of the glass shelf's top surface below the camera (y is down).
pub(crate) const SHELF_Y: f64 = 0.20;
/// Floor of the lower compartment.
pub(crate) const FLOOR_Y: f64 = 0.50;
/// The fridge opening's plane and the back wall.
pub(crate) const FRONT_Z: f64 = 0.55;
pub(crate) const BACK_Z: f64 = 1.40;
pub(crate) const HALF_WIDTH: f64 = 0.36;
pub(crate) const CEILING_Y: f64 = -0.40;

/// The centre of the fridge's label on the back wall, just in front of the wall.
pub(crate) const LABEL_CENTER: Vector3<f64> = Vector3::new(0.0, -0.25, BACK_Z - 0.002);

/// The six faces of the axis-aligned box [min, max]. `inward` flips the normals so that the
/// inside of a cavity is what gets drawn.
fn box_faces(
    min: Vector3<f64>,
    max: Vector3<f64>,
    reflectance: Reflectance,
    inward: bool,
) -> Vec<Primitive> {
    let sign = if inward { -1.0 } else { 1.0 };
    let corner = |x: bool, y: bool, z: bool| {
        Vector3::new(
            if x { max.x } else { min.x },
            if y { max.y } else { min.y },
            if z { max.z } else { min.z },
        )
    };
    let face = |corners: [Vector3<f64>; 4], normal: Vector3<f64>| Primitive::Face {
        corners: corners.to_vec(),
        normal: normal * sign,
        reflectance,
    };
    vec![
        face(
            [
                corner(false, false, false),
                corner(true, false, false),
                corner(true, true, false),
                corner(false, true, false),
            ],
            -Vector3::z(),
        ),
        face(
            [
                corner(false, false, true),
                corner(true, false, true),
                corner(true, true, true),
                corner(false, true, true),
            ],
            Vector3::z(),
        ),
        face(
            [
                corner(false, false, false),
                corner(false, true, false),
                corner(false, true, true),
                corner(false, false, true),
            ],
            -Vector3::x(),
        ),
        face(
            [
                corner(true, false, false),
                corner(true, true, false),
                corner(true, true, true),
                corner(true, false, true),
            ],
            Vector3::x(),
        ),
        face(
            [
                corner(false, false, false),
                corner(true, false, false),
                corner(true, false, true),
                corner(false, false, true),
            ],
            -Vector3::y(),
        ),
        face(
            [
                corner(false, true, false),
                corner(true, true, false),
                corner(true, true, true),
                corner(false, true, true),
            ],
            Vector3::y(),
        ),
    ]
}

/// A bottle standing on the shelf: body, shoulder, neck; or a glass (a tumbler widening
/// upwards). Its points are the centre of its top opening (`top_neck`) and of its base.
fn standing(item: &Standing) -> SceneObject {
    let (neck_radius, shoulder) = (item.neck_radius, item.shoulder);
    let (height, radius) = (item.height, item.radius);
    let (class, profile, width) = match item.rim_radius {
        None => (
            ObjectClass::Bottle,
            vec![
                (0.0, radius * 0.94),
                (0.006, radius),
                (height * shoulder, radius),
                (height * (shoulder + 0.10), radius * 0.80),
                (height * (shoulder + 0.18), neck_radius * 1.25),
                (height * (shoulder + 0.22), neck_radius),
                (height, neck_radius),
            ],
            2.0 * radius,
        ),
        Some(rim) => (
            ObjectClass::Glass,
            vec![(0.0, radius * 0.95), (0.004, radius), (height, rim)],
            2.0 * rim,
        ),
    };
    let base = Vector3::new(item.x, SHELF_Y, item.z);
    let up = -Vector3::y();
    SceneObject {
        name: item.name,
        class,
        primitive: Primitive::Revolution {
            base,
            axis: up,
            profile,
            reflectance: item.colour,
        },
        points: vec![("top_neck", base + up * height), ("bottom", base)],
        height_m: height,
        width_m: width,
    }
}

/// The tray's turn about the vertical through the middle of its front edge.
fn tray_turn(tray: &Tray) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), -tray.yaw_deg.to_radians())
}

/// A meal-tray handle: a horizontal bar along the tray's front edge, above the tray or in
/// front of its face as `tray.mount` says.
fn handle(tray: &Tray) -> SceneObject {
    let radius = tray.handle_radius;
    let turn = tray_turn(tray);
    let tray_top_y = FLOOR_Y - tray.height;
    let front = Vector3::new(tray.front_x, tray_top_y, tray.front_z);
    let along = turn * Vector3::x();
    // In the tray's own frame: x along its front edge, y down, z back, from the front edge's
    // middle on its top.
    let offset = match tray.mount {
        Mount::Above { clearance, setback } => Vector3::new(0.0, -(clearance + radius), setback),
        Mount::Front { gap, height } => Vector3::new(0.0, tray.height - height, -(gap + radius)),
    };
    let middle = front + turn * offset;
    let length = tray.handle_length;
    let left_end = middle - along * (length / 2.0);
    SceneObject {
        name: "tray_handle",
        class: ObjectClass::Handle,
        primitive: Primitive::Revolution {
            base: left_end,
            axis: along,
            profile: vec![(0.0, radius), (length, radius)],
            reflectance: tray.handle_colour,
        },
        points: vec![
            ("middle", middle),
            ("left_end", left_end),
            ("right_end", left_end + along * length),
        ],
        height_m: 0.0,
        width_m: length,
    }
}

/// Faces turned by `turn` about `pivot`.
fn turned(faces: Vec<Primitive>, pivot: Vector3<f64>, turn: Rotation3<f64>) -> Vec<Primitive> {
    faces
        .into_iter()
        .map(|face| match face {
            Primitive::Face {
                corners,
                normal,
                reflectance,
            } => Primitive::Face {
                corners: corners
                    .iter()
                    .map(|corner| pivot + turn * (corner - pivot))
                    .collect(),
                normal: turn * normal,
                reflectance,
            },
            other => other,
        })
        .collect()
}

/// The FRIEND fridge: white cavity with a shelf, bottles (and a glass) on the shelf, and a
/// grey meal tray with a coloured handle on the floor of the lower compartment, placed as
/// `layout` says.
pub(crate) fn friend_fridge(layout: &Layout) -> Result<Scene, VisionError> {
    let white = Reflectance::new(0.72, 0.74, 0.74);
    let shelf_white = Reflectance::new(0.80, 0.82, 0.82);
    let room_wall = Reflectance::new(0.30, 0.36, 0.42);

    let tray_top_y = FLOOR_Y - layout.tray.height;
    let tray_handle = handle(&layout.tray);
    let on_shelf: Vec<SceneObject> = layout.standing.iter().map(standing).collect();

    let outer_body = box_faces(
        Vector3::new(-0.45, -0.55, FRONT_Z),
        Vector3::new(0.45, 0.90, FRONT_Z + 0.95),
        white,
        false,
    );
    let cavity = box_faces(
        Vector3::new(-HALF_WIDTH, CEILING_Y, FRONT_Z),
        Vector3::new(HALF_WIDTH, FLOOR_Y, BACK_Z),
        white,
        true,
    )
    .into_iter()
    // The cavity's front face is the opening itself: nothing to draw.
    .filter(|face| !matches!(face, Primitive::Face { normal, .. } if normal.z > 0.5))
    .collect();
    let front = Vector3::new(layout.tray.front_x, tray_top_y, layout.tray.front_z);
    let tray_faces = box_faces(
        front + Vector3::new(-0.17, 0.0, 0.0),
        front + Vector3::new(0.17, FLOOR_Y - tray_top_y, 0.26),
        layout.tray.body_colour,
        false,
    )
    .into_iter()
    .map(|face| match face {
        Primitive::Face {
            corners, normal, ..
        } if normal.z < -0.5 => Primitive::Face {
            corners,
            normal,
            reflectance: layout.tray.face_colour,
        },
        other => other,
    })
    .collect();
    let tray = turned(tray_faces, front, tray_turn(&layout.tray));
    let shelf = box_faces(
        Vector3::new(-HALF_WIDTH, SHELF_Y, FRONT_Z + 0.04),
        Vector3::new(HALF_WIDTH, SHELF_Y + 0.012, BACK_Z),
        shelf_white,
        false,
    );

    let (half_w, half_h) = (label::LABEL_WIDTH_M / 2.0, label::LABEL_HEIGHT_M / 2.0);
    let label_corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .map(|(x, y)| LABEL_CENTER + Vector3::new(x * half_w, y * half_h, 0.0));
    let label = Primitive::Texture {
        corners: label_corners,
        normal: -Vector3::z(),
        image: Arc::new(label::reflectance_texture(&label::fridge_label()?)?),
    };
    let markers = vec![SceneMarker {
        container: "fridge",
        corners: label_corners,
        geometry: label::fridge_geometry(),
    }];

    let layers = vec![
        outer_body,
        cavity,
        vec![label],
        tray.into_iter()
            .chain([tray_handle.primitive.clone()])
            .collect(),
        shelf,
        on_shelf
            .iter()
            .map(|object| object.primitive.clone())
            .collect(),
    ];
    let objects = on_shelf.into_iter().chain([tray_handle]).collect();
    Ok(Scene {
        background: room_wall,
        shading: layout.shading,
        layers,
        objects,
        markers,
    })
}
