//! The LWR drive and bulb-holder check: a part located near its nominal place.

use opencv::core::{Mat, Point, Rect, no_array};
use opencv::prelude::*;

use super::super::locate::{MatchMethod, RotationSearch};
use super::super::params::{Described, Param, ParamType, Presence, shared};
use super::super::steps::{Checker, References, defaults, fixture_need, search_params};
use super::{CheckOutcome, Fixture, gain_matched, rect_center};
use crate::corners::grey;
use crate::inspect::locate::{LocateParams, Location, locate_template};
use crate::inspect::task::Template;
use crate::{Cancel, VisionError};
use serde::{Deserialize, Serialize};

/// How a located part is compared with its template beyond its place; documents write
/// `compare = { metric = "mean_abs_diff", max = 12 }`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "metric", rename_all = "snake_case", deny_unknown_fields)]
pub enum Comparison {
    /// Mean absolute grey difference after matching the brightness, 0..255.
    MeanAbsDiff { max: f64 },
    /// 1 - the location's correlation score, 0..1.
    OneMinusCorrelation { max: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionParams {
    pub locate: LocateParams,
    /// Below this score the part is missing.
    pub min_score: f64,
    /// Farther than this from its nominal place (fixtured) it is displaced, pixels.
    pub tolerance_px: f64,
    /// Turned more than this against the fixture it is rotated, degrees.
    pub tolerance_deg: f64,
    pub compare: Option<Comparison>,
    /// The image's scale at the part: with it the displacement is measured and reported in mm.
    pub mm_per_px: Option<f64>,
}

/// The LWR drive and bulb-holder check: the part's template is located near its nominal place
/// (`nominal`, where it was cut from the reference image, moved by the fixture); it fails as
/// missing, displaced, rotated, or different from the template. The value is the displacement
/// in pixels (in mm with `mm_per_px`).
pub fn position(
    image: &Mat,
    template: &Template,
    nominal: Rect,
    fixture: &Fixture,
    params: &PositionParams,
    cancel: &Cancel,
) -> Result<CheckOutcome, VisionError> {
    let expected = fixture.map_rect(nominal);
    let found = locate_template(
        image,
        template,
        Point::new(expected.x, expected.y),
        &params.locate,
        cancel,
    )?;
    let template = &template.image;
    let nominal_center = fixture.map(rect_center(nominal));
    let (scale, unit) = params.mm_per_px.map_or((1.0, "px"), |scale| (scale, "mm"));
    let displacement = (found.center - nominal_center).norm() * scale;
    let tolerance = params.tolerance_px * scale;
    let turn = found.angle_deg - fixture.angle_deg;
    // Judged in order (found, in place, upright, like the template): each limit reached adds its
    // margin, and the verdict's is the closest of them.
    let margins = [
        super::margin::at_least(found.score, params.min_score),
        super::margin::at_most(displacement, tolerance),
        super::margin::at_most(turn.abs(), params.tolerance_deg),
    ];
    let mut outcome = if found.score < params.min_score {
        CheckOutcome::new(
            false,
            None,
            format!(
                "missing: best match {:.2} is under the minimum {:.2}",
                found.score, params.min_score
            ),
        )
        .within(margins[..1].iter().copied())
    } else if displacement > tolerance {
        CheckOutcome::new(
            false,
            Some(displacement),
            format!(
                "displaced: {displacement:.1} {unit} from its place (tolerance {tolerance:.1} {unit})"
            ),
        )
        .within(margins[..2].iter().copied())
    } else if turn.abs() > params.tolerance_deg {
        CheckOutcome::new(
            false,
            Some(displacement),
            format!(
                "rotated: turned {turn:.1}° (tolerance {:.1}°)",
                params.tolerance_deg
            ),
        )
        .within(margins)
    } else {
        match params.compare {
            Some(comparison) => {
                let compared = compare(image, template, &found, comparison, displacement, unit)?;
                // No margin when the comparison could not be made (the part out of the image).
                let closest = compared
                    .margin
                    .map(|margin| margins.into_iter().fold(margin, f64::min));
                CheckOutcome {
                    margin: closest,
                    ..compared
                }
            }
            None => CheckOutcome::new(
                true,
                Some(displacement),
                format!(
                    "in place: {displacement:.1} {unit} off, turned {turn:.1}°, match {:.2}",
                    found.score
                ),
            )
            .within(margins),
        }
    };
    outcome.found = Some(found);
    Ok(outcome)
}

fn compare(
    image: &Mat,
    template: &Mat,
    found: &Location,
    comparison: Comparison,
    displacement: f64,
    unit: &str,
) -> Result<CheckOutcome, VisionError> {
    let (difference, max, what) = match comparison {
        Comparison::OneMinusCorrelation { max } => (1.0 - found.score, max, "1 - correlation"),
        Comparison::MeanAbsDiff { max } => {
            let placed = Rect::new(
                found.top_left.x.round() as i32,
                found.top_left.y.round() as i32,
                template.cols(),
                template.rows(),
            );
            if placed & Rect::new(0, 0, image.cols(), image.rows()) != placed {
                return Ok(CheckOutcome::new(
                    false,
                    Some(displacement),
                    "the part reaches out of the image: cannot compare it".into(),
                ));
            }
            // The part as found, turned back and resampled at its subpixel place: a part turned
            // within tolerance compares like an upright one.
            let own = Rect::new(0, 0, template.cols(), template.rows());
            let part = Fixture {
                reference: rect_center(own),
                found: found.center,
                angle_deg: found.angle_deg,
            }
            .warp(image, own)?;
            let part = grey(&gain_matched(&part, template)?)?;
            let mut difference = Mat::default();
            opencv::core::absdiff(&part, &grey(template)?, &mut difference)?;
            (
                opencv::core::mean(&difference, &no_array())?[0],
                max,
                "mean difference",
            )
        }
    };
    let passed = difference <= max;
    Ok(CheckOutcome::new(
        passed,
        Some(displacement),
        if passed {
            format!("in place: {displacement:.1} {unit} off, {what} {difference:.3}")
        } else {
            format!("differs from the template: {what} {difference:.3} over {max:.3}")
        },
    )
    .within([super::margin::at_most(difference, max)]))
}

/// A part located near its nominal place (fixtured): missing, displaced, rotated, differs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionStep {
    pub template: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(default = "defaults::position_radius_px")]
    pub radius_px: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<MatchMethod>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationSearch>,
    /// Below this score the part is missing.
    #[serde(default = "defaults::min_score")]
    pub min_score: f64,
    /// How far the part may sit off its place: exactly one of `tolerance_px` and
    /// `tolerance_mm` (which needs `mm_per_px`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance_px: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance_mm: Option<f64>,
    /// The image's scale at the part: with it the displacement is reported in mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mm_per_px: Option<f64>,
    /// Turned more than this against the fixture it is rotated, degrees.
    #[serde(default = "defaults::tolerance_deg")]
    pub tolerance_deg: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compare: Option<Comparison>,
}

impl References for PositionStep {
    fn needs(&self) -> Vec<(&'static str, &str)> {
        fixture_need(&self.fixture)
    }

    fn template(&self) -> Option<&str> {
        Some(&self.template)
    }
}

const TOLERANCE_PX: Param = Param {
    name: "tolerance_px",
    ty: ParamType::Number {
        min: 0.0,
        max: 10_000.0,
    },
    presence: Presence::Optional,
    unit: "px",
    help: "How far the part may sit off its place, pixels (give this or tolerance_mm).",
};

impl Described for PositionStep {
    const HELP: &'static str = "A part located near its nominal place (fixtured): missing below min_score, displaced beyond its tolerance, rotated beyond tolerance_deg, or different from its template by compare.";
    const PARAMS: &'static [Param] = &[
        shared::TEMPLATE,
        shared::OPTIONAL_FIXTURE,
        Param {
            presence: Presence::Default(|| serde_json::json!(defaults::position_radius_px())),
            ..shared::RADIUS_PX
        },
        shared::METHOD,
        shared::ROTATION,
        Param {
            help: "Correlation the best match needs; below it the part is missing.",
            ..shared::MIN_SCORE
        },
        TOLERANCE_PX,
        Param {
            name: "tolerance_mm",
            unit: "mm",
            help: "How far the part may sit off its place, millimetres (needs mm_per_px; give this or tolerance_px).",
            ..TOLERANCE_PX
        },
        shared::MM_PER_PX,
        Param {
            name: "tolerance_deg",
            ty: ParamType::Number {
                min: 0.0,
                max: 180.0,
            },
            presence: Presence::Default(|| serde_json::json!(defaults::tolerance_deg())),
            unit: "deg",
            help: "Turned more than this against the fixture it is rotated.",
        },
        Param {
            name: "compare",
            ty: ParamType::Table(&[
                Param {
                    name: "metric",
                    ty: ParamType::Choice(&["mean_abs_diff", "one_minus_correlation"]),
                    presence: Presence::Required,
                    unit: "",
                    help: "mean_abs_diff: mean absolute grey difference after matching the brightness (0..255); one_minus_correlation: 1 - the match's score (0..1).",
                },
                Param {
                    name: "max",
                    ty: ParamType::Number {
                        min: 0.0,
                        max: 255.0,
                    },
                    presence: Presence::Required,
                    unit: "",
                    help: "The part differs above this.",
                },
            ]),
            presence: Presence::Optional,
            unit: "",
            help: "Compare the located part with its template beyond its place; left out, only place and turn count.",
        },
    ];
}

impl PositionStep {
    pub(in crate::inspect) fn check(&self, checker: &mut Checker) {
        match (self.tolerance_px, self.tolerance_mm, self.mm_per_px) {
            (Some(_), None, _) | (None, Some(_), Some(_)) => {}
            (None, Some(_), None) => checker.check(
                false,
                "mm_per_px",
                "is required with tolerance_mm: the image's scale at the part",
            ),
            (Some(_), Some(_), _) => checker.check(
                false,
                "tolerance_mm",
                "give tolerance_px or tolerance_mm, not both",
            ),
            (None, None, _) => checker.check(
                false,
                "tolerance_px",
                "is required (or tolerance_mm with mm_per_px): how far the part may sit off its place",
            ),
        }
    }

    /// The check's parameters; the tolerance in pixels (from millimetres at `mm_per_px`).
    pub fn params(&self) -> PositionParams {
        let tolerance_px = match (self.tolerance_px, self.tolerance_mm, self.mm_per_px) {
            (Some(pixels), _, _) => pixels,
            (None, Some(mm), Some(scale)) if scale > 0.0 => mm / scale,
            _ => 0.0,
        };
        PositionParams {
            locate: search_params(self.method, self.radius_px, self.rotation),
            min_score: self.min_score,
            tolerance_px,
            tolerance_deg: self.tolerance_deg,
            compare: self.compare,
            mm_per_px: self.mm_per_px,
        }
    }
}
