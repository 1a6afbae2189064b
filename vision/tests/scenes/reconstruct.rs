//! Reconstruction of the synthetic scene against its ground truth.

use opencv::prelude::*;
use rovis_sim::{Illumination, StereoRig, SyntheticStereoCamera};
use rovis_vision::Cancel;
use rovis_vision::segment::{
    DEFAULT_NOISE_DISTANCE, SegmentParams, ShapeClassifier, built_in_references, expand_within,
};
use rovis_vision::stereo::reconstruct::*;

/// The synthetic fridge at office light with its ground truth and the ROI that holds all its
/// objects (with a margin).
pub(crate) struct FridgeScene {
    pub camera: SyntheticStereoCamera,
    pub pair: rovis_sim::StereoPair,
    pub truth: Vec<rovis_sim::GroundTruthObject>,
    pub roi: opencv::core::Rect,
}

pub(crate) fn fridge_scene() -> FridgeScene {
    let mut camera = SyntheticStereoCamera::new(
        StereoRig::default(),
        Illumination::OFFICE,
        rovis_sim::FRIDGE_VIEW,
        3,
    )
    .unwrap();
    let pair = camera.render(1).unwrap();
    let truth = camera.ground_truth().unwrap();
    let union = truth
        .iter()
        .filter_map(|object| object.left_bbox)
        .reduce(|a, b| a | b)
        .unwrap();
    let roi = expand_within(union, 30, pair.left.cols(), pair.left.rows());
    FridgeScene {
        camera,
        pair,
        truth,
        roi,
    }
}

#[test]
fn the_synthetic_scene_is_reconstructed_within_millimetres() {
    let FridgeScene {
        camera,
        pair,
        truth,
        roi,
    } = fridge_scene();
    let classifier = ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE);
    let result = reconstruct(
        &pair.left,
        &pair.right,
        camera.calibration(),
        roi,
        &SegmentParams::default(),
        &classifier,
        &Cancel::never(),
    )
    .unwrap();
    assert!(result.unmatched.is_empty(), "{:?}", result.unmatched);
    for object in &truth {
        let found = result
            .objects
            .iter()
            .find(|found| (found.left.object.bbox & object.left_bbox.unwrap()).area() > 0)
            .unwrap_or_else(|| panic!("{} not reconstructed", object.name));
        let error = (found.position_m - object.position_m).abs();
        assert!(error.max() < 0.006, "{}: {error} off", object.name);
        if let Some(height) = found.height_m {
            assert!(
                (height - object.height_m).abs() < 0.006,
                "{} height {height}",
                object.name
            );
        }
        if let Some(width) = found.width_m {
            assert!(
                (width - object.width_m).abs() < 0.006,
                "{} width {width}",
                object.name
            );
        }
        assert!(found.reprojection_error_px < 2.0);
        assert!(found.depth_sigma_m > 0.0 && found.depth_sigma_m < 0.02);
    }
}
