//! Shape classification: nearest neighbour over scale- and rotation-tolerant features (the
//! first four log-scaled Hu moments, elongation, fill, taper) against reference examples.

use super::SegmentedObject;
use crate::segment::ObjectClass;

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
    /// log2(mean width of the top fifth of rows / that of the bottom fifth): a bottle's neck
    /// narrows its top, a tumbler widens upwards, a bar, turned or not, is the same at both
    /// ends. Hu moments, elongation and fill alone take a short, stout bottle for a tumbler.
    /// Compared only between upright shapes (taller than wide). `None` for examples taught
    /// before the feature existed; the distance then leaves it out.
    pub taper: Option<f64>,
}

/// Feature weights: elongation separates the FRIEND classes most reliably; the first two Hu
/// moments refine. The third and fourth are kept in the features but not compared: they are
/// near zero for symmetric shapes, where their logarithm jumps between 5 and infinity with a
/// pixel of noise.
const HU_WEIGHTS: [f64; 4] = [1.0, 1.0, 0.0, 0.0];
const ELONGATION_WEIGHT: f64 = 1.5;
const FILL_WEIGHT: f64 = 3.0;
const TAPER_WEIGHT: f64 = 1.0;
/// The share of the rows at the top and at the bottom whose widths [`ShapeFeatures::taper`]
/// compares.
const TAPER_BAND_SHARE: f64 = 0.2;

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
            taper: taper(&object.mask),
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
        // Only between upright shapes: a lying bar's top and bottom rows are a few noisy rows
        // of its long edges, not a neck or a rim.
        let upright = self.elongation > 0.0 && other.elongation > 0.0;
        let taper = match (self.taper, other.taper) {
            (Some(a), Some(b)) if upright => TAPER_WEIGHT * (a - b).powi(2),
            _ => 0.0,
        };
        (hu + ELONGATION_WEIGHT * (self.elongation - other.elongation).powi(2)
            + FILL_WEIGHT * (self.fill - other.fill).powi(2)
            + taper)
            .sqrt()
    }
}

/// [`ShapeFeatures::taper`] of a silhouette mask; `None` for an empty or unreadable one.
fn taper(mask: &opencv::core::Mat) -> Option<f64> {
    use opencv::prelude::{MatTraitConst, MatTraitConstManual};
    let widths: Vec<usize> = (0..mask.rows())
        .map(|row| {
            mask.at_row::<u8>(row)
                .map(|pixels| pixels.iter().filter(|&&pixel| pixel > 0).count())
        })
        .collect::<Result<_, _>>()
        .ok()?;
    let mean = |rows: &[usize]| rows.iter().sum::<usize>() as f64 / rows.len().max(1) as f64;
    let band = ((widths.len() as f64 * TAPER_BAND_SHARE).round() as usize).max(1);
    let top = mean(widths.get(..band)?);
    let bottom = mean(widths.get(widths.len().checked_sub(band)?..)?);
    (top > 0.0 && bottom > 0.0).then(|| (top / bottom).log2())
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
/// own. They are the shapes `rovis_sim::references::synthetic_references` measures on the synthetic scene under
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
            taper: Some(-1.4458406985728385),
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
            taper: Some(-1.4084791870444253),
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
            taper: Some(-0.015146543753865462),
        },
    ),
];

/// A tumbler, as `rovis_sim::references::synthetic_references` measures the glass of the first tuning layout. It is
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
        taper: Some(0.29760484244903285),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_example_without_a_taper_is_compared_on_the_rest() {
        let (bottle, tumbler) = (BUILT_IN_REFERENCES[0].1, TUMBLER_REFERENCE.1);
        let without = ShapeFeatures {
            taper: None,
            ..tumbler
        };
        let no_tapers = |features: ShapeFeatures| ShapeFeatures {
            taper: None,
            ..features
        };
        assert_eq!(
            bottle.distance(&without),
            no_tapers(bottle).distance(&no_tapers(tumbler))
        );
        assert!(bottle.distance(&tumbler) > bottle.distance(&without));
        // A lying bar's taper is not compared: its noisy end rows change nothing.
        let handle = BUILT_IN_REFERENCES[2].1;
        let ragged = ShapeFeatures {
            taper: Some(1.3),
            ..handle
        };
        assert_eq!(handle.distance(&ragged), 0.0);
    }
}
