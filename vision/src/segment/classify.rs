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

/// Reference examples of the FRIEND classes from the synthetic scene under neutral office
/// light: the defaults until users teach their own. (The scene has no glass, so there is no
/// default glass reference.)
pub fn synthetic_references() -> Result<Vec<(ObjectClass, ShapeFeatures)>, crate::VisionError> {
    use opencv::prelude::MatTraitConst;

    use crate::sim::{Illumination, PanTilt, StereoRig, SyntheticStereoCamera};
    let light = Illumination {
        illuminance_lux: 570.0,
        color_temperature_k: 6500.0,
    };
    let mut camera = SyntheticStereoCamera::new(
        StereoRig::default(),
        light,
        PanTilt {
            pan_deg: 0.0,
            tilt_deg: 15.0,
        },
        1,
    )?;
    let frame = camera.render(1)?.left;
    let mut references = Vec::new();
    for object in camera.ground_truth()? {
        let Some(bbox) = object.left_bbox else {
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
    Ok(references)
}

/// Margin around a reference object's box for its ROI.
const REFERENCE_MARGIN_PX: i32 = 20;
