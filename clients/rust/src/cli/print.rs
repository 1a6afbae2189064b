//! Human-readable output (the default) and proto3 JSON (`--json`).

use std::path::Path;

use rovis_client::proto as pb;
use serde::Serialize;

/// With `--json` the value as proto3 JSON, else as `human` writes it for people.
pub fn show<T: Serialize>(json: bool, value: &T, human: impl FnOnce(&T)) -> anyhow::Result<()> {
    if json {
        print_json(value)
    } else {
        human(value);
        Ok(())
    }
}

pub fn print_json(value: &impl Serialize) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

pub fn print_devices(devices: &[pb::GenicamDevice]) {
    if devices.is_empty() {
        println!(
            "no GenICam device answered (check the network interface, MTU and firewall: GigE Vision discovery is UDP port 3956)"
        );
        return;
    }
    println!(
        "{:<26} {:<14} {:<18} {:<14} {:<16} {:<10}",
        "ID", "VENDOR", "MODEL", "SERIAL", "ADDRESS", "PROTOCOL"
    );
    for device in devices {
        println!(
            "{:<26} {:<14} {:<18} {:<14} {:<16} {:<10}",
            device.id, device.vendor, device.model, device.serial, device.address, device.protocol
        );
    }
}

pub fn print_features(features: &[pb::CameraFeature]) {
    println!(
        "{:<28} {:<11} {:<10} {:<20} ALLOWED",
        "NAME", "TYPE", "ACCESS", "VALUE"
    );
    let name = |text: &str, prefix: &str| text.trim_start_matches(prefix).to_lowercase();
    for feature in features {
        use pb::feature_value::Value;
        let value = match feature
            .value
            .as_ref()
            .and_then(|value| value.value.as_ref())
        {
            Some(Value::Integer(number)) => number.to_string(),
            Some(Value::Float(number)) => number.to_string(),
            Some(Value::Boolean(flag)) => flag.to_string(),
            Some(Value::Text(text)) => text.clone(),
            None => "-".into(),
        };
        let allowed = match &feature.range {
            Some(pb::camera_feature::Range::IntegerRange(range)) if range.increment > 1 => {
                format!("{}..={} step {}", range.min, range.max, range.increment)
            }
            Some(pb::camera_feature::Range::IntegerRange(range)) => {
                format!("{}..={}", range.min, range.max)
            }
            Some(pb::camera_feature::Range::FloatRange(range)) => {
                format!("{}..={}", range.min, range.max)
            }
            None => feature.entries.join(" | "),
        };
        println!(
            "{:<28} {:<11} {:<10} {:<20} {} {}",
            feature.name,
            name(feature.r#type().as_str_name(), "FEATURE_TYPE_"),
            name(feature.access().as_str_name(), "FEATURE_ACCESS_"),
            value,
            allowed,
            feature.unit
        );
    }
}

pub fn print_cameras(cameras: &[pb::CameraInfo]) {
    println!(
        "{:<14} {:<10} {:>9} {:<6} {:>6} {:<9} {:<6} {:<13} {:>9} {:>7}",
        "ID", "DRIVER", "SIZE", "EYES", "FPS", "PAN-TILT", "CALIB", "STATE", "FRAMES", "DROPPED"
    );
    for camera in cameras {
        let health = camera.health.clone().unwrap_or_default();
        let state = pb::CameraState::try_from(health.state)
            .map_or("?", |state| state.as_str_name())
            .trim_start_matches("CAMERA_STATE_")
            .to_lowercase();
        println!(
            "{:<14} {:<10} {:>9} {:<6} {:>6.1} {:<9} {:<6} {:<13} {:>9} {:>7}",
            camera.id,
            camera.driver,
            format!("{}x{}", camera.width, camera.height),
            if camera.eyes.len() > 1 {
                "stereo"
            } else {
                "mono"
            },
            camera.frame_rate_hz,
            if camera.has_pan_tilt { "yes" } else { "no" },
            if camera.has_calibration { "yes" } else { "no" },
            state,
            health.frames_captured,
            health.frames_dropped
        );
        if !health.last_error.is_empty() {
            println!("  last error: {}", health.last_error);
        }
    }
}

pub fn print_calibration(calibration: &pb::CameraCalibration) {
    println!(
        "source: {} (RMS reprojection error {:.3} px)",
        calibration.source, calibration.rms_reprojection_error_px
    );
    for (name, eye) in [("left", &calibration.left), ("right", &calibration.right)] {
        if let Some(eye) = eye {
            let k = &eye.camera_matrix;
            if k.len() == 9 {
                println!(
                    "{name}: {}x{} fx {:.2} fy {:.2} cx {:.2} cy {:.2} distortion {:?}",
                    eye.width, eye.height, k[0], k[4], k[2], k[5], eye.distortion
                );
            }
        }
    }
    if calibration.translation.len() == 3 {
        let t = &calibration.translation;
        let baseline = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        println!(
            "baseline {:.4} m, T = [{:.4}, {:.4}, {:.4}] m",
            baseline, t[0], t[1], t[2]
        );
    }
}

pub fn print_ground_truth(truth: &pb::GetGroundTruthResponse) {
    let illumination = truth.illumination.unwrap_or_default();
    let pose = truth.pan_tilt.unwrap_or_default();
    println!(
        "{} lx, {} K; head pan {}° tilt {}°",
        illumination.illuminance_lux, illumination.color_temperature_k, pose.pan_deg, pose.tilt_deg
    );
    println!(
        "{:<14} {:<8} {:>24} {:>9} {:>9} {:>4}",
        "OBJECT", "CLASS", "POSITION (mm, left eye)", "HEIGHT", "WIDTH", "HUE"
    );
    for object in &truth.objects {
        let class = pb::ObjectClass::try_from(object.object_class)
            .map_or("?", |class| class.as_str_name())
            .trim_start_matches("OBJECT_CLASS_")
            .to_lowercase();
        let position = object.position_m.unwrap_or_default();
        println!(
            "{:<14} {:<8} {:>24} {:>7.1}mm {:>7.1}mm {:>4}",
            object.name,
            class,
            format!(
                "{:.1}, {:.1}, {:.1}",
                position.x * 1000.0,
                position.y * 1000.0,
                position.z * 1000.0
            ),
            object.height_m * 1000.0,
            object.width_m * 1000.0,
            object.hue
        );
    }
}

pub fn print_segmentation(response: &pb::SegmentAndRecognizeResponse, overlay: Option<&Path>) {
    let roi = response.roi.unwrap_or_default();
    println!(
        "ROI {},{} {}x{} of a {}x{} image, interval width {}{}",
        roi.x,
        roi.y,
        roi.width,
        roi.height,
        response.image_width,
        response.image_height,
        response.width,
        if response.frame_sequence > 0 {
            format!(", frame {}", response.frame_sequence)
        } else {
            String::new()
        }
    );
    if response.dim_light {
        println!(
            "dim light: nothing was chromatic enough at the requested saturation floor, so the ROI's 5x5 mean was segmented at s_min {}",
            response.s_min
        );
    }
    if response.objects.is_empty() {
        println!("no objects");
    }
    println!(
        "{:<8} {:>5} {:>9} {:>7} {:>7} {:>20}  FEATURE POINTS",
        "CLASS", "CONF", "HUE", "I", "AREA", "BOX"
    );
    for object in &response.objects {
        let interval = object.hue_interval.unwrap_or_default();
        let bbox = object.bbox.unwrap_or_default();
        let points: Vec<String> = object
            .feature_points
            .iter()
            .map(|point| format!("{} ({:.1}, {:.1})", point.name, point.u, point.v))
            .collect();
        println!(
            "{:<8} {:>4.0}% {:>9} {:>7} {:>7} {:>20}  {}",
            object.class_name,
            object.confidence * 100.0,
            format!("{}..{}", interval.lo, interval.hi),
            object
                .uncertainty
                .map_or("-".to_owned(), |value| format!("{value:.3}")),
            object.area_px,
            format!("{},{} {}x{}", bbox.x, bbox.y, bbox.width, bbox.height),
            points.join(", ")
        );
    }
    if !response.curve.is_empty() {
        println!("uncertainty I(i) (bits; '-' = no object):");
        for row in response.curve.chunks(12) {
            let cells: Vec<String> = row
                .iter()
                .map(|point| {
                    format!(
                        "{:>3}:{:>6}",
                        point.increment,
                        point
                            .uncertainty
                            .map_or("-".to_owned(), |value| format!("{value:.2}"))
                    )
                })
                .collect();
            println!("  {}", cells.join(" "));
        }
    }
    if let Some(path) = overlay {
        println!("overlay written to {}", path.display());
    }
}

pub fn print_taught(response: &pb::TeachObjectClassResponse) {
    let example = response.example.clone().unwrap_or_default();
    let object = response.object.clone().unwrap_or_default();
    let bbox = object.bbox.unwrap_or_default();
    println!(
        "taught example {} of {} from the object at {},{} {}x{} (it was recognised as {} {:.0}%); {} example(s) of {} now",
        example.id,
        example.class_name,
        bbox.x,
        bbox.y,
        bbox.width,
        bbox.height,
        object.class_name,
        object.confidence * 100.0,
        response.examples_of_class,
        example.class_name
    );
}

pub fn print_examples(examples: &[pb::ObjectExample]) {
    println!(
        "{:>5} {:<8} {:>7} {:>7} {:>6} {:>6} {:>6}  NOTE",
        "ID", "CLASS", "HU1", "HU2", "ELONG", "FILL", "TAPER"
    );
    for example in examples {
        let hu = |index: usize| example.hu_moments.get(index).copied().unwrap_or(f64::NAN);
        println!(
            "{:>5} {:<8} {:>7.3} {:>7.3} {:>6.2} {:>6.2} {:>6}  {}",
            if example.built_in {
                "-".to_owned()
            } else {
                example.id.to_string()
            },
            example.class_name,
            hu(0),
            hu(1),
            example.elongation,
            example.fill,
            example
                .taper
                .map_or_else(|| "-".to_owned(), |taper| format!("{taper:.2}")),
            example.note
        );
    }
}

pub fn print_roi(response: &pb::DefineRoiResponse) {
    let roi = response.roi.unwrap_or_default();
    let detail = match (response.object_bbox, response.hue_interval) {
        (Some(object), Some(interval)) => format!(
            "object {},{} {}x{}, hue {}..{}",
            object.x, object.y, object.width, object.height, interval.lo, interval.hi
        ),
        _ => {
            let source = match &response.container_detection {
                Some(detection) => format!(
                    "container '{}' detected with {} inliers, {:.2} m away",
                    detection.container,
                    detection.inliers,
                    detection
                        .marker_position_m
                        .map_or(0.0, |p| (p.x * p.x + p.y * p.y + p.z * p.z).sqrt())
                ),
                None => "container box".to_owned(),
            };
            if response.clipped {
                format!("{source}, cut by the image border")
            } else {
                source
            }
        }
    };
    println!(
        "ROI {},{},{},{} ({detail})",
        roi.x, roi.y, roi.width, roi.height
    );
}

pub fn print_reconstruction(response: &pb::ReconstructResponse) {
    let millimetres = |point: &Option<pb::Point3>| {
        let point = point.unwrap_or_default();
        format!(
            "{:.1}, {:.1}, {:.1}",
            point.x * 1e3,
            point.y * 1e3,
            point.z * 1e3
        )
    };
    println!(
        "{:<8} {:>5} {:>28} {:>10} {:>8} {:>8}",
        "CLASS", "CONF", "POSITION (mm, left eye)", "SIZE", "σZ", "REPROJ"
    );
    for object in &response.objects {
        let size = if object.height_m > 0.0 {
            format!("h {:.1}mm", object.height_m * 1e3)
        } else if object.width_m > 0.0 {
            format!("w {:.1}mm", object.width_m * 1e3)
        } else {
            "-".to_owned()
        };
        println!(
            "{:<8} {:>4.0}% {:>28} {:>10} {:>6.1}mm {:>6.2}px",
            object.class_name,
            object.confidence * 100.0,
            millimetres(&object.position_m),
            size,
            object.depth_sigma_m * 1e3,
            object.reprojection_error_px
        );
    }
    if response.objects.is_empty() {
        println!("no objects");
    }
    match &response.base_t_camera {
        Some(base) => {
            println!(
                "in the {} frame (base_T_camera from {}):",
                base.parent_frame, base.child_frame
            );
            for object in &response.objects {
                // The largest axis of the covariance's diagonal: a reader's "± so much".
                let sigma = (0..3)
                    .map(|axis| object.base_covariance.get(axis * 4).copied().unwrap_or(0.0))
                    .fold(0.0, f64::max)
                    .sqrt();
                let scene = if object.scene_object_id.is_empty() {
                    String::new()
                } else {
                    format!("  scene object {}", object.scene_object_id)
                };
                println!(
                    "{:<8} {:>34} ± {:.1}mm (1σ){scene}",
                    object.class_name,
                    millimetres(&object.base_position_m),
                    sigma * 1e3
                );
            }
        }
        None if !response.base_frame_unavailable.is_empty() => {
            println!(
                "positions are in {}; no base frame: {}",
                response.camera_frame, response.base_frame_unavailable
            );
        }
        None => {}
    }
    for object in &response.unmatched {
        let bbox = object.left_bbox.unwrap_or_default();
        println!(
            "unmatched {} at {},{} {}x{}: {}",
            object.class_name, bbox.x, bbox.y, bbox.width, bbox.height, object.reason
        );
    }
}

/// Milliseconds since the Unix epoch as UTC "YYYY-MM-DD HH:MM:SS" (days to civil date after
/// H. Hinnant's `civil_from_days`), so the CLI needs no calendar crate.
pub fn utc_time(ms: i64) -> String {
    let seconds = ms.div_euclid(1000);
    let (days, of_day) = (seconds.div_euclid(86_400), seconds.rem_euclid(86_400));
    let shifted = days + 719_468;
    let era = shifted.div_euclid(146_097);
    let day_of_era = shifted.rem_euclid(146_097);
    let year_of_era =
        (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let month_index = (5 * day_of_year + 2) / 153;
    let day = day_of_year - (153 * month_index + 2) / 5 + 1;
    let month = if month_index < 10 {
        month_index + 3
    } else {
        month_index - 9
    };
    let year = year_of_era + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02}",
        of_day / 3600,
        of_day % 3600 / 60,
        of_day % 60
    )
}

/// The failed steps of a result with their reasons, for one line.
pub fn failures(result: &pb::InspectResponse) -> String {
    result
        .steps
        .iter()
        .filter(|step| !step.passed && step.decides)
        .map(|step| format!("{}: {}", step.name, step.reason))
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::utc_time;

    #[test]
    fn utc_time_counts_days_months_and_leap_years() {
        assert_eq!(utc_time(0), "1970-01-01 00:00:00");
        assert_eq!(utc_time(951_782_400_000), "2000-02-29 00:00:00");
        assert_eq!(utc_time(1_797_084_104_000), "2026-12-12 14:01:44");
        assert_eq!(utc_time(-1_000), "1969-12-31 23:59:59");
    }
}
