//! The ROVIS paper's illumination experiment (its Table I and Fig. 8) on the synthetic FRIEND
//! scene: every object of every layout reconstructed at each light level and colour
//! temperature, once with the open loop (each object's interval fixed from the 200 lx image,
//! as in the paper) and once with the closed loop, and the 3D errors against the exact ground
//! truth summarised.

mod report;

use nalgebra::Vector3;
use opencv::core::Rect;
use opencv::prelude::*;
use rovis_vision::Cancel;
pub use rovis_vision::frames::CHI_SQUARED_3_95;
use rovis_vision::frames::UncertainPoint;

use crate::{
    GroundTruthObject, Illumination, Layout, ObjectClass, StereoPair, StereoRig,
    SyntheticStereoCamera,
};
use rovis_vision::VisionError;
use rovis_vision::segment::{
    DEFAULT_NOISE_DISTANCE, SegmentParams, ShapeClassifier, ThresholdMode, expand_within,
    references_with_tumbler, segment,
};
use rovis_vision::stereo::camera_model::CameraCalibration;
use rovis_vision::stereo::reconstruct::reconstruct;

/// The paper's illuminance levels.
pub const PAPER_LEVELS_LUX: [f64; 10] = [
    15.0, 30.0, 60.0, 100.0, 150.0, 200.0, 300.0, 400.0, 500.0, 570.0,
];
/// Artificial light (a bulb) and daylight.
pub const COLOUR_TEMPERATURES_K: [f64; 2] = [2800.0, 6500.0];
/// The level whose closed-loop intervals the open loop keeps.
pub const TUNING_LUX: f64 = 200.0;
/// Margin of each object's ROI around its ground-truth box.
const ROI_MARGIN_PX: i32 = 25;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    OpenLoop,
    ClosedLoop,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::OpenLoop => "open loop",
            Method::ClosedLoop => "closed loop",
        }
    }
}

/// One object at one light with one method.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The layout's seed; `None` for the fixed layout.
    pub layout: Option<u64>,
    pub lux: f64,
    pub kelvin: f64,
    pub object: &'static str,
    pub class: ObjectClass,
    pub method: Method,
    /// |X|, |Y|, |Z| error of the object's position and the |height or width| error, metres;
    /// `None` when the object was not reconstructed.
    pub errors: Option<[f64; 4]>,
    /// The depth's signed error (found minus true) and the standard error the reconstruction
    /// claimed for it, metres.
    pub depth: Option<(f64, f64)>,
    /// The true position's squared Mahalanobis distance under the position's claimed 3x3
    /// covariance: honest when 95 % stay within [`CHI_SQUARED_3_95`].
    pub mahalanobis_squared: Option<f64>,
}

/// Table I's row for one method.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub method: Method,
    pub detected: usize,
    pub total: usize,
    /// Over the detected samples: |Xe|, |Ye|, |Ze|, |He/We|.
    pub max: [f64; 4],
    pub mean: [f64; 4],
    pub std: [f64; 4],
    /// Share of the detected samples whose depth error is within twice the claimed σ.
    pub within_two_sigma: f64,
}

#[derive(Debug, Clone)]
pub struct Experiment {
    pub samples: Vec<Sample>,
    pub summaries: [Summary; 2],
}

/// Runs the experiment on every layout over `levels` and `temperatures`; `progress` hears of
/// each level.
pub fn illumination_experiment(
    layouts: &[Layout],
    levels: &[f64],
    temperatures: &[f64],
    seed: u64,
    mut progress: impl FnMut(&str),
) -> Result<Experiment, VisionError> {
    let classifier = ShapeClassifier::new(references_with_tumbler(), DEFAULT_NOISE_DISTANCE);
    let mut samples = Vec::new();
    let mut frame = 1;
    for layout in layouts {
        let place = layout.seed.map_or_else(
            || "the fixed layout".to_owned(),
            |seed| format!("layout {seed}"),
        );
        // One camera per layout: its clean render depends on the pose alone, so every light
        // costs only the sensor.
        let mut camera = SyntheticStereoCamera::with_layout(
            StereoRig::default(),
            Illumination::OFFICE,
            crate::FRIDGE_VIEW,
            seed,
            layout,
        )?;
        let truth = camera.ground_truth()?;
        for &kelvin in temperatures {
            let light = |lux: f64| Illumination {
                illuminance_lux: lux,
                color_temperature_k: kelvin,
            };
            camera.set_illumination(light(TUNING_LUX))?;
            let tuned = camera.render(frame)?;
            frame += 1;
            // Each object's ROI, and the interval the closed loop chose for it at 200 lx.
            let mut objects = Vec::new();
            for object in &truth {
                let Some(bbox) = object.left_bbox else {
                    continue;
                };
                let roi = expand_within(bbox, ROI_MARGIN_PX, tuned.left.cols(), tuned.left.rows());
                let found = segment(&tuned.left, roi, &SegmentParams::default())?;
                let interval = found
                    .candidates
                    .iter()
                    .max_by_key(|candidate| (candidate.object.bbox & bbox).area())
                    .map(|candidate| (candidate.object.start, candidate.object.width));
                objects.push((object, roi, interval));
            }
            for &lux in levels {
                camera.set_illumination(light(lux))?;
                let pair = camera.render(frame)?;
                frame += 1;
                let measured = Measured {
                    pair: &pair,
                    calibration: camera.calibration(),
                    classifier: &classifier,
                };
                for (object, roi, interval) in &objects {
                    for method in [Method::OpenLoop, Method::ClosedLoop] {
                        let mode = match (method, interval) {
                            (Method::ClosedLoop, _) => Some(ThresholdMode::ClosedLoop),
                            (Method::OpenLoop, Some((start, width))) => {
                                Some(ThresholdMode::OpenLoop {
                                    start: *start,
                                    width: *width,
                                })
                            }
                            (Method::OpenLoop, None) => None,
                        };
                        let found = match mode {
                            Some(mode) => measured.measure(object, *roi, mode)?,
                            None => None,
                        };
                        samples.push(Sample {
                            layout: layout.seed,
                            lux,
                            kelvin,
                            object: object.name,
                            class: object.class,
                            method,
                            errors: found.map(|(errors, _, _)| errors),
                            depth: found.map(|(_, depth, _)| depth),
                            mahalanobis_squared: found.map(|(_, _, distance)| distance),
                        });
                    }
                }
                progress(&format!("{place}: {lux} lx at {kelvin} K done"));
            }
        }
    }
    let summaries = [
        summarise(&samples, Method::OpenLoop),
        summarise(&samples, Method::ClosedLoop),
    ];
    Ok(Experiment { samples, summaries })
}

/// A found object's [`Sample::errors`], [`Sample::depth`] and
/// [`Sample::mahalanobis_squared`].
type Found = ([f64; 4], (f64, f64), f64);

/// One stereo pair and what it is reconstructed with.
struct Measured<'a> {
    pair: &'a StereoPair,
    calibration: &'a CameraCalibration,
    classifier: &'a ShapeClassifier,
}

impl Measured<'_> {
    /// Reconstructs `roi` in `mode` and compares the object found for `object` with its truth:
    /// the |X|, |Y|, |Z| and size errors, and the signed depth error with the σ claimed for it;
    /// `None` when the object was not found.
    fn measure(
        &self,
        object: &GroundTruthObject,
        roi: Rect,
        mode: ThresholdMode,
    ) -> Result<Option<Found>, VisionError> {
        let params = SegmentParams {
            mode,
            ..SegmentParams::default()
        };
        let result = reconstruct(
            &self.pair.left,
            &self.pair.right,
            self.calibration,
            roi,
            &params,
            self.classifier,
            &Cancel::never(),
        )?;
        let bbox = object.left_bbox.unwrap_or_default();
        // The most overlapping object of the class: a neighbour in front may overlap the
        // truth's box too, but less.
        let found = result
            .objects
            .iter()
            .filter(|found| found.class == object.class)
            .map(|found| ((found.left.object.bbox & bbox).area(), found))
            .filter(|(overlap, _)| overlap * 2 > bbox.area())
            .max_by_key(|(overlap, _)| *overlap)
            .map(|(_, found)| found);
        Ok(found.map(|found| {
            let position: Vector3<f64> = (found.position_m - object.position_m).abs();
            let size = match object.class {
                ObjectClass::Handle => found.width_m.map(|width| width - object.width_m),
                _ => found.height_m.map(|height| height - object.height_m),
            };
            (
                [
                    position.x,
                    position.y,
                    position.z,
                    size.map_or(f64::NAN, f64::abs),
                ],
                (
                    found.position_m.z - object.position_m.z,
                    found.depth_sigma_m,
                ),
                UncertainPoint {
                    position: found.position_m,
                    covariance: found.covariance,
                }
                .mahalanobis_squared(&object.position_m),
            )
        }))
    }
}

fn summarise(samples: &[Sample], method: Method) -> Summary {
    let of_method: Vec<&Sample> = samples
        .iter()
        .filter(|sample| sample.method == method)
        .collect();
    let errors: Vec<[f64; 4]> = of_method
        .iter()
        .filter_map(|sample| sample.errors)
        .collect();
    let column = |index: usize| -> Vec<f64> {
        errors
            .iter()
            .map(|row| row[index])
            .filter(|value| value.is_finite())
            .collect()
    };
    let mut max = [0.0; 4];
    let mut mean = [0.0; 4];
    let mut std = [0.0; 4];
    for index in 0..4 {
        let values = column(index);
        if values.is_empty() {
            continue;
        }
        let count = values.len() as f64;
        max[index] = values.iter().copied().fold(0.0, f64::max);
        mean[index] = values.iter().sum::<f64>() / count;
        std[index] = (values
            .iter()
            .map(|value| (value - mean[index]).powi(2))
            .sum::<f64>()
            / count)
            .sqrt();
    }
    let depths: Vec<(f64, f64)> = of_method.iter().filter_map(|sample| sample.depth).collect();
    let within_two_sigma = depths
        .iter()
        .filter(|(error, sigma)| error.abs() <= 2.0 * sigma)
        .count() as f64
        / depths.len().max(1) as f64;
    Summary {
        method,
        within_two_sigma,
        detected: errors.len(),
        total: of_method.len(),
        max,
        mean,
        std,
    }
}

#[cfg(test)]
mod tests;
