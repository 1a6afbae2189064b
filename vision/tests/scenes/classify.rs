//! Shape classification on the seeded layouts: short, stout bottles against tumblers.

use opencv::prelude::*;
use rovis_sim::{Illumination, Layout, StereoRig, SyntheticStereoCamera, TUNING_LAYOUTS};
use rovis_vision::segment::{
    DEFAULT_NOISE_DISTANCE, ObjectClass, ShapeClassifier, ShapeFeatures, references_with_tumbler,
};
/// Short, stout bottles are the tumbler's nearest shape by moments, elongation and fill;
/// the taper (a neck at the top, not a rim) tells them apart. Tuning layout 4's first
/// bottle is one such.
#[test]
fn bottles_and_tumblers_of_the_tuning_layouts_are_told_apart() {
    let classifier = ShapeClassifier::new(references_with_tumbler(), DEFAULT_NOISE_DISTANCE);
    for seed in TUNING_LAYOUTS {
        let mut camera = SyntheticStereoCamera::with_layout(
            StereoRig::default(),
            Illumination::OFFICE,
            rovis_sim::FRIDGE_VIEW,
            1,
            &Layout::seeded(seed),
        )
        .unwrap();
        let frame = camera.render(1).unwrap().left;
        for object in camera.ground_truth().unwrap() {
            if object.class == ObjectClass::Handle {
                continue;
            }
            let bbox = object.left_bbox.unwrap();
            let roi = rovis_vision::segment::expand_within(bbox, 25, frame.cols(), frame.rows());
            let segmentation = rovis_vision::segment::segment(
                &frame,
                roi,
                &rovis_vision::segment::SegmentParams::default(),
            )
            .unwrap();
            let candidate = segmentation
                .candidates
                .iter()
                .max_by_key(|candidate| (candidate.object.bbox & bbox).area())
                .unwrap();
            let features = ShapeFeatures::of(&candidate.object);
            let verdict = classifier.classify(&features);
            assert_eq!(
                verdict.class,
                Some(object.class),
                "{} of layout {seed}: {features:?} {verdict:?}",
                object.name
            );
        }
    }
}
