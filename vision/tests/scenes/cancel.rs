//! Every long computation the service runs for a caller gives up once the caller's flag is
//! set: reconstruction, tracking, a click's ROI and a container's marker search, each on a scene
//! where it would otherwise find its objects (so a check that is never reached fails).

use opencv::core::Rect;
use rovis_sim::{StereoPair, SyntheticStereoCamera};
use rovis_vision::container::MarkerModel;
use rovis_vision::segment::{
    DEFAULT_NOISE_DISTANCE, DEFAULT_ROI_MARGIN_PX, SegmentParams, ShapeClassifier, Tracker,
    TrackerParams, built_in_references, roi_from_click,
};
use rovis_vision::stereo::reconstruct::reconstruct;
use rovis_vision::{Cancel, VisionError};

struct Scene {
    camera: SyntheticStereoCamera,
    pair: StereoPair,
    /// All the fridge's objects, with a margin.
    roi: Rect,
    /// A point on the first object.
    click: (f64, f64),
}

fn scene() -> Scene {
    let fridge = crate::reconstruct::fridge_scene();
    let first = fridge.truth[0].left_bbox.unwrap();
    let click = (
        f64::from(first.x + first.width / 2),
        f64::from(first.y + first.height * 2 / 3),
    );
    Scene {
        camera: fridge.camera,
        pair: fridge.pair,
        roi: fridge.roi,
        click,
    }
}

fn cancelled() -> Cancel {
    let cancel = Cancel::new();
    cancel.cancel();
    cancel
}

fn assert_cancelled<T: std::fmt::Debug>(what: &str, outcome: Result<T, VisionError>) {
    assert!(
        matches!(outcome, Err(VisionError::Cancelled)),
        "{what} with its caller gone: {outcome:?}"
    );
}

#[test]
fn a_reconstruction_stops_once_cancelled() {
    let scene = scene();
    let classifier = ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE);
    let run = |cancel: &Cancel| {
        reconstruct(
            &scene.pair.left,
            &scene.pair.right,
            scene.camera.calibration(),
            scene.roi,
            &SegmentParams::default(),
            &classifier,
            cancel,
        )
    };
    assert_eq!(run(&Cancel::new()).unwrap().objects.len(), 3);
    assert_cancelled("reconstruction", run(&cancelled()));
}

#[test]
fn a_tracking_step_stops_once_cancelled() {
    let scene = scene();
    let mut tracker = Tracker::new(scene.roi, TrackerParams::default());
    assert_eq!(
        tracker
            .step(&scene.pair.left, &Cancel::new())
            .unwrap()
            .objects
            .len(),
        3
    );
    assert_cancelled(
        "a tracking step",
        tracker.step(&scene.pair.left, &cancelled()),
    );
}

#[test]
fn a_click_search_stops_once_cancelled() {
    let scene = scene();
    let (u, v) = scene.click;
    let run = |cancel: &Cancel| {
        roi_from_click(
            &scene.pair.left,
            u,
            v,
            &SegmentParams::default(),
            DEFAULT_ROI_MARGIN_PX,
            cancel,
        )
    };
    assert!(
        run(&Cancel::new()).unwrap().is_some(),
        "the click is on an object"
    );
    assert_cancelled("a click's ROI", run(&cancelled()));
}

#[test]
fn a_marker_search_stops_once_cancelled() {
    let scene = scene();
    let model = MarkerModel::new(&rovis_sim::fridge_label().unwrap()).unwrap();
    let found = model
        .detect(&scene.pair.left, None, &Cancel::new())
        .unwrap();
    assert!(found.is_ok(), "the label is in view: {:?}", found.err());
    assert_cancelled(
        "a marker search",
        model.detect(&scene.pair.left, None, &cancelled()),
    );
}
