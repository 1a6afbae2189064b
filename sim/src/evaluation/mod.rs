//! The ROVIS paper's illumination experiment (its Table I and Fig. 8) on the synthetic FRIEND
//! scene: every object of every layout reconstructed at each light level and colour
//! temperature, once with the open loop (each object's interval fixed from the 200 lx image,
//! as in the paper) and once with the closed loop, and the 3D errors against the exact ground
//! truth summarised.

use std::fmt::Write;

use nalgebra::Vector3;
use opencv::core::Rect;
use opencv::prelude::*;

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
                            errors: found.map(|(errors, _)| errors),
                            depth: found.map(|(_, depth)| depth),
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

/// A found object's [`Sample::errors`] and [`Sample::depth`].
type Found = ([f64; 4], (f64, f64));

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

/// One plotted level: illuminance, mean position error of the objects found (`None`: none
/// found), and whether any object was lost.
type PlotPoint = (f64, Option<f64>, bool);
/// One line of Fig. 8: a method at a colour temperature.
type Series = (Method, f64, Vec<PlotPoint>);

impl Experiment {
    /// Table I as Markdown: per method, max / mean / standard deviation of the errors in
    /// millimetres, the detection rate, and how often the depth error was within the claimed 2σ.
    pub fn table_markdown(&self) -> String {
        let mut table = String::from(
            "| method | statistic | \\|Xe\\| (mm) | \\|Ye\\| (mm) | \\|Ze\\| (mm) | \\|He/We\\| (mm) | detected | \\|Ze\\| ≤ 2σ |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n",
        );
        for summary in &self.summaries {
            for (name, values) in [
                ("max", summary.max),
                ("mean", summary.mean),
                ("std", summary.std),
            ] {
                let _ = writeln!(
                    table,
                    "| {} | {name} | {:.2} | {:.2} | {:.2} | {:.2} | {}/{} | {:.0} % |",
                    summary.method.name(),
                    values[0] * 1e3,
                    values[1] * 1e3,
                    values[2] * 1e3,
                    values[3] * 1e3,
                    summary.detected,
                    summary.total,
                    summary.within_two_sigma * 1e2
                );
            }
        }
        table
    }

    /// The closed loop's depth by object class as Markdown: where the error comes from.
    pub fn depth_by_class_markdown(&self) -> String {
        let mut table = String::from(
            "| class | objects found | mean \\|Ze\\| (mm) | max \\|Ze\\| (mm) | mean Ze (mm) | mean σ (mm) |\n| --- | --- | --- | --- | --- | --- |\n",
        );
        for class in ObjectClass::ALL {
            let of_class: Vec<&Sample> = self
                .samples
                .iter()
                .filter(|sample| sample.method == Method::ClosedLoop && sample.class == class)
                .collect();
            let depths: Vec<(f64, f64)> =
                of_class.iter().filter_map(|sample| sample.depth).collect();
            if of_class.is_empty() {
                continue;
            }
            let count = depths.len().max(1) as f64;
            let _ = writeln!(
                table,
                "| {} | {}/{} | {:.2} | {:.2} | {:+.2} | {:.2} |",
                class.name(),
                depths.len(),
                of_class.len(),
                depths.iter().map(|(error, _)| error.abs()).sum::<f64>() / count * 1e3,
                depths
                    .iter()
                    .map(|(error, _)| error.abs())
                    .fold(0.0, f64::max)
                    * 1e3,
                depths.iter().map(|(error, _)| error).sum::<f64>() / count * 1e3,
                depths.iter().map(|(_, sigma)| sigma).sum::<f64>() / count * 1e3,
            );
        }
        table
    }

    /// Fig. 8 as SVG: the mean position error (over the objects found) against illuminance,
    /// both methods, both colour temperatures; levels where a method lost an object are marked.
    pub fn plot_svg(&self) -> String {
        const WIDTH: f64 = 720.0;
        const HEIGHT: f64 = 340.0;
        const MARGIN: f64 = 64.0;
        let mut levels: Vec<f64> = self.samples.iter().map(|sample| sample.lux).collect();
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        let mut temperatures: Vec<f64> = self.samples.iter().map(|sample| sample.kelvin).collect();
        temperatures.sort_by(f64::total_cmp);
        temperatures.dedup();
        let series: Vec<Series> = [Method::OpenLoop, Method::ClosedLoop]
            .into_iter()
            .flat_map(|method| temperatures.iter().map(move |kelvin| (method, *kelvin)))
            .map(|(method, kelvin)| {
                let points = levels
                    .iter()
                    .map(|lux| {
                        let here: Vec<&Sample> = self
                            .samples
                            .iter()
                            .filter(|sample| {
                                sample.method == method
                                    && sample.kelvin == kelvin
                                    && sample.lux == *lux
                            })
                            .collect();
                        let found: Vec<f64> = here
                            .iter()
                            .filter_map(|sample| sample.errors)
                            .map(|errors| {
                                (errors[0].powi(2) + errors[1].powi(2) + errors[2].powi(2)).sqrt()
                            })
                            .collect();
                        let lost = found.len() < here.len();
                        let mean = (!found.is_empty())
                            .then(|| found.iter().sum::<f64>() / found.len() as f64);
                        (*lux, mean, lost)
                    })
                    .collect();
                (method, kelvin, points)
            })
            .collect();
        let top = series
            .iter()
            .flat_map(|(_, _, points)| points.iter().filter_map(|point| point.1))
            .fold(0.005_f64, f64::max)
            * 1e3;
        let (first, last) = (
            levels.first().copied().unwrap_or(0.0),
            levels.last().copied().unwrap_or(1.0),
        );
        let x =
            |lux: f64| MARGIN + (lux - first) / (last - first).max(1.0) * (WIDTH - 2.0 * MARGIN);
        let y = |millimetres: f64| HEIGHT - MARGIN - millimetres / top * (HEIGHT - 2.0 * MARGIN);
        let mut svg = String::new();
        let _ = write!(
            svg,
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="sans-serif" font-size="11"><rect width="100%" height="100%" fill="white"/>"##
        );
        let _ = write!(
            svg,
            r##"<text x="{MARGIN}" y="20" font-size="13">Mean 3D position error against illuminance (x marks a level where objects were lost)</text>"##
        );
        let _ = write!(
            svg,
            r##"<path d="M{MARGIN} {MARGIN} V{0} H{1}" stroke="black" fill="none"/>"##,
            HEIGHT - MARGIN,
            WIDTH - MARGIN
        );
        for lux in &levels {
            let _ = write!(
                svg,
                r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{lux}</text>"##,
                x(*lux),
                HEIGHT - MARGIN + 15.0
            );
        }
        let _ = write!(
            svg,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">illuminance (lx)</text><text x="{:.1}" y="{:.1}" text-anchor="end">{top:.1} mm</text><text x="{:.1}" y="{:.1}" text-anchor="end">0</text>"##,
            WIDTH / 2.0,
            HEIGHT - 10.0,
            MARGIN - 4.0,
            y(top) + 4.0,
            MARGIN - 4.0,
            y(0.0) + 4.0
        );
        for (index, (method, kelvin, points)) in series.iter().enumerate() {
            let colour = match (method, *kelvin < 4000.0) {
                (Method::ClosedLoop, true) => "#c0392b",
                (Method::ClosedLoop, false) => "#1f5fbf",
                (Method::OpenLoop, true) => "#e67e22",
                (Method::OpenLoop, false) => "#16a085",
            };
            let dash = if *method == Method::OpenLoop {
                r#" stroke-dasharray="5 3""#
            } else {
                ""
            };
            let line: Vec<String> = points
                .iter()
                .filter_map(|(lux, mean, _)| {
                    mean.map(|mean| format!("{:.1},{:.1}", x(*lux), y(mean * 1e3)))
                })
                .collect();
            let _ = write!(
                svg,
                r##"<polyline class="series" points="{}" stroke="{colour}" stroke-width="1.5" fill="none"{dash}/>"##,
                line.join(" ")
            );
            for (lux, mean, lost) in points {
                if *lost {
                    let (cx, cy) = (x(*lux), y(mean.map_or(top, |mean| mean * 1e3)));
                    let _ = write!(
                        svg,
                        r##"<text class="lost" x="{cx:.1}" y="{:.1}" fill="{colour}" text-anchor="middle" font-size="14">x</text>"##,
                        cy + 5.0
                    );
                }
            }
            let _ = write!(
                svg,
                r##"<text x="{:.1}" y="{:.1}" fill="{colour}">{} {kelvin} K</text>"##,
                WIDTH - MARGIN - 150.0,
                MARGIN + 14.0 * index as f64,
                method.name()
            );
        }
        svg.push_str("</svg>");
        svg
    }
}

#[cfg(test)]
mod tests;
