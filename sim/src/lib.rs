//! A synthetic Bumblebee-like stereo camera looking into a FRIEND-like fridge.
//!
//! It exists so that the whole service works and can be tested with no hardware: the scene has
//! uniformly coloured bottles and a meal-tray handle with exactly known 3D feature points, the
//! camera has an exact calibration, and illumination (illuminance and colour temperature) is a
//! parameter, so the ROVIS claim "robust from 15 lx to 570 lx" can be checked against ground truth.
//! Frames are deterministic for a given seed and frame index.

mod camera;
pub mod evaluation;
pub mod hand_eye;
pub mod headlamp;
mod label;
mod layout;
pub mod pan_tilt;
mod raster;
pub mod references;
mod scene;
pub mod sensor;
mod texture;

use nalgebra::{Point2, Vector3};
use opencv::core::{Mat, Rect};

pub use camera::SyntheticStereoCamera;
pub use label::{fridge_geometry, fridge_label};
pub use layout::{
    EVALUATION_LAYOUTS, Layout, Mount, Shading, Standing, TUNING_LAYOUTS, Tray,
    VARIED_EVALUATION_LAYOUTS, VARIED_TUNING_LAYOUTS,
};
pub use sensor::{FULL_SCALE_LUX, auto_white_balance, illuminant_gains};
pub use texture::draw_random_shapes;

pub use self::sensor::Sensor;
use rovis_vision::VisionError;
use rovis_vision::container::MarkerPose;
use rovis_vision::container::box_roi::BoxPose;
use rovis_vision::pan_tilt::PanTilt;
use rovis_vision::segment::ObjectClass;
use rovis_vision::stereo::camera_model::PinholeIntrinsics;

/// The head straight ahead, looking 15° down into the fridge: the pose every figure of the
/// illumination experiment and the shipped references is rendered at.
pub const FRIDGE_VIEW: PanTilt = PanTilt {
    pan_deg: 0.0,
    tilt_deg: 15.0,
};

/// Linear reflectance of a surface per channel, 0..1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflectance {
    pub blue: f64,
    pub green: f64,
    pub red: f64,
}

impl Reflectance {
    pub const fn new(blue: f64, green: f64, red: f64) -> Self {
        Self { blue, green, red }
    }
}

/// The light falling on the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Illumination {
    pub illuminance_lux: f64,
    pub color_temperature_k: f64,
}

impl Illumination {
    /// Office light, the bright end of the ROVIS paper's experiment.
    pub const OFFICE: Self = Self {
        illuminance_lux: 570.0,
        color_temperature_k: 4000.0,
    };
    /// Candle light, the dark end of the ROVIS paper's experiment.
    pub const CANDLE: Self = Self {
        illuminance_lux: 15.0,
        color_temperature_k: 1900.0,
    };

    /// Checks the ranges the sensor model is meant for.
    pub fn validated(self) -> Result<Self, VisionError> {
        if !(1.0..=100_000.0).contains(&self.illuminance_lux) {
            return Err(VisionError::out_of_range(
                "illuminance_lux",
                self.illuminance_lux,
                "1 to 100000 lux",
            ));
        }
        if !(1000.0..=20_000.0).contains(&self.color_temperature_k) {
            return Err(VisionError::out_of_range(
                "color_temperature_k",
                self.color_temperature_k,
                "1000 to 20000 K",
            ));
        }
        Ok(self)
    }
}

/// Optics and resolution of the simulated stereo camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRig {
    pub width: u32,
    pub height: u32,
    pub focal_px: f64,
    pub baseline_m: f64,
    /// Samples per pixel along each axis; 2 gives 4 samples per pixel.
    pub supersampling: u32,
}

impl Default for StereoRig {
    /// A Point Grey Bumblebee2-like camera: 1024x768 per eye, 12 cm baseline, about 65° field of view.
    fn default() -> Self {
        Self {
            width: 1024,
            height: 768,
            focal_px: 800.0,
            baseline_m: 0.12,
            supersampling: 2,
        }
    }
}

impl StereoRig {
    fn validated(self) -> Result<Self, VisionError> {
        if !(16..=8192).contains(&self.width) || !(16..=8192).contains(&self.height) {
            return Err(VisionError::out_of_range(
                "width/height",
                f64::from(self.width.max(self.height)),
                "16 to 8192 pixels",
            ));
        }
        if !(self.focal_px > 1.0 && self.focal_px < 100_000.0) {
            return Err(VisionError::out_of_range(
                "focal_px",
                self.focal_px,
                "1 to 100000 pixels",
            ));
        }
        if !(self.baseline_m > 0.001 && self.baseline_m < 10.0) {
            return Err(VisionError::out_of_range(
                "baseline_m",
                self.baseline_m,
                "0.001 to 10 metres",
            ));
        }
        if !(1..=4).contains(&self.supersampling) {
            return Err(VisionError::out_of_range(
                "supersampling",
                f64::from(self.supersampling),
                "1 to 4",
            ));
        }
        Ok(self)
    }

    /// One eye's exact pinhole model (both eyes are alike).
    pub fn eye(&self) -> PinholeIntrinsics {
        PinholeIntrinsics::centred(self.width, self.height, self.focal_px)
    }
}

/// Both eyes of one synthetic capture, 8-bit BGR.
#[derive(Debug)]
pub struct StereoPair {
    pub left: Mat,
    pub right: Mat,
}

/// A named point of an object with its projections.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruthPoint {
    pub name: &'static str,
    /// In the left eye's optical frame, metres.
    pub position_m: Vector3<f64>,
    pub left_px: Option<Point2<f64>>,
    pub right_px: Option<Point2<f64>>,
}

/// What is exactly known about one object of the scene, as the left eye sees it now.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruthObject {
    pub name: &'static str,
    pub class: ObjectClass,
    /// A bottle's top-neck point (centre of its top), a handle's middle; left eye frame, metres.
    pub position_m: Vector3<f64>,
    pub height_m: f64,
    pub width_m: f64,
    pub points: Vec<GroundTruthPoint>,
    /// Bounding box of the projected silhouette in the left image, clipped to it; `None` when
    /// the object is out of view. Occlusion is not taken into account (the scene has none at
    /// the default pose).
    pub left_bbox: Option<Rect>,
    /// OpenCV hue (0..179) of the object's colour under neutral light.
    pub hue: u8,
}

/// What is exactly known about a container of the scene, as the left eye sees it now.
#[derive(Debug, Clone, PartialEq)]
pub struct ContainerTruth {
    pub name: &'static str,
    /// The marker's pose in the left eye's optical frame.
    pub marker: MarkerPose,
    /// The marker image's corners in the left image (top-left, top-right, bottom-right,
    /// bottom-left), `None` behind the camera.
    pub marker_corners_px: [Option<Point2<f64>>; 4],
    /// The container's box in the left eye's optical frame.
    pub box_pose: BoxPose,
}

#[cfg(test)]
mod tests;
