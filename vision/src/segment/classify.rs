//! Shape classification: nearest neighbour over scale- and rotation-tolerant features (the
//! first four log-scaled Hu moments, elongation, fill) against reference examples.

use super::SegmentedObject;
use crate::sim::ObjectClass;

/// What the classifier compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeFeatures {
    /// The first four log-scaled Hu invariants; the higher ones are ill-conditioned on small
    /// masks and only add noise.
    pub hu: [f64; 4],
    /// log2(height / width) of the bounding box: a bottle stands, a handle lies.
    pub elongation: f64,
    /// Area over bounding-box area.
    pub fill: f64,
}

/// Feature weights: elongation separates the FRIEND classes most reliably; the first two Hu
/// moments refine. The third and fourth are kept in the features but not compared: they are
/// near zero for symmetric shapes, where their logarithm jumps between 5 and infinity with a
/// pixel of noise.
const HU_WEIGHTS: [f64; 4] = [1.0, 1.0, 0.0, 0.0];
const ELONGATION_WEIGHT: f64 = 1.5;
const FILL_WEIGHT: f64 = 3.0;

impl ShapeFeatures {
    pub fn of(object: &SegmentedObject) -> Self {
        let (width, height) = (
            f64::from(object.bbox.width.max(1)),
            f64::from(object.bbox.height.max(1)),
        );
        Self {
            hu: [
                object.hu_moments[0],
                object.hu_moments[1],
                object.hu_moments[2],
                object.hu_moments[3],
            ],
            elongation: (height / width).log2(),
            fill: f64::from(object.silhouette_area_px) / (width * height),
        }
    }

    pub fn distance(&self, other: &Self) -> f64 {
        let hu: f64 = self
            .hu
            .iter()
            .zip(&other.hu)
            .zip(HU_WEIGHTS)
            .map(|((a, b), weight)| weight * (a - b).powi(2))
            .sum();
        (hu + ELONGATION_WEIGHT * (self.elongation - other.elongation).powi(2)
            + FILL_WEIGHT * (self.fill - other.fill).powi(2))
        .sqrt()
    }
}

/// The verdict for one object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Classification {
    /// `None`: nothing known is close enough; the object is noise.
    pub class: Option<ObjectClass>,
    /// Distance to the nearest reference.
    pub distance: f64,
    /// 0..1: 1 on a reference, falling to 0 at the noise distance.
    pub confidence: f64,
}

/// Nearest-neighbour classifier over reference examples.
#[derive(Debug, Clone)]
pub struct ShapeClassifier {
    references: Vec<(ObjectClass, ShapeFeatures)>,
    noise_distance: f64,
}

/// Beyond this distance from every reference an object is noise.
pub const DEFAULT_NOISE_DISTANCE: f64 = 1.5;

impl ShapeClassifier {
    pub fn new(references: Vec<(ObjectClass, ShapeFeatures)>, noise_distance: f64) -> Self {
        Self {
            references,
            noise_distance,
        }
    }

    /// Adds a taught example.
    pub fn add(&mut self, class: ObjectClass, features: ShapeFeatures) {
        self.references.push((class, features));
    }

    pub fn references(&self) -> &[(ObjectClass, ShapeFeatures)] {
        &self.references
    }

    pub fn classify(&self, features: &ShapeFeatures) -> Classification {
        let nearest = self
            .references
            .iter()
            .map(|(class, reference)| (*class, reference.distance(features)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match nearest {
            Some((class, distance)) if distance < self.noise_distance => Classification {
                class: Some(class),
                distance,
                confidence: 1.0 - distance / self.noise_distance,
            },
            Some((_, distance)) => Classification {
                class: None,
                distance,
                confidence: 0.0,
            },
            None => Classification {
                class: None,
                distance: f64::INFINITY,
                confidence: 0.0,
            },
        }
    }
}

/// The built-in reference examples of the FRIEND classes: the defaults until users teach their
/// own. They are the shapes [`synthetic_references`] measures on the synthetic scene under
/// neutral office light (two bottles and the tray's handle of the fixed layout), shipped as
/// data so that no server start renders the scene;
/// the test `the_shipped_references_are_what_the_scene_gives` regenerates and compares them.
pub const BUILT_IN_REFERENCES: [(ObjectClass, ShapeFeatures); 3] = [
    (
        ObjectClass::Bottle,
        ShapeFeatures {
            hu: [
                0.48773955971831096,
                1.1089215399256274,
                2.588222872178838,
                2.8081586296790255,
            ],
            elongation: 1.8337062490045564,
            fill: 0.7595971391037805,
        },
    ),
    (
        ObjectClass::Bottle,
        ShapeFeatures {
            hu: [
                0.512772965848874,
                1.1776190956836574,
                2.680104142248294,
                2.935760267438561,
            ],
            elongation: 1.7686744538935444,
            fill: 0.7816022544283414,
        },
    ),
    (
        ObjectClass::Handle,
        ShapeFeatures {
            hu: [
                0.1340431682876816,
                0.29091441929485545,
                5.746913072928571,
                6.709263552607898,
            ],
            elongation: -3.1255308820838588,
            fill: 0.9966856060606061,
        },
    ),
];

/// A tumbler, as [`synthetic_references`] measures the glass of the first tuning layout. It is
/// not among the service's defaults: with it, the square patches of a container's marker come
/// out as glasses (52–70 % confident in the fridge's ROI). The illumination experiment adds it
/// ([`references_with_tumbler`]); a cell with tumblers teaches its own.
pub const TUMBLER_REFERENCE: (ObjectClass, ShapeFeatures) = (
    ObjectClass::Glass,
    ShapeFeatures {
        hu: [
            0.6678331849200093,
            1.7302790374267094,
            3.9602347742791206,
            5.039128409578898,
        ],
        elongation: 0.9870609442925019,
        fill: 0.9034749034749034,
    },
);

/// The built-in references and the tumbler: what the illumination experiment recognises with.
pub fn references_with_tumbler() -> Vec<(ObjectClass, ShapeFeatures)> {
    let mut references = built_in_references();
    references.push(TUMBLER_REFERENCE);
    references
}

/// [`BUILT_IN_REFERENCES`] as the classifier takes them.
pub fn built_in_references() -> Vec<(ObjectClass, ShapeFeatures)> {
    BUILT_IN_REFERENCES.to_vec()
}

/// Measures the reference examples on the synthetic scene under neutral office light: how
/// [`BUILT_IN_REFERENCES`] and [`TUMBLER_REFERENCE`] were made (renders and segments the scene; tens of milliseconds).
/// The fixed layout gives the bottles and the handle, the first tuning layout the glass (the
/// fixed layout has none).
pub fn synthetic_references() -> Result<Vec<(ObjectClass, ShapeFeatures)>, crate::VisionError> {
    use opencv::prelude::MatTraitConst;

    use crate::sim::{
        Illumination, Layout, PanTilt, StereoRig, SyntheticStereoCamera, TUNING_LAYOUTS,
    };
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
            PanTilt {
                pan_deg: 0.0,
                tilt_deg: 15.0,
            },
            1,
            &layout,
        )?;
        let frame = camera.render(1)?.left;
        for object in camera.ground_truth()? {
            let Some(bbox) = object.left_bbox.filter(|_| classes.contains(&object.class)) else {
                continue;
            };
            let roi = super::expand_within(bbox, REFERENCE_MARGIN_PX, frame.cols(), frame.rows());
            let segmentation = super::segment(&frame, roi, &super::SegmentParams::default())?;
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
        let shipped = references_with_tumbler();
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
                    && close(features.fill, reference.fill),
                "the scene's {class:?} changed: regenerate BUILT_IN_REFERENCES from:\n{table}"
            );
        }
    }
}
