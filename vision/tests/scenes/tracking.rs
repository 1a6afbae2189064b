//! The tracker on the synthetic fridge: ids held while the light fades, objects retired and
//! acquired.

use opencv::core::{Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use rovis_sim::{GroundTruthObject, Illumination};
use rovis_vision::Cancel;
use rovis_vision::segment::*;

use crate::segment::synthetic_frame_seeded;

/// The ROI that holds all three objects of the synthetic scene.
fn scene_roi(truth: &[GroundTruthObject], image: &Mat) -> Rect {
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
        let result = tracker.step(&frame, &Cancel::never()).unwrap();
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
    let first = tracker.step(&scene, &Cancel::never()).unwrap();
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
    let covered = tracker.step(&grey, &Cancel::never()).unwrap();
    assert!(
        covered.full_sweep && covered.objects.is_empty(),
        "{covered:?}"
    );
    assert!(covered.retired.is_empty());
    let still = tracker.step(&grey, &Cancel::never()).unwrap();
    let mut retired = still.retired.clone();
    retired.sort_unstable();
    assert_eq!(retired, ids);
    // The card removed: the objects come back under new ids.
    let back = tracker.step(&scene, &Cancel::never()).unwrap();
    assert!(back.full_sweep);
    assert_eq!(back.objects.len(), ids.len());
    assert!(
        back.objects
            .iter()
            .all(|object| !ids.contains(&object.id) && !object.locked)
    );
}

/// Candle light under a bulb on the layouts whose bottles fade below the saturation floor
/// (tuning layouts 1 and 5, evaluation layouts 1002 and 1003): the tracker keeps every object
/// the single-frame segmentation finds in its ROI, frame after frame under one id, following
/// the faded ones as the dim-light attempt segments them.
#[test]
fn tracking_in_candle_light_keeps_every_object_a_single_frame_finds() {
    let candle_bulb = Illumination {
        illuminance_lux: 15.0,
        color_temperature_k: 2800.0,
    };
    let mut faded = 0;
    for seed in [1, 5, 1002, 1003] {
        let mut camera = rovis_sim::SyntheticStereoCamera::with_layout(
            rovis_sim::StereoRig::default(),
            candle_bulb,
            rovis_sim::FRIDGE_VIEW,
            7,
            &rovis_sim::Layout::seeded(seed),
        )
        .unwrap();
        let truth = camera.ground_truth().unwrap();
        let frames: Vec<Mat> = (1..=4)
            .map(|index| camera.render_left(index).unwrap())
            .collect();
        for object in &truth {
            let bbox = object.left_bbox.unwrap();
            let roi = expand_within(bbox, 25, frames[0].cols(), frames[0].rows());
            let on = |found: Rect| (found & bbox).area() as f64 > 0.5 * bbox.area() as f64;
            let single = segment(&frames[0], roi, &SegmentParams::default()).unwrap();
            if !single
                .candidates
                .iter()
                .any(|candidate| on(candidate.object.bbox))
            {
                continue;
            }
            let mut tracker = Tracker::new(roi, TrackerParams::default());
            let mut id = None;
            for (index, frame) in frames.iter().enumerate() {
                let step = tracker.step(frame, &Cancel::never()).unwrap();
                let found = step
                    .objects
                    .iter()
                    .find(|tracked| on(tracked.candidate.object.bbox))
                    .unwrap_or_else(|| {
                        panic!("layout {seed}, frame {index}: {} lost", object.name)
                    });
                assert_eq!(*id.get_or_insert(found.id), found.id, "{}", object.name);
                assert_eq!(
                    step.dim_light, single.params.smooth,
                    "layout {seed}, frame {index}: {} followed as the single frame found it",
                    object.name
                );
                if index > 0 {
                    assert!(
                        found.locked,
                        "layout {seed}, frame {index}: {}",
                        object.name
                    );
                }
            }
            faded += usize::from(single.params.smooth);
        }
    }
    assert!(
        faded >= 3,
        "only {faded} objects needed the dim-light attempt"
    );
}
