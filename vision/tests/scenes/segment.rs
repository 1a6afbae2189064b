//! Segmentation and recognition on the synthetic fridge from candle to office light: feature
//! points against the ground truth, every object recognised, the open loop's losses.

use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use rovis_sim::{GroundTruthObject, Illumination, StereoRig, SyntheticStereoCamera};
use rovis_vision::Cancel;
use rovis_vision::segment::*;

/// Feature points must land within this of the ground truth's projection (issue 3).
const FEATURE_TOLERANCE_PX: f64 = 2.0;

fn synthetic_frame(illumination: Illumination) -> (Mat, Vec<GroundTruthObject>) {
    synthetic_frame_seeded(illumination, 3)
}

/// A frame of the synthetic camera with sensor noise seeded by `seed`.
pub(crate) fn synthetic_frame_seeded(
    illumination: Illumination,
    seed: u64,
) -> (Mat, Vec<GroundTruthObject>) {
    let mut camera = SyntheticStereoCamera::new(
        StereoRig::default(),
        illumination,
        rovis_sim::FRIDGE_VIEW,
        seed,
    )
    .unwrap();
    (
        camera.render(1).unwrap().left,
        camera.ground_truth().unwrap(),
    )
}

/// The paper's experiment in miniature: at each light level, every object's best interval
/// segments it, and its feature points land on the ground truth's projections.
#[test]
fn feature_points_match_ground_truth_from_candle_to_office_light() {
    let lights = [
        (15.0, 2800.0),
        (15.0, 6500.0),
        (100.0, 2800.0),
        (100.0, 6500.0),
        (200.0, 2800.0),
        (200.0, 6500.0),
        (570.0, 2800.0),
        (570.0, 6500.0),
    ];
    let mut worst: f64 = 0.0;
    let mut failures = Vec::new();
    // Several noise seeds per light: dim frames differ a lot from one to the next.
    for ((lux, kelvin), seed) in lights
        .iter()
        .flat_map(|light| (1..=4u64).map(move |seed| (*light, seed)))
    {
        let (frame, truth) = synthetic_frame_seeded(
            Illumination {
                illuminance_lux: lux,
                color_temperature_k: kelvin,
            },
            seed,
        );
        for object in &truth {
            let bbox = object.left_bbox.unwrap();
            let roi = Rect::new(bbox.x - 20, bbox.y - 20, bbox.width + 40, bbox.height + 40);
            let statistics = HueStatistics::from_image(
                &frame,
                roi,
                ChromaThresholds::default(),
                DEFAULT_WIDTH,
                &rovis_vision::Cancel::never(),
            )
            .unwrap();
            let minima = find_minima(
                &statistics.curve(DEFAULT_WIDTH).unwrap(),
                &MinimaParams::default(),
            );
            let plane = hue_plane(&frame, roi, ChromaThresholds::default()).unwrap();
            // Under a warm bulb the white wall turns orange and is a minimum too; the object is
            // the minimum whose region lies inside the ROI rather than running off its edges.
            let inside = |candidate: &Rect| {
                candidate.x > roi.x
                    && candidate.y > roi.y
                    && candidate.x + candidate.width < roi.x + roi.width
                    && candidate.y + candidate.height < roi.y + roi.height
            };
            let largest = minima
                .iter()
                .filter_map(|minimum| {
                    objects_in_interval(
                        &plane,
                        minimum.increment,
                        minimum.width,
                        DEFAULT_MIN_OBJECT_AREA_PX,
                    )
                    .unwrap()
                    .into_iter()
                    .next()
                })
                .find(|candidate| inside(&candidate.bbox))
                .unwrap_or_else(|| {
                    panic!(
                        "{} at {lux} lx {kelvin} K: no object inside the ROI among {minima:?}",
                        object.name
                    )
                });
            let largest = &largest;
            let overlap = (largest.bbox & bbox).area() as f64 / bbox.area() as f64;
            assert!(
                overlap > 0.8,
                "{} at {lux} lx {kelvin} K: box {:?} vs truth {bbox:?}",
                object.name,
                largest.bbox
            );
            let points = feature_points(largest, object.class).unwrap();
            for expected in &object.points {
                let point = points
                    .iter()
                    .find(|point| point.name == expected.name)
                    .unwrap_or_else(|| panic!("{} lacks {}", object.name, expected.name));
                let error = (point.position - expected.left_px.unwrap()).norm();
                worst = worst.max(error);
                if error >= FEATURE_TOLERANCE_PX {
                    failures.push(format!(
                        "{} {} at {lux} lx {kelvin} K: {:?} vs truth {:?} ({error:.2} px)",
                        object.name,
                        expected.name,
                        point.position,
                        expected.left_px.unwrap()
                    ));
                }
            }
        }
    }
    eprintln!("worst feature point error: {worst:.2} px");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_object_is_recognised_at_every_light_level() {
    let classifier = ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE);
    assert_eq!(classifier.references().len(), 3);
    for (lux, kelvin) in [
        (15.0, 2800.0),
        (15.0, 6500.0),
        (100.0, 2800.0),
        (200.0, 6500.0),
        (570.0, 2800.0),
        (570.0, 6500.0),
    ] {
        let (frame, truth) = synthetic_frame(Illumination {
            illuminance_lux: lux,
            color_temperature_k: kelvin,
        });
        for object in &truth {
            let bbox = object.left_bbox.unwrap();
            let roi = expand_within(bbox, 25, frame.cols(), frame.rows());
            let segmentation = segment(&frame, roi, &SegmentParams::default()).unwrap();
            let recognised: Vec<_> = segmentation
                .candidates
                .iter()
                .map(|candidate| {
                    (
                        candidate,
                        classifier.classify(&ShapeFeatures::of(&candidate.object)),
                    )
                })
                .filter(|(_, verdict)| verdict.class.is_some())
                .collect();
            let (candidate, verdict) = recognised.first().unwrap_or_else(|| {
                panic!("{} at {lux} lx {kelvin} K: nothing recognised", object.name)
            });
            assert_eq!(
                verdict.class,
                Some(object.class),
                "{} at {lux} lx {kelvin} K: {verdict:?}",
                object.name
            );
            assert!(
                verdict.confidence > 0.2,
                "{} at {lux} lx {kelvin} K: {verdict:?}",
                object.name
            );
            assert!((candidate.object.bbox & bbox).area() as f64 > 0.8 * bbox.area() as f64);
        }
    }
}

/// A bare wall is no object, in office light and in candle light (where the dim-light retry
/// looks again with a lower saturation floor and must still find nothing).
#[test]
fn bare_wall_gives_no_object() {
    for (lux, kelvin) in [(570.0, 2800.0), (15.0, 2800.0), (15.0, 6500.0)] {
        let (frame, _) = synthetic_frame(Illumination {
            illuminance_lux: lux,
            color_temperature_k: kelvin,
        });
        // The fridge's back wall left of the bottles; in office light also above them (in
        // candle light the first attempt finds two ragged blobs of the wall's noise there,
        // which the classifier calls noise).
        let walls = if lux > 100.0 {
            vec![Rect::new(470, 40, 60, 50), Rect::new(150, 150, 100, 100)]
        } else {
            vec![Rect::new(150, 150, 100, 100)]
        };
        for wall in walls {
            let segmentation = segment(&frame, wall, &SegmentParams::default()).unwrap();
            assert!(
                segmentation.candidates.is_empty(),
                "{wall:?} at {lux} lx {kelvin} K: {:?}",
                segmentation
                    .candidates
                    .iter()
                    .map(|c| c.object.bbox)
                    .collect::<Vec<_>>()
            );
            assert_eq!(segmentation.params, SegmentParams::default());
        }
    }
}

/// At 15 lx under a bulb a yellow bottle fades to a saturation of about 50, below the floor
/// (60) that keeps white walls out: the first attempt finds nothing in its ROI. The dim-light
/// retry (a 5x5 mean, floor 36) finds and recognises it, and says so in its parameters, which
/// the right view is segmented with.
#[test]
fn a_bottle_faded_below_the_saturation_floor_in_candle_light_is_found_by_the_retry() {
    let mut camera = SyntheticStereoCamera::with_layout(
        StereoRig::default(),
        Illumination {
            illuminance_lux: 15.0,
            color_temperature_k: 2800.0,
        },
        rovis_sim::FRIDGE_VIEW,
        1,
        &rovis_sim::Layout::seeded(1),
    )
    .unwrap();
    let truth = camera.ground_truth().unwrap();
    let frame = camera.render(5).unwrap().left;
    let bottle = truth
        .iter()
        .find(|object| object.name == "bottle_2")
        .unwrap();
    let bbox = bottle.left_bbox.unwrap();
    let roi = expand_within(bbox, 25, frame.cols(), frame.rows());
    let classifier = ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE);
    let bottles = |segmentation: &Segmentation| {
        segmentation
            .candidates
            .iter()
            .filter(|candidate| {
                (candidate.object.bbox & bbox).area() * 10 > bbox.area() * 8
                    && classifier
                        .classify(&ShapeFeatures::of(&candidate.object))
                        .class
                        == Some(ObjectClass::Bottle)
            })
            .count()
    };
    let without = SegmentParams {
        dim_light: None,
        ..SegmentParams::default()
    };
    let first = segment(&frame, roi, &without).unwrap();
    assert_eq!(
        bottles(&first),
        0,
        "the floor of 60 misses the faded bottle"
    );
    assert!(!first.params.smooth);
    let found = segment(&frame, roi, &SegmentParams::default()).unwrap();
    assert_eq!(bottles(&found), 1, "the retry finds it");
    assert!(found.params.smooth);
    assert_eq!(found.params.chroma.s_min, DimLight::default().s_min);
    assert_eq!(found.params.dim_light, None, "the retry is not retried");
}

#[test]
fn a_click_on_an_object_bounds_it_and_a_click_on_the_wall_finds_nothing() {
    for (lux, kelvin) in [(15.0, 2800.0), (570.0, 6500.0)] {
        let (frame, truth) = synthetic_frame(Illumination {
            illuminance_lux: lux,
            color_temperature_k: kelvin,
        });
        for object in &truth {
            let bbox = object.left_bbox.unwrap();
            // Click on the body: a bottle at two thirds down its box, the handle at its middle.
            let (u, v) = (
                f64::from(bbox.x + bbox.width / 2),
                f64::from(bbox.y + bbox.height * 2 / 3),
            );
            let found = roi_from_click(
                &frame,
                u,
                v,
                &SegmentParams::default(),
                DEFAULT_ROI_MARGIN_PX,
                &Cancel::never(),
            )
            .unwrap()
            .unwrap_or_else(|| panic!("{} at {lux} lx: nothing under the click", object.name));
            assert!(
                (found.object_bbox & bbox).area() as f64 > 0.8 * bbox.area() as f64,
                "{}: {found:?} vs {bbox:?}",
                object.name
            );
            assert_eq!(found.roi & bbox, bbox, "the ROI holds the whole object");
        }
        let wall = roi_from_click(
            &frame,
            200.0,
            200.0,
            &SegmentParams::default(),
            DEFAULT_ROI_MARGIN_PX,
            &Cancel::never(),
        )
        .unwrap();
        assert_eq!(wall, None, "the white wall is not an object at {lux} lx");
    }
    let (frame, _) = synthetic_frame(Illumination::OFFICE);
    let error = roi_from_click(
        &frame,
        2000.0,
        10.0,
        &SegmentParams::default(),
        25,
        &Cancel::never(),
    )
    .unwrap_err();
    assert!(error.to_string().contains("1024x768"), "{error}");
}

/// The paper's baseline: an interval fixed where it worked (200 lx) loses objects in candle
/// light, where the closed loop still finds every one.
#[test]
fn open_loop_with_the_200_lux_interval_loses_objects_in_candle_light() {
    let classifier = ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE);
    // Whether the object is found and recognised in its ROI with `mode`.
    let recognised = |frame: &Mat, object: &GroundTruthObject, mode: ThresholdMode| {
        let bbox = object.left_bbox.unwrap();
        let roi = expand_within(bbox, 25, frame.cols(), frame.rows());
        let params = SegmentParams {
            mode,
            ..SegmentParams::default()
        };
        segment(frame, roi, &params)
            .unwrap()
            .candidates
            .iter()
            .any(|candidate| {
                (candidate.object.bbox & bbox).area() * 10 > bbox.area() * 8
                    && classifier
                        .classify(&ShapeFeatures::of(&candidate.object))
                        .class
                        == Some(object.class)
            })
    };
    for kelvin in [2800.0, 6500.0] {
        let light = |lux: f64| Illumination {
            illuminance_lux: lux,
            color_temperature_k: kelvin,
        };
        let (tuned, truth) = synthetic_frame(light(200.0));
        let fixed: Vec<ThresholdMode> = truth
            .iter()
            .map(|object| {
                let roi = expand_within(object.left_bbox.unwrap(), 25, tuned.cols(), tuned.rows());
                let found = segment(&tuned, roi, &SegmentParams::default()).unwrap();
                let object = &found.candidates[0].object;
                ThresholdMode::OpenLoop {
                    start: object.start,
                    width: object.width,
                }
            })
            .collect();
        for lux in [15.0, 200.0, 570.0] {
            let (frame, truth) = synthetic_frame(light(lux));
            let mut lost = Vec::new();
            for (object, open_loop) in truth.iter().zip(&fixed) {
                assert!(
                    recognised(&frame, object, ThresholdMode::ClosedLoop),
                    "closed loop lost {} at {lux} lx {kelvin} K",
                    object.name
                );
                if !recognised(&frame, object, *open_loop) {
                    lost.push(object.name);
                }
            }
            if lux < 20.0 {
                assert!(
                    !lost.is_empty(),
                    "open loop lost nothing at {lux} lx {kelvin} K"
                );
            } else {
                assert!(
                    lost.is_empty(),
                    "open loop lost {lost:?} at {lux} lx {kelvin} K"
                );
            }
        }
    }
}
