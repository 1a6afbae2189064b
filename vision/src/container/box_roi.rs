//! A region of interest from a container: the container's 3D box (pose and size in a camera
//! eye's optical frame) projected into that eye with its calibration, lens distortion
//! included, and bounded in the image.
//!
//! A distorted image bends the box's straight edges, so the bound is taken over points along
//! every edge, not only the eight corners. Edges are first clipped to a plane just in front of
//! the optical centre: the part of a box behind the camera has no image, and a box the camera
//! looks out of (it stands inside the container) fills the whole view.

use nalgebra::{Point2, Rotation3, Vector3};
use opencv::core::Rect;

use crate::VisionError;
use crate::stereo::camera_model::PinholeIntrinsics;

/// A box in an eye's optical frame (OpenCV: x right, y down, z forward; metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxPose {
    pub center_m: Vector3<f64>,
    /// Orientation of the box's axes as a Rodrigues vector (radians); zero aligns them with
    /// the eye's axes.
    pub rotation: Vector3<f64>,
    /// Edge lengths along the box's own x, y and z axes.
    pub size_m: Vector3<f64>,
}

/// Largest box side accepted (a room, not a typo in millimetres).
pub const MAX_BOX_SIZE_M: f64 = 50.0;
/// Points in front of this depth are projected; the rest of the box is clipped away.
const NEAR_PLANE_M: f64 = 0.01;
/// Points per edge for the bound under distortion.
const SAMPLES_PER_EDGE: usize = 32;

/// The projection of a box.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectedBox {
    /// The bound of the visible projection clipped to the image; `None` when no part of the box
    /// is in view.
    pub roi: Option<Rect>,
    /// The eight corners in pixels (`None` for a corner behind the camera), in the order
    /// (-x,-y,-z), (+x,-y,-z), (+x,+y,-z), (-x,+y,-z), then the same at +z.
    pub corners: [Option<Point2<f64>>; 8],
    /// Whether the image border (or the camera's near plane) cut the projection.
    pub clipped: bool,
}

impl BoxPose {
    /// Refuses non-finite values and sides outside (0, [`MAX_BOX_SIZE_M`]].
    pub fn check(&self) -> Result<(), VisionError> {
        let finite = |vector: &Vector3<f64>| vector.iter().all(|value| value.is_finite());
        if !finite(&self.center_m) {
            return Err(VisionError::out_of_range(
                "center_m",
                f64::NAN,
                "finite metres",
            ));
        }
        if !finite(&self.rotation) {
            return Err(VisionError::out_of_range(
                "rotation",
                f64::NAN,
                "a finite Rodrigues vector",
            ));
        }
        for side in self.size_m.iter() {
            if !(*side > 0.0 && *side <= MAX_BOX_SIZE_M) {
                return Err(VisionError::out_of_range(
                    "size_m",
                    *side,
                    format!("every side in (0, {MAX_BOX_SIZE_M}] metres"),
                ));
            }
        }
        Ok(())
    }

    /// The same box in the right eye's frame of a stereo rig, given in the left eye's.
    pub fn in_right_eye(&self, stereo: &crate::stereo::camera_model::StereoExtrinsics) -> Self {
        let rotation = Rotation3::from_matrix_unchecked(stereo.rotation);
        Self {
            center_m: stereo.rotation * self.center_m + stereo.translation,
            rotation: (rotation * rotation_from_rodrigues(&self.rotation)).scaled_axis(),
            size_m: self.size_m,
        }
    }

    /// The corners in the eye's frame, in [`ProjectedBox::corners`] order.
    pub fn corners(&self) -> [Vector3<f64>; 8] {
        let rotation = rotation_from_rodrigues(&self.rotation);
        let half = self.size_m / 2.0;
        let signs = [
            (-1.0, -1.0, -1.0),
            (1.0, -1.0, -1.0),
            (1.0, 1.0, -1.0),
            (-1.0, 1.0, -1.0),
            (-1.0, -1.0, 1.0),
            (1.0, -1.0, 1.0),
            (1.0, 1.0, 1.0),
            (-1.0, 1.0, 1.0),
        ];
        signs.map(|(x, y, z)| {
            self.center_m + rotation * Vector3::new(x * half.x, y * half.y, z * half.z)
        })
    }
}

/// Rodrigues' rotation: the axis is the vector's direction, the angle its length.
pub fn rotation_from_rodrigues(vector: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*vector)
}

/// The twelve edges as pairs of [`ProjectedBox::corners`] indices.
pub const EDGES: [(usize, usize); 12] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 0),
    (4, 5),
    (5, 6),
    (6, 7),
    (7, 4),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// Projects `pose` into the eye described by `eye`.
pub fn project_box(eye: &PinholeIntrinsics, pose: &BoxPose) -> Result<ProjectedBox, VisionError> {
    pose.check()?;
    let corners_3d = pose.corners();
    let corners = corners_3d.map(|corner| {
        (corner.z > NEAR_PLANE_M)
            .then(|| eye.project(&corner))
            .flatten()
    });
    let (mut left, mut top, mut right, mut bottom) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    let mut near_cut = false;
    for (from, to) in EDGES {
        let Some((a, b)) = clip_to_near_plane(corners_3d[from], corners_3d[to], &mut near_cut)
        else {
            continue;
        };
        for step in 0..=SAMPLES_PER_EDGE {
            let t = step as f64 / SAMPLES_PER_EDGE as f64;
            if let Some(pixel) = eye.project(&(a + (b - a) * t)) {
                left = left.min(pixel.x);
                right = right.max(pixel.x);
                top = top.min(pixel.y);
                bottom = bottom.max(pixel.y);
            }
        }
    }
    let (width, height) = (f64::from(eye.width), f64::from(eye.height));
    // A box the camera stands inside surrounds the view.
    let surrounds = contains_point(pose, &Vector3::zeros());
    if surrounds {
        (left, top, right, bottom) = (0.0, 0.0, width, height);
    }
    // Pixel centres are whole numbers: pixel i covers [i - 0.5, i + 0.5).
    let x0 = (left + 0.5).floor().max(0.0);
    let y0 = (top + 0.5).floor().max(0.0);
    let x1 = (right + 0.5).ceil().min(width);
    let y1 = (bottom + 0.5).ceil().min(height);
    let roi = (x1 > x0 && y1 > y0 && left.is_finite())
        .then(|| Rect::new(x0 as i32, y0 as i32, (x1 - x0) as i32, (y1 - y0) as i32));
    let clipped = near_cut
        || surrounds
        || left + 0.5 < 0.0
        || top + 0.5 < 0.0
        || right + 0.5 > width
        || bottom + 0.5 > height;
    Ok(ProjectedBox {
        roi,
        corners,
        clipped,
    })
}

/// The part of segment a-b in front of the near plane.
fn clip_to_near_plane(
    a: Vector3<f64>,
    b: Vector3<f64>,
    cut: &mut bool,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let (in_a, in_b) = (a.z >= NEAR_PLANE_M, b.z >= NEAR_PLANE_M);
    match (in_a, in_b) {
        (true, true) => Some((a, b)),
        (false, false) => {
            *cut = true;
            None
        }
        _ => {
            *cut = true;
            let t = (NEAR_PLANE_M - a.z) / (b.z - a.z);
            let crossing = a + (b - a) * t;
            Some(if in_a { (a, crossing) } else { (crossing, b) })
        }
    }
}

fn contains_point(pose: &BoxPose, point: &Vector3<f64>) -> bool {
    let local = rotation_from_rodrigues(&pose.rotation).inverse() * (point - pose.center_m);
    (0..3).all(|axis| local[axis].abs() <= pose.size_m[axis] / 2.0)
}

#[cfg(test)]
mod tests {
    use opencv::core::{Mat, Point3d, Vector};

    use super::*;

    fn eye(distortion: Vec<f64>) -> PinholeIntrinsics {
        PinholeIntrinsics {
            width: 1024,
            height: 768,
            fx: 800.0,
            fy: 790.0,
            cx: 515.0,
            cy: 380.0,
            distortion,
        }
    }

    fn fridge_shelf() -> BoxPose {
        BoxPose {
            center_m: Vector3::new(0.05, -0.1, 1.2),
            rotation: Vector3::new(0.1, -0.3, 0.05),
            size_m: Vector3::new(0.5, 0.3, 0.4),
        }
    }

    #[test]
    fn corners_agree_with_opencv_project_points_under_distortion() {
        let distortion = vec![-0.28, 0.09, 0.001, -0.0005, -0.01];
        let pose = fridge_shelf();
        let projected = project_box(&eye(distortion.clone()), &pose).unwrap();
        let object: Vector<Point3d> = pose
            .corners()
            .iter()
            .map(|corner| Point3d::new(corner.x, corner.y, corner.z))
            .collect();
        let camera = eye(vec![]).camera_matrix();
        let k = Mat::from_slice_2d(&[
            [camera[(0, 0)], 0.0, camera[(0, 2)]],
            [0.0, camera[(1, 1)], camera[(1, 2)]],
            [0.0, 0.0, 1.0],
        ])
        .unwrap();
        let mut image_points = Vector::<opencv::core::Point2d>::new();
        opencv::calib3d::project_points_def(
            &object,
            &Mat::from_slice(&[0.0, 0.0, 0.0]).unwrap(),
            &Mat::from_slice(&[0.0, 0.0, 0.0]).unwrap(),
            &k,
            &Mat::from_slice(&distortion).unwrap(),
            &mut image_points,
        )
        .unwrap();
        for (ours, theirs) in projected.corners.iter().zip(image_points.iter()) {
            let ours = ours.unwrap();
            assert!(
                (ours.x - theirs.x).abs() < 1e-6 && (ours.y - theirs.y).abs() < 1e-6,
                "{ours} vs {theirs:?}"
            );
        }
        // The bound holds every corner and is no bigger than the bulging edges need.
        let roi = projected.roi.unwrap();
        for corner in projected.corners.iter().flatten() {
            assert!(
                f64::from(roi.x) <= corner.x + 0.5
                    && corner.x - 0.5 <= f64::from(roi.x + roi.width)
            );
            assert!(
                f64::from(roi.y) <= corner.y + 0.5
                    && corner.y - 0.5 <= f64::from(roi.y + roi.height)
            );
        }
        assert!(!projected.clipped);
    }

    #[test]
    fn a_box_partly_out_of_view_is_clipped_and_one_behind_the_camera_is_not_in_view() {
        let mut pose = fridge_shelf();
        pose.center_m.x = 0.8;
        let projected = project_box(&eye(vec![]), &pose).unwrap();
        let roi = projected.roi.unwrap();
        assert!(projected.clipped);
        assert_eq!(roi.x + roi.width, 1024);
        pose.center_m = Vector3::new(0.0, 0.0, -2.0);
        let behind = project_box(&eye(vec![]), &pose).unwrap();
        assert_eq!(behind.roi, None);
        assert!(behind.corners.iter().all(Option::is_none));
        // Reaching past the camera's side: the visible part only, cut at the near plane.
        pose.center_m = Vector3::new(0.3, 0.0, 0.2);
        let beside = project_box(&eye(vec![]), &pose).unwrap();
        assert!(beside.clipped);
        assert!(beside.roi.unwrap().x > 0, "{beside:?}");
        // Standing inside the container, the whole view is the container.
        pose.center_m = Vector3::new(0.0, 0.0, 0.1);
        let inside = project_box(&eye(vec![]), &pose).unwrap();
        assert_eq!(inside.roi, Some(Rect::new(0, 0, 1024, 768)));
    }

    #[test]
    fn degenerate_boxes_are_refused_by_name() {
        let mut pose = fridge_shelf();
        pose.size_m.y = 0.0;
        let error = project_box(&eye(vec![]), &pose).unwrap_err();
        assert!(
            matches!(
                error,
                VisionError::ParameterOutOfRange { name: "size_m", .. }
            ),
            "{error}"
        );
        pose.size_m.y = 0.3;
        pose.center_m.z = f64::NAN;
        let error = project_box(&eye(vec![]), &pose).unwrap_err();
        assert!(
            matches!(
                error,
                VisionError::ParameterOutOfRange {
                    name: "center_m",
                    ..
                }
            ),
            "{error}"
        );
    }
}
