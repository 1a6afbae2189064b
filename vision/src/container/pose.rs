//! The marker's pose in a calibrated eye and, from it, the container's box.
//!
//! The marker frame has its origin at the marker's centre, x along the model image's columns,
//! y along its rows and z into the marker (away from a viewer who can read it), so a container
//! behind a marker fixed on its back wall has its box at negative z.

use nalgebra::{Point2, Rotation3, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2d, Point3d, Vector};

use super::marker::{Detection, MarkerModel};
use crate::VisionError;
use crate::container::box_roi::{BoxPose, MAX_BOX_SIZE_M, rotation_from_rodrigues};
use crate::stereo::camera_model::{PinholeIntrinsics, from_opencv, to_opencv};

/// A container as the World Model knows it: its marker's physical size and its box in the
/// marker's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContainerGeometry {
    pub marker_width_m: f64,
    pub marker_height_m: f64,
    pub box_in_marker: BoxPose,
}

/// Where the marker is in the eye's optical frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerPose {
    /// Marker frame to eye frame.
    pub rotation: Rotation3<f64>,
    /// The marker's centre in the eye frame, metres.
    pub translation: Vector3<f64>,
    /// RMS distance between the inliers and their reprojection with this pose, pixels.
    pub reprojection_rms_px: f64,
    /// Points the pose was refined with (the detection's refined grid, or its inliers).
    pub points: usize,
}

impl ContainerGeometry {
    /// Refuses sizes no marker or container has, and boxes that do not describe a box.
    pub fn validated(self) -> Result<Self, VisionError> {
        for (name, side) in [
            ("marker_width_m", self.marker_width_m),
            ("marker_height_m", self.marker_height_m),
        ] {
            if !(side > 0.0 && side <= MAX_BOX_SIZE_M) {
                return Err(VisionError::out_of_range(
                    name,
                    side,
                    format!("(0, {MAX_BOX_SIZE_M}] metres"),
                ));
            }
        }
        self.box_in_marker.check()?;
        Ok(self)
    }

    /// A model pixel's point on the marker plane (z = 0), metres.
    fn marker_point(&self, model: &MarkerModel, pixel: &Point2<f64>) -> Vector3<f64> {
        let (width, height) = (f64::from(model.width()), f64::from(model.height()));
        Vector3::new(
            ((pixel.x + 0.5) / width - 0.5) * self.marker_width_m,
            ((pixel.y + 0.5) / height - 0.5) * self.marker_height_m,
            0.0,
        )
    }

    /// The marker's pose: solvePnP (IPPE, for planar targets) on the four corners the
    /// homography puts in the frame, then Levenberg–Marquardt over the refined correspondences
    /// (or the inliers) through the eye's distortion model, which the homography ignores.
    pub fn marker_pose(
        &self,
        model: &MarkerModel,
        detection: &Detection,
        intrinsics: &PinholeIntrinsics,
    ) -> Result<MarkerPose, VisionError> {
        let to_cv3 = |point: Vector3<f64>| Point3d::new(point.x, point.y, point.z);
        let to_cv2 = |point: &Point2<f64>| Point2d::new(point.x, point.y);
        let corner_points: Vector<Point3d> = model
            .corners()
            .iter()
            .map(|corner| to_cv3(self.marker_point(model, corner)))
            .collect();
        let corner_pixels: Vector<Point2d> = detection.corners.iter().map(to_cv2).collect();
        let camera = to_opencv(&intrinsics.camera_matrix())?;
        let distortion = Mat::from_slice(&intrinsics.distortion)?;
        let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
        calib3d::solve_pnp(
            &corner_points,
            &corner_pixels,
            &camera,
            &distortion,
            &mut rvec,
            &mut tvec,
            false,
            calib3d::SOLVEPNP_IPPE,
        )?;
        let correspondences = if detection.refined.is_empty() {
            &detection.inliers
        } else {
            &detection.refined
        };
        let object: Vector<Point3d> = correspondences
            .iter()
            .map(|(model_pixel, _)| to_cv3(self.marker_point(model, model_pixel)))
            .collect();
        let image: Vector<Point2d> = correspondences
            .iter()
            .map(|(_, frame_pixel)| to_cv2(frame_pixel))
            .collect();
        calib3d::solve_pnp_refine_lm_def(
            &object,
            &image,
            &camera,
            &distortion,
            &mut rvec,
            &mut tvec,
        )?;
        let rotation = rotation_from_rodrigues(&from_opencv::<3, 1>(&rvec)?);
        let translation = from_opencv::<3, 1>(&tvec)?;
        let squared: f64 = correspondences
            .iter()
            .map(|(model_pixel, frame_pixel)| {
                let in_eye = rotation * self.marker_point(model, model_pixel) + translation;
                intrinsics
                    .project(&in_eye)
                    .map_or(f64::INFINITY, |projected| {
                        (projected - frame_pixel).norm_squared()
                    })
            })
            .sum();
        let points = correspondences.len();
        Ok(MarkerPose {
            rotation,
            translation,
            reprojection_rms_px: (squared / points.max(1) as f64).sqrt(),
            points,
        })
    }

    /// The container's box in the eye frame the marker's pose is given in.
    pub fn box_in_eye(&self, pose: &MarkerPose) -> BoxPose {
        let local = &self.box_in_marker;
        BoxPose {
            center_m: pose.rotation * local.center_m + pose.translation,
            rotation: (pose.rotation * rotation_from_rodrigues(&local.rotation)).scaled_axis(),
            size_m: local.size_m,
        }
    }
}
