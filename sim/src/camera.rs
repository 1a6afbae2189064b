//! The synthetic stereo camera: the scene seen through the rig's two eyes from the head's
//! pose, with the sensor's light response, and the exact truth of what it shows.

use nalgebra::{Point2, Rotation3, Vector3};
use opencv::core::{CV_8UC3, Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;

use rovis_vision::VisionError;
use rovis_vision::container::MarkerPose;
use rovis_vision::pan_tilt::{PanTilt, PanTiltLimits};
use rovis_vision::stereo::camera_model::CameraCalibration;

use crate::raster::{self, EyePose};
use crate::scene::{self, Scene};
use crate::sensor::{FULL_SCALE_LUX, Sensor, auto_white_balance, illuminant_gains};
use crate::{
    ContainerTruth, GroundTruthObject, GroundTruthPoint, Illumination, Layout, Reflectance,
    StereoPair, StereoRig,
};

/// The clean (noise-free) reflectance images of both eyes for one head pose; re-rendered only
/// when the head moves, so a frame at a fixed pose costs just the sensor simulation.
#[derive(Debug)]
pub(crate) struct RenderCache {
    pan_tilt: PanTilt,
    pub(crate) left: Mat,
    right: Mat,
}

#[derive(Debug, Clone, Copy)]
enum Side {
    Left,
    Right,
}

/// One frame's sensor settings over the clean images: each eye is exposed from it alone.
struct Exposure<'a> {
    sensor: &'a Sensor,
    cache: &'a RenderCache,
    gains: Vector3<f64>,
    white_balance: Vector3<f64>,
    frame_seed: u64,
}

impl Exposure<'_> {
    /// Each eye's noise has its own seed, so exposing one eye alone gives the same pixels as
    /// exposing both.
    fn eye(&self, side: Side) -> Result<Mat, VisionError> {
        let (clean, seed) = match side {
            Side::Left => (&self.cache.left, self.frame_seed),
            Side::Right => (&self.cache.right, self.frame_seed ^ 0x5555),
        };
        self.sensor
            .expose(clean, self.gains, self.white_balance, seed)
    }
}

/// The synthetic stereo camera with its pan-tilt head and scene.
#[derive(Debug)]
pub struct SyntheticStereoCamera {
    rig: StereoRig,
    calibration: CameraCalibration,
    scene: Scene,
    sensor: Sensor,
    illumination: Illumination,
    pan_tilt: PanTilt,
    limits: PanTiltLimits,
    seed: u64,
    pub(crate) cache: Option<RenderCache>,
}

impl SyntheticStereoCamera {
    /// The camera looking at the fixed layout ([`Layout::fixed`]).
    pub fn new(
        rig: StereoRig,
        illumination: Illumination,
        pan_tilt: PanTilt,
        seed: u64,
    ) -> Result<Self, VisionError> {
        Self::with_layout(rig, illumination, pan_tilt, seed, &Layout::fixed())
    }

    /// The camera looking at the fridge as `layout` fills it.
    pub fn with_layout(
        rig: StereoRig,
        illumination: Illumination,
        pan_tilt: PanTilt,
        seed: u64,
        layout: &Layout,
    ) -> Result<Self, VisionError> {
        let rig = rig.validated()?;
        let limits = PanTiltLimits::SIMULATED_HEAD;
        Ok(Self {
            calibration: CameraCalibration::ideal_stereo(
                rig.eye(),
                rig.baseline_m,
                "synthetic (exact)",
            ),
            rig,
            scene: scene::friend_fridge(layout)?,
            sensor: Sensor::new(),
            illumination: illumination.validated()?,
            pan_tilt: limits.check(pan_tilt)?,
            limits,
            seed,
            cache: None,
        })
    }

    /// The exact calibration of the simulated rig (no distortion, already rectified).
    pub fn calibration(&self) -> &CameraCalibration {
        &self.calibration
    }

    pub fn rig(&self) -> StereoRig {
        self.rig
    }

    pub fn illumination(&self) -> Illumination {
        self.illumination
    }

    pub fn set_illumination(&mut self, illumination: Illumination) -> Result<(), VisionError> {
        self.illumination = illumination.validated()?;
        Ok(())
    }

    pub fn pan_tilt(&self) -> PanTilt {
        self.pan_tilt
    }

    pub fn pan_tilt_limits(&self) -> PanTiltLimits {
        self.limits
    }

    pub fn set_pan_tilt(&mut self, pose: PanTilt) -> Result<(), VisionError> {
        self.pan_tilt = self.limits.check(pose)?;
        Ok(())
    }

    /// Renders frame `frame_index`: the noise of each frame (and eye) is seeded from the camera's
    /// seed and the index, so the same index always gives the same pixels.
    pub fn render(&mut self, frame_index: u64) -> Result<StereoPair, VisionError> {
        let exposure = self.exposure(frame_index)?;
        let (left, right) = std::thread::scope(|scope| {
            let right = scope.spawn(|| exposure.eye(Side::Right));
            let left = exposure.eye(Side::Left);
            (left, right.join())
        });
        let right = right.map_err(|_| VisionError::UnsupportedImage {
            reason: "right-eye exposure panicked".into(),
        })?;
        Ok(StereoPair {
            left: left?,
            right: right?,
        })
    }

    /// The left eye of frame `frame_index` alone, the same pixels as [`Self::render`]'s left:
    /// half the cost, for readers of one eye.
    pub fn render_left(&mut self, frame_index: u64) -> Result<Mat, VisionError> {
        self.exposure(frame_index)?.eye(Side::Left)
    }

    fn exposure(&mut self, frame_index: u64) -> Result<Exposure<'_>, VisionError> {
        self.refresh_cache()?;
        let Some(cache) = self.cache.as_ref() else {
            return Err(VisionError::UnsupportedImage {
                reason: "render cache missing".into(),
            });
        };
        Ok(Exposure {
            sensor: &self.sensor,
            cache,
            gains: illuminant_gains(self.illumination.color_temperature_k)
                * (self.illumination.illuminance_lux / FULL_SCALE_LUX),
            white_balance: auto_white_balance(self.illumination.color_temperature_k),
            frame_seed: self.seed ^ frame_index.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        })
    }

    pub(crate) fn refresh_cache(&mut self) -> Result<(), VisionError> {
        if self
            .cache
            .as_ref()
            .is_some_and(|cache| cache.pan_tilt == self.pan_tilt)
        {
            return Ok(());
        }
        let (left_pose, right_pose) = self.eye_poses();
        let eye = self.rig.eye();
        let (scene, supersampling) = (&self.scene, self.rig.supersampling);
        let (left, right) = std::thread::scope(|scope| {
            let right =
                scope.spawn(|| raster::render_reflectance(scene, &eye, &right_pose, supersampling));
            let left = raster::render_reflectance(scene, &eye, &left_pose, supersampling);
            (left, right.join())
        });
        let right = right.map_err(|_| VisionError::UnsupportedImage {
            reason: "right-eye render panicked".into(),
        })?;
        self.cache = Some(RenderCache {
            pan_tilt: self.pan_tilt,
            left: left?,
            right: right?,
        });
        Ok(())
    }

    /// Poses of both eyes in the head frame ([`PanTilt::camera_to_head`]).
    fn eye_poses(&self) -> (EyePose, EyePose) {
        let camera_to_head = self.pan_tilt.camera_to_head();
        let head_to_camera = camera_to_head.inverse().into_inner();
        let left = EyePose {
            rotation: head_to_camera,
            centre: Vector3::zeros(),
        };
        let right = EyePose {
            rotation: head_to_camera,
            centre: camera_to_head * Vector3::new(self.rig.baseline_m, 0.0, 0.0),
        };
        (left, right)
    }

    /// The exact geometry of every object as the left eye sees it at the current head pose.
    pub fn ground_truth(&self) -> Result<Vec<GroundTruthObject>, VisionError> {
        let (left_pose, _) = self.eye_poses();
        self.scene
            .objects
            .iter()
            .map(|object| {
                let points: Vec<GroundTruthPoint> = object
                    .points
                    .iter()
                    .map(|(name, head_point)| {
                        let position_m = left_pose.to_eye(head_point);
                        GroundTruthPoint {
                            name,
                            position_m,
                            left_px: self.calibration.left.project(&position_m),
                            right_px: self.calibration.project_right(&position_m),
                        }
                    })
                    .collect();
                Ok(GroundTruthObject {
                    name: object.name,
                    class: object.class,
                    position_m: points
                        .first()
                        .map_or_else(Vector3::zeros, |point| point.position_m),
                    height_m: object.height_m,
                    width_m: object.width_m,
                    left_bbox: self.bounding_box(&object.primitive.rings(), &left_pose),
                    hue: hue_of(reflectance_of(&object.primitive)?)?,
                    points,
                })
            })
            .collect()
    }

    /// The exact pose of every container's marker and box as the left eye sees it now.
    pub fn container_truth(&self) -> Vec<ContainerTruth> {
        let (left_pose, _) = self.eye_poses();
        self.scene
            .markers
            .iter()
            .map(|marker| {
                let [top_left, top_right, _, bottom_left] = marker.corners;
                let x_axis = (top_right - top_left).normalize();
                let y_axis = (bottom_left - top_left).normalize();
                let in_head = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
                    x_axis,
                    y_axis,
                    x_axis.cross(&y_axis),
                ]));
                let centre = marker.corners.iter().sum::<Vector3<f64>>() / 4.0;
                let pose = MarkerPose {
                    rotation: Rotation3::from_matrix_unchecked(left_pose.rotation) * in_head,
                    translation: left_pose.to_eye(&centre),
                    reprojection_rms_px: 0.0,
                    points: 4,
                };
                ContainerTruth {
                    name: marker.container,
                    marker_corners_px: marker
                        .corners
                        .map(|corner| self.calibration.left.project(&left_pose.to_eye(&corner))),
                    box_pose: marker.geometry.box_in_eye(&pose),
                    marker: pose,
                }
            })
            .collect()
    }

    fn bounding_box(&self, rings: &[Vec<Vector3<f64>>], pose: &EyePose) -> Option<Rect> {
        let projected: Vec<Point2<f64>> = rings
            .iter()
            .flatten()
            .filter_map(|point| self.calibration.left.project(&pose.to_eye(point)))
            .collect();
        let (mut min_x, mut min_y, mut max_x, mut max_y) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for point in &projected {
            min_x = min_x.min(point.x);
            min_y = min_y.min(point.y);
            max_x = max_x.max(point.x);
            max_y = max_y.max(point.y);
        }
        let (width, height) = (f64::from(self.rig.width), f64::from(self.rig.height));
        let left = (min_x + 0.5).floor().max(0.0);
        let top = (min_y + 0.5).floor().max(0.0);
        let right = (max_x + 0.5).ceil().min(width);
        let bottom = (max_y + 0.5).ceil().min(height);
        if projected.is_empty() || right <= left || bottom <= top {
            return None;
        }
        Some(Rect::new(
            left as i32,
            top as i32,
            (right - left) as i32,
            (bottom - top) as i32,
        ))
    }
}

/// A primitive's colour; a texture's mean.
fn reflectance_of(primitive: &scene::Primitive) -> Result<Reflectance, VisionError> {
    Ok(match primitive {
        scene::Primitive::Face { reflectance, .. }
        | scene::Primitive::Revolution { reflectance, .. } => *reflectance,
        scene::Primitive::Texture { image, .. } => {
            let mean = opencv::core::mean(image.as_ref(), &opencv::core::no_array())?;
            Reflectance::new(mean[0], mean[1], mean[2])
        }
    })
}

/// OpenCV's hue of a reflectance seen under neutral light, through the same gamma as the sensor.
fn hue_of(reflectance: Reflectance) -> Result<u8, VisionError> {
    let encode = |linear: f64| (linear.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0).round();
    let pixel = Mat::new_rows_cols_with_default(
        1,
        1,
        CV_8UC3,
        opencv::core::Scalar::new(
            encode(reflectance.blue),
            encode(reflectance.green),
            encode(reflectance.red),
            0.0,
        ),
    )?;
    let mut hsv = Mat::default();
    imgproc::cvt_color(&pixel, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
    Ok(hsv.data_bytes()?[0])
}
