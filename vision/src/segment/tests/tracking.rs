//! The local search, width refinement and the tracker.

use opencv::core::{CV_8UC3, Mat, Rect, Scalar, Vec3b};
use opencv::imgproc;
use opencv::prelude::*;

use super::synthetic_frame_seeded;
use crate::segment::*;
use crate::sim::Illumination;

/// A grey image with a saturated patch whose hue runs from `hue_left` to `hue_right` across
/// its columns.
fn hue_ramp(patch: Rect, hue_left: f64, hue_right: f64) -> Mat {
    let mut hsv =
        Mat::new_rows_cols_with_default(120, 160, CV_8UC3, Scalar::new(0.0, 0.0, 128.0, 0.0))
            .unwrap();
    for column in 0..patch.width {
        let fraction = f64::from(column) / f64::from((patch.width - 1).max(1));
        let hue = (hue_left + fraction * (hue_right - hue_left)).round() as u8;
        for row in 0..patch.height {
            *hsv.at_2d_mut::<Vec3b>(patch.y + row, patch.x + column)
                .unwrap() = Vec3b::from([hue, 200, 200]);
        }
    }
    let mut bgr = Mat::default();
    imgproc::cvt_color(&hsv, &mut bgr, imgproc::COLOR_HSV2BGR, 0).unwrap();
    bgr
}

fn full(image: &Mat) -> Rect {
    Rect::new(0, 0, image.cols(), image.rows())
}

#[test]
fn the_local_search_walks_onto_the_object_and_reports_an_empty_start() {
    let patch = Rect::new(40, 30, 60, 50);
    let image = hue_ramp(patch, 58.0, 62.0);
    let statistics =
        HueStatistics::from_image(&image, full(&image), ChromaThresholds::default(), 20).unwrap();
    let limits = DescentLimits {
        widths: 20..=20,
        min_area_px: 50,
        max_iterations: 100,
    };
    // [61, 81] holds only the patch's highest hues: a ragged part of it.
    let optimum = descend(&statistics, 61, 20, &limits).unwrap();
    assert!(optimum.iterations > 0, "{optimum:?}");
    assert_eq!(optimum.width, 20);
    let curve = statistics.curve(20).unwrap();
    let best = curve
        .points
        .iter()
        .filter_map(|point| point.uncertainty)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(optimum.uncertainty, best, "{optimum:?}");
    assert!(interval_contains(optimum.start, 20, 58) && interval_contains(optimum.start, 20, 62));
    // An interval on the far side of the hue circle holds nothing: the lock is lost.
    assert_eq!(descend(&statistics, 140, 20, &limits), None);
}

#[test]
fn width_refinement_segments_an_object_whose_hues_spread_wider_than_the_width() {
    let patch = Rect::new(30, 30, 100, 60);
    let image = hue_ramp(patch, 40.0, 58.0);
    let largest = |refine_width: bool| {
        let params = SegmentParams {
            width: 10,
            refine_width,
            ..SegmentParams::default()
        };
        segment(&image, full(&image), &params)
            .unwrap()
            .candidates
            .iter()
            .map(|candidate| candidate.object.area_px)
            .max()
            .unwrap_or(0)
    };
    let area = patch.area() as f64;
    let fixed = f64::from(largest(false));
    let refined = f64::from(largest(true));
    assert!(fixed < 0.8 * area, "fixed width found {fixed} of {area}");
    assert!(
        refined > 0.95 * area,
        "refined width found {refined} of {area}"
    );
}

/// The ROI that holds all three objects of the synthetic scene.
fn scene_roi(truth: &[crate::sim::GroundTruthObject], image: &Mat) -> Rect {
    let union = truth
        .iter()
        .filter_map(|object| object.left_bbox)
        .reduce(|a, b| a | b)
        .unwrap();
    expand_within(union, 30, image.cols(), image.rows())
}

#[test]
fn objects_keep_their_ids_while_the_light_fades_from_office_to_candle() {
    let office = Illumination {
        illuminance_lux: 570.0,
        color_temperature_k: 6500.0,
    };
    let (first, truth) = synthetic_frame_seeded(office, 11);
    let roi = scene_roi(&truth, &first);
    let mut tracker = Tracker::new(
        roi,
        TrackerParams {
            resweep_every: 0,
            ..TrackerParams::default()
        },
    );
    let mut ids_of: std::collections::BTreeMap<&str, u32> = Default::default();
    let steps: u32 = 8;
    let mut locked_frames = 0;
    for step in 0..=steps {
        let fraction = f64::from(step) / f64::from(steps);
        let light = Illumination {
            // Geometric: equal ratios per frame, 570 lx down to 15 lx.
            illuminance_lux: 570.0 * (15.0f64 / 570.0).powf(fraction),
            color_temperature_k: 6500.0 + fraction * (2800.0 - 6500.0),
        };
        let (frame, _) = synthetic_frame_seeded(light, 11 + u64::from(step));
        let result = tracker.step(&frame).unwrap();
        assert_eq!(result.full_sweep, step == 0, "frame {step}: {result:?}");
        for object in &truth {
            let bbox = object.left_bbox.unwrap();
            let found = result
                .objects
                .iter()
                .find(|tracked| {
                    (tracked.candidate.object.bbox & bbox).area() as f64 > 0.8 * bbox.area() as f64
                })
                .unwrap_or_else(|| panic!("frame {step} ({light:?}): {} lost", object.name));
            let id = *ids_of.entry(object.name).or_insert(found.id);
            assert_eq!(found.id, id, "frame {step}: {} changed its id", object.name);
            if step > 0 {
                assert!(found.locked);
                locked_frames += 1;
            }
        }
    }
    assert_eq!(locked_frames, 3 * steps);
    let distinct: std::collections::BTreeSet<_> = ids_of.values().collect();
    assert_eq!(distinct.len(), 3, "{ids_of:?}");
}

#[test]
fn an_object_that_leaves_is_retired_and_one_that_appears_is_acquired() {
    let office = Illumination::OFFICE;
    let (scene, truth) = synthetic_frame_seeded(office, 5);
    let roi = scene_roi(&truth, &scene);
    let mut tracker = Tracker::new(
        roi,
        TrackerParams {
            max_misses: 1,
            resweep_every: 0,
            ..TrackerParams::default()
        },
    );
    let first = tracker.step(&scene).unwrap();
    let ids: Vec<u32> = first.objects.iter().map(|object| object.id).collect();
    assert!(ids.len() >= 3, "{first:?}");
    // The scene covered with a grey card: every lock is lost, and after max_misses frames the
    // ids are retired.
    let mut grey = Mat::default();
    scene.copy_to(&mut grey).unwrap();
    imgproc::rectangle(
        &mut grey,
        roi,
        Scalar::all(128.0),
        imgproc::FILLED,
        imgproc::LINE_8,
        0,
    )
    .unwrap();
    let covered = tracker.step(&grey).unwrap();
    assert!(
        covered.full_sweep && covered.objects.is_empty(),
        "{covered:?}"
    );
    assert!(covered.retired.is_empty());
    let still = tracker.step(&grey).unwrap();
    let mut retired = still.retired.clone();
    retired.sort_unstable();
    assert_eq!(retired, ids);
    // The card removed: the objects come back under new ids.
    let back = tracker.step(&scene).unwrap();
    assert!(back.full_sweep);
    assert_eq!(back.objects.len(), ids.len());
    assert!(
        back.objects
            .iter()
            .all(|object| !ids.contains(&object.id) && !object.locked)
    );
}
