//! The classifier's shipped reference shapes, measured on the synthetic scene: how
//! `rovis_vision::segment::BUILT_IN_REFERENCES` and `TUMBLER_REFERENCE` were made, and the test
//! that they are still what the scene gives.

use opencv::prelude::*;
use rovis_vision::VisionError;
use rovis_vision::segment::{ObjectClass, SegmentParams, ShapeFeatures, expand_within, segment};

use crate::{Illumination, Layout, StereoRig, SyntheticStereoCamera, TUNING_LAYOUTS};

/// Measures the reference examples on the synthetic scene under neutral office light: how
/// `rovis_vision::segment::BUILT_IN_REFERENCES` and `TUMBLER_REFERENCE` were made (renders and
/// segments the scene; tens of milliseconds).
/// The fixed layout gives the bottles and the handle, the first tuning layout the glass (the
/// fixed layout has none).
pub fn synthetic_references() -> Result<Vec<(ObjectClass, ShapeFeatures)>, VisionError> {
    let light = Illumination {
        illuminance_lux: 570.0,
        color_temperature_k: 6500.0,
    };
    let mut references = Vec::new();
    let sources = [
        (Layout::fixed(), &ObjectClass::ALL[..]),
        (Layout::seeded(TUNING_LAYOUTS[0]), &[ObjectClass::Glass][..]),
    ];
    for (layout, classes) in sources {
        let mut camera = SyntheticStereoCamera::with_layout(
            StereoRig::default(),
            light,
            crate::FRIDGE_VIEW,
            1,
            &layout,
        )?;
        let frame = camera.render(1)?.left;
        for object in camera.ground_truth()? {
            let Some(bbox) = object.left_bbox.filter(|_| classes.contains(&object.class)) else {
                continue;
            };
            let roi = expand_within(bbox, REFERENCE_MARGIN_PX, frame.cols(), frame.rows());
            let segmentation = segment(&frame, roi, &SegmentParams::default())?;
            let best = segmentation
                .candidates
                .iter()
                .max_by_key(|candidate| (candidate.object.bbox & bbox).area());
            if let Some(candidate) = best {
                references.push((object.class, ShapeFeatures::of(&candidate.object)));
            }
        }
    }
    Ok(references)
}

const REFERENCE_MARGIN_PX: i32 = 20;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_references_are_what_the_scene_gives() {
        let measured = synthetic_references().unwrap();
        let shipped = rovis_vision::segment::references_with_tumbler();
        let table = measured
            .iter()
            .map(|(class, features)| format!("{class:?} {features:?}"))
            .collect::<Vec<_>>()
            .join("\n");
        assert_eq!(
            measured.len(),
            shipped.len(),
            "regenerate BUILT_IN_REFERENCES from:\n{table}"
        );
        for ((class, features), (shipped_class, reference)) in measured.iter().zip(&shipped) {
            assert_eq!(
                class, shipped_class,
                "regenerate BUILT_IN_REFERENCES from:\n{table}"
            );
            // The render and segmentation are deterministic; the tolerance only allows for
            // floating-point differences between machines' OpenCV builds.
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
            assert!(
                features
                    .hu
                    .iter()
                    .zip(&reference.hu)
                    .all(|(a, b)| close(*a, *b))
                    && close(features.elongation, reference.elongation)
                    && close(features.fill, reference.fill)
                    && match (features.taper, reference.taper) {
                        (Some(a), Some(b)) => close(a, b),
                        (a, b) => a == b,
                    },
                "the scene's {class:?} changed: regenerate BUILT_IN_REFERENCES from:\n{table}"
            );
        }
    }
}
