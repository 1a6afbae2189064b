//! The housing's ring: Hough circles in a located region against the template's.

use opencv::core::{Mat, Vec3f, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use super::super::params::{Described, Param, ParamType, Presence, shared};
use super::super::preprocess::{Clahe, Preprocess};
use super::super::steps::{Checker, References};
use super::{CheckOutcome, morphology};
use crate::VisionError;
use crate::corners::grey;
use crate::inspect::steps::defaults;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleParams {
    pub min_radius_px: i32,
    pub max_radius_px: i32,
    /// Canny's upper threshold inside HoughCircles.
    pub edge_threshold: f64,
    /// Accumulator votes a circle needs.
    pub votes: f64,
    /// Damaged when the centres or radii differ by this much, pixels.
    pub tolerance_px: f64,
    /// Damaged when the share of the circle's outline with an edge under it drops below this
    /// fraction of the template's (a chunk missing leaves the fit circle in place but breaks
    /// its outline); 0 turns it off.
    pub min_outline_share: f64,
}

impl Default for CircleParams {
    fn default() -> Self {
        Self {
            min_radius_px: 10,
            max_radius_px: 1000,
            edge_threshold: defaults::edge_threshold(),
            votes: defaults::votes(),
            tolerance_px: defaults::circle_tolerance_px(),
            min_outline_share: defaults::min_outline_share(),
        }
    }
}

/// The strongest circle of a grey image: centre, radius.
fn strongest_circle(grey: &Mat, params: &CircleParams) -> Result<Option<Vec3f>, VisionError> {
    let mut smooth = Mat::default();
    imgproc::median_blur(grey, &mut smooth, 5)?;
    let mut circles = Vector::<Vec3f>::new();
    imgproc::hough_circles(
        &smooth,
        &mut circles,
        imgproc::HOUGH_GRADIENT,
        1.0,
        f64::from(params.min_radius_px.max(1)),
        params.edge_threshold,
        params.votes,
        params.min_radius_px,
        params.max_radius_px,
    )?;
    Ok(circles.iter().next())
}

/// How far off Hough's radius an outline may run, pixels: Hough's accumulator is coarse (its
/// centre and radius are whole pixels and land between a ring's two edges), so a ring whose
/// drawn circle misses its edge by 3 px is still whole. A chunk broken out takes the edge away
/// over a whole sector, far beyond this band.
const OUTLINE_BAND_PX: i32 = 4;

/// The share of 360 directions from the circle's centre with an edge within 2 px of the
/// circle, give or take [`OUTLINE_BAND_PX`] along the direction.
fn outline_share(grey: &Mat, circle: Vec3f, edge_threshold: f64) -> Result<f64, VisionError> {
    let mut edges = Mat::default();
    imgproc::canny(
        grey,
        &mut edges,
        edge_threshold / 2.0,
        edge_threshold,
        3,
        false,
    )?;
    let mut near = Mat::default();
    morphology(
        &edges,
        &mut near,
        imgproc::MORPH_DILATE,
        imgproc::MORPH_ELLIPSE,
        5,
    )?;
    let mut hits = 0;
    for step in 0..360 {
        let (sin, cos) = f64::from(step).to_radians().sin_cos();
        for offset in -OUTLINE_BAND_PX..=OUTLINE_BAND_PX {
            let radius = f64::from(circle[2]) + f64::from(offset);
            let x = (f64::from(circle[0]) + radius * cos).round() as i32;
            let y = (f64::from(circle[1]) + radius * sin).round() as i32;
            let inside = x >= 0 && y >= 0 && x < near.cols() && y < near.rows();
            if inside && *near.at_2d::<u8>(y, x)? != 0 {
                hits += 1;
                break;
            }
        }
    }
    Ok(f64::from(hits) / 360.0)
}

/// What the circle check compares against: the template's strongest circle and the share of
/// its outline with an edge under it. It depends on the template alone, so a stored template
/// keeps it (see `Template`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleReference {
    circle: Vec3f,
    outline_share: f64,
}

impl CircleReference {
    /// Refused: a template with no circle under these parameters.
    pub fn of(template: &Mat, params: &CircleParams) -> Result<Self, VisionError> {
        let template_grey = grey(template)?;
        let Some(circle) = strongest_circle(&template_grey, params)? else {
            return Err(VisionError::UnsupportedImage {
                reason: "the template shows no circle with these parameters: pick another template or lower `votes`".into(),
            });
        };
        let outline_share = if params.min_outline_share > 0.0 {
            outline_share(&template_grey, circle, params.edge_threshold)?
        } else {
            0.0
        };
        Ok(Self {
            circle,
            outline_share,
        })
    }
}

/// The housing check: Hough circles in the template and in the located region (the same size);
/// damaged when their centres or radii differ by `tolerance_px` or more, when the region has no
/// circle, or when its outline is broken. The value is the larger of the centre distance and
/// the radius difference.
pub fn circle(
    region: &Mat,
    template: &Mat,
    params: &CircleParams,
) -> Result<CheckOutcome, VisionError> {
    circle_against(region, &CircleReference::of(template, params)?, params)
}

/// [`circle`] with the template's reference already measured.
pub fn circle_against(
    region: &Mat,
    reference: &CircleReference,
    params: &CircleParams,
) -> Result<CheckOutcome, VisionError> {
    let region_grey = grey(region)?;
    let expected = reference.outline_share;
    let reference = reference.circle;
    let Some(seen) = strongest_circle(&region_grey, params)? else {
        return Ok(CheckOutcome::new(
            false,
            None,
            "damaged: no circle found in the region".into(),
        ));
    };
    let centre_distance =
        f64::from(seen[0] - reference[0]).hypot(f64::from(seen[1] - reference[1]));
    let radius_difference = f64::from((seen[2] - reference[2]).abs());
    let value = centre_distance.max(radius_difference);
    let mut margins = vec![super::margin::at_most(value, params.tolerance_px)];
    if value >= params.tolerance_px {
        return Ok(CheckOutcome::new(
            false,
            Some(value),
            format!(
                "damaged: circle {centre_distance:.1} px off centre, radius {radius_difference:.1} px off (tolerance {:.1} px)",
                params.tolerance_px
            ),
        )
        .within(margins));
    }
    if params.min_outline_share > 0.0 {
        let share = outline_share(&region_grey, seen, params.edge_threshold)?;
        margins.push(super::margin::at_least(
            share,
            params.min_outline_share * expected,
        ));
        if share < params.min_outline_share * expected {
            return Ok(CheckOutcome::new(
                false,
                Some(value),
                format!(
                    "damaged: only {:.0}% of the circle's outline is there (template {:.0}%)",
                    share * 100.0,
                    expected * 100.0
                ),
            )
            .within(margins));
        }
    }
    Ok(CheckOutcome::new(
        true,
        Some(value),
        format!(
            "intact: circle r {:.1} px, {centre_distance:.1} px off centre",
            seen[2]
        ),
    )
    .within(margins))
}

/// Hough circles in a located template's region against the template.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircleStep {
    /// The locate step whose region is searched and whose template is the reference.
    pub locate: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clahe: Option<Clahe>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median: Option<i32>,
    pub min_radius_px: i32,
    pub max_radius_px: i32,
    /// Canny's upper threshold inside HoughCircles.
    #[serde(default = "defaults::edge_threshold")]
    pub edge_threshold: f64,
    /// Accumulator votes a circle needs.
    #[serde(default = "defaults::votes")]
    pub votes: f64,
    /// Damaged when the centres or radii differ by this much, pixels.
    #[serde(default = "defaults::circle_tolerance_px")]
    pub tolerance_px: f64,
    /// Damaged below this share of the template's outline with an edge under it.
    #[serde(default = "defaults::min_outline_share")]
    pub min_outline_share: f64,
}

impl References for CircleStep {
    fn needs(&self) -> Vec<(&'static str, &str)> {
        vec![("locate", &self.locate)]
    }
}

const RADIUS: Param = Param {
    name: "min_radius_px",
    ty: ParamType::Integer {
        min: 1.0,
        max: 10_000.0,
    },
    presence: Presence::Required,
    unit: "px",
    help: "Smallest circle radius searched.",
};

impl Described for CircleStep {
    const HELP: &'static str = "Hough circles in a located template's region against the template's own circle: damaged when the centre or radius is off by more than tolerance_px, or too little of the template's outline has an edge under it.";
    const PARAMS: &'static [Param] = &[
        Param {
            name: "locate",
            ty: ParamType::Step(&["locate"]),
            presence: Presence::Required,
            unit: "",
            help: "The earlier locate step whose region is searched and whose template is the reference.",
        },
        shared::CLAHE,
        shared::MEDIAN,
        RADIUS,
        Param {
            name: "max_radius_px",
            help: "Largest circle radius searched.",
            ..RADIUS
        },
        Param {
            name: "edge_threshold",
            ty: ParamType::Number {
                min: 1.0,
                max: 1000.0,
            },
            presence: Presence::Default(|| serde_json::json!(defaults::edge_threshold())),
            unit: "",
            help: "Canny's upper threshold inside HoughCircles: higher finds only crisper edges.",
        },
        Param {
            name: "votes",
            ty: ParamType::Number {
                min: 1.0,
                max: 10_000.0,
            },
            presence: Presence::Default(|| serde_json::json!(defaults::votes())),
            unit: "",
            help: "Accumulator votes a circle needs: lower finds fainter circles, and more false ones.",
        },
        Param {
            name: "tolerance_px",
            ty: ParamType::Number {
                min: 0.1,
                max: 1000.0,
            },
            presence: Presence::Default(|| serde_json::json!(defaults::circle_tolerance_px())),
            unit: "px",
            help: "Damaged when the centres or radii differ by more than this.",
        },
        Param {
            name: "min_outline_share",
            ty: ParamType::Number { min: 0.0, max: 1.0 },
            presence: Presence::Default(|| serde_json::json!(defaults::min_outline_share())),
            unit: "",
            help: "Damaged below this share of the template's outline with an edge under it.",
        },
    ];
}

impl CircleStep {
    pub(in crate::inspect) fn check(&self, checker: &mut Checker) {
        checker.preprocess(&self.preprocess());
        checker.check(
            self.max_radius_px >= self.min_radius_px,
            "max_radius_px",
            "needs min_radius_px <= max_radius_px",
        );
    }

    pub fn preprocess(&self) -> Preprocess {
        Preprocess {
            clahe: self.clahe,
            median: self.median,
        }
    }

    pub fn params(&self) -> CircleParams {
        CircleParams {
            min_radius_px: self.min_radius_px,
            max_radius_px: self.max_radius_px,
            edge_threshold: self.edge_threshold,
            votes: self.votes,
            tolerance_px: self.tolerance_px,
            min_outline_share: self.min_outline_share,
        }
    }
}
