//! Inspection tasks as data: a named, versioned list of steps with typed parameters, run on
//! one image against a set of templates, with every step's measured value, reason and time.
//!
//! Steps refer to each other by name: a `locate` step finds a template near where it was cut
//! and becomes a fixture; later steps name it to have their regions follow it. A step whose
//! fixture failed does not run and fails with that reason, so one missing housing gives one
//! clear cause rather than a cascade of misleading ones. The document form (TOML or JSON) and
//! its parsing live with the service; this is the typed, validated model and its runner.

use std::borrow::Borrow;
use std::collections::HashMap;
use std::time::Instant;

use opencv::core::{Mat, Point, Rect};
use opencv::prelude::*;

use super::checks::{
    BlobParams, CheckOutcome, CircleParams, ColorDiffParams, Fixture, HeightParams,
    HueSegmentParams, PositionParams, blob_count, circle, color_diff, height_range, hue_segment,
    position, region,
};
use super::locate::{LocateParams, Location, locate};
use super::preprocess::{Preprocess, preprocess};
use crate::VisionError;

/// A template and where it was cut in its source image (its expected place).
#[derive(Debug)]
pub struct Template {
    pub image: Mat,
    pub source_rect: Rect,
}

#[derive(Debug, Clone, PartialEq)]
pub enum StepKind {
    /// Find a template near its expected place (moved by `fixture` when given); fails below
    /// `min_score`. Later steps may use it as their fixture.
    Locate {
        template: String,
        fixture: Option<String>,
        params: LocateParams,
        min_score: f64,
    },
    /// A fixture from two located templates far apart: the first's place, and the turn of the
    /// line between them, which a single template tells poorly (a ring is nearly symmetric).
    Fixture { first: String, second: String },
    /// Hough circles in a located template's region against the template.
    Circle {
        locate: String,
        preprocess: Preprocess,
        params: CircleParams,
    },
    /// Colour difference of the template's place (fixtured) against the template.
    ColorDiff {
        template: String,
        fixture: Option<String>,
        preprocess: Preprocess,
        params: ColorDiffParams,
    },
    /// The screw's height in a region given in the reference image (fixtured).
    HeightRange {
        fixture: String,
        region: Rect,
        params: HeightParams,
    },
    /// A part located near its nominal place (fixtured): missing, displaced, rotated, differs.
    Position {
        template: String,
        fixture: Option<String>,
        params: PositionParams,
    },
    /// Blobs in a region of the reference image (fixtured).
    BlobCount {
        fixture: Option<String>,
        region: Rect,
        params: BlobParams,
    },
    /// Uniformly coloured objects in a region of the reference image (fixtured), by ROVIS's
    /// closed-loop hue segmentation.
    HueSegment {
        fixture: Option<String>,
        region: Rect,
        params: HueSegmentParams,
    },
}

impl StepKind {
    pub fn name(&self) -> &'static str {
        match self {
            StepKind::Locate { .. } => "locate",
            StepKind::Fixture { .. } => "fixture",
            StepKind::Circle { .. } => "circle",
            StepKind::ColorDiff { .. } => "color_diff",
            StepKind::HeightRange { .. } => "height_range",
            StepKind::Position { .. } => "position",
            StepKind::BlobCount { .. } => "blob_count",
            StepKind::HueSegment { .. } => "hue_segment",
        }
    }

    /// The earlier steps this one needs, with the field that names each.
    fn needs(&self) -> Vec<(&'static str, &str)> {
        match self {
            StepKind::Circle { locate, .. } => vec![("locate", locate)],
            StepKind::HeightRange { fixture, .. } => vec![("fixture", fixture)],
            StepKind::Fixture { first, second } => vec![("first", first), ("second", second)],
            StepKind::Locate { fixture, .. }
            | StepKind::ColorDiff { fixture, .. }
            | StepKind::Position { fixture, .. }
            | StepKind::BlobCount { fixture, .. }
            | StepKind::HueSegment { fixture, .. } => fixture
                .as_deref()
                .map(|fixture| ("fixture", fixture))
                .into_iter()
                .collect(),
        }
    }

    /// The region of the reference image the step looks at, for the kinds that take one.
    pub fn region(&self) -> Option<Rect> {
        match self {
            StepKind::HeightRange { region, .. }
            | StepKind::BlobCount { region, .. }
            | StepKind::HueSegment { region, .. } => Some(*region),
            _ => None,
        }
    }

    /// The template the step names, if it names one.
    pub fn template(&self) -> Option<&str> {
        match self {
            StepKind::Locate { template, .. }
            | StepKind::ColorDiff { template, .. }
            | StepKind::Position { template, .. } => Some(template),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub name: String,
    pub kind: StepKind,
}

/// Which steps' verdicts make the task's. Steps outside the rule still run and report what
/// they measured (a value to trend, a picture to look at), they just do not fail the part.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum PassRule {
    /// Every step must pass.
    #[default]
    All,
    /// Every one of these steps must pass.
    AllOf(Vec<String>),
    /// At least one of these must pass (alternatives, such as two variants of a part).
    AnyOf(Vec<String>),
}

impl PassRule {
    /// The steps the rule names (none for `All`).
    fn named(&self) -> &[String] {
        match self {
            PassRule::All => &[],
            PassRule::AllOf(steps) | PassRule::AnyOf(steps) => steps,
        }
    }

    /// Whether the step's verdict counts.
    pub fn decides(&self, step: &str) -> bool {
        matches!(self, PassRule::All) || self.named().iter().any(|named| named == step)
    }

    fn passed(&self, steps: &[StepResult]) -> bool {
        let mut deciding = steps.iter().filter(|step| step.decides);
        match self {
            PassRule::All | PassRule::AllOf(_) => deciding.all(|step| step.passed),
            PassRule::AnyOf(_) => deciding.any(|step| step.passed),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    pub name: String,
    pub steps: Vec<Step>,
    pub pass: PassRule,
}

/// One problem of a task, at the path of the offending field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    pub path: String,
    pub message: String,
}

impl Task {
    /// Every problem at once: empty or repeated step names, references to steps that do not
    /// come earlier or are not `locate` steps, and templates `known` does not have.
    pub fn violations(&self, known: impl Fn(&str) -> bool) -> Vec<Violation> {
        let mut violations = Vec::new();
        if self.steps.is_empty() {
            violations.push(Violation {
                path: "steps".into(),
                message: "a task needs at least one step".into(),
            });
        }
        let mut earlier: HashMap<&str, &StepKind> = HashMap::new();
        for (index, step) in self.steps.iter().enumerate() {
            let at = |field: &str| format!("steps[{index}].{field}");
            if step.name.is_empty() {
                violations.push(Violation {
                    path: at("name"),
                    message: "is empty".into(),
                });
            } else if earlier.contains_key(step.name.as_str()) {
                violations.push(Violation {
                    path: at("name"),
                    message: format!("'{}' names an earlier step too", step.name),
                });
            }
            for (field, needed) in step.kind.needs() {
                // A fixture field takes a located template or a two-template fixture; the
                // others (circle's `locate`, a fixture's `first`/`second`) a located template.
                let problem = match (field, earlier.get(needed)) {
                    (_, None) => Some(format!("no earlier step is named '{needed}'")),
                    ("fixture", Some(StepKind::Locate { .. } | StepKind::Fixture { .. })) => None,
                    (_, Some(StepKind::Locate { .. })) => None,
                    (_, Some(other)) => Some(format!(
                        "'{needed}' is a {} step; it must be a locate step{}",
                        other.name(),
                        if field == "fixture" {
                            " or a fixture step"
                        } else {
                            ""
                        }
                    )),
                };
                if let Some(message) = problem {
                    violations.push(Violation {
                        path: at(field),
                        message,
                    });
                }
            }
            if let Some(template) = step.kind.template()
                && !known(template)
            {
                violations.push(Violation {
                    path: at("template"),
                    message: format!("no template is named '{template}'"),
                });
            }
            earlier.insert(step.name.as_str(), &step.kind);
        }
        if !matches!(self.pass, PassRule::All) && self.pass.named().is_empty() {
            violations.push(Violation {
                path: "pass.steps".into(),
                message: "name at least one step (or leave `pass` out: every step counts)".into(),
            });
        }
        for (index, named) in self.pass.named().iter().enumerate() {
            if !earlier.contains_key(named.as_str()) {
                violations.push(Violation {
                    path: format!("pass.steps[{index}]"),
                    message: format!("no step is named '{named}'"),
                });
            }
        }
        violations
    }
}

/// What one step did.
#[derive(Debug)]
pub struct StepResult {
    pub name: String,
    pub kind: &'static str,
    pub passed: bool,
    pub value: Option<f64>,
    pub reason: String,
    pub millis: f64,
    /// Where the step looked (in the image), for overlays.
    pub region: Option<Rect>,
    pub found: Option<Location>,
    pub mask: Option<Mat>,
    /// Whether its verdict is part of the task's pass rule.
    pub decides: bool,
}

#[derive(Debug)]
pub struct TaskResult {
    /// The pass rule's verdict.
    pub passed: bool,
    pub steps: Vec<StepResult>,
}

/// A located template as later steps use it: the fixture, where it lies, the template.
type Located<'a> = (Fixture, Rect, &'a Template);

/// Runs `task` on `image`. A step that cannot measure (its region leaves the image, its
/// template is unknown) fails with the reason; only OpenCV failures end the run with an error.
pub fn run<T: Borrow<Template>>(
    task: &Task,
    image: &Mat,
    templates: &HashMap<String, T>,
) -> Result<TaskResult, VisionError> {
    let mut fixtures: HashMap<&str, Option<Located<'_>>> = HashMap::new();
    let mut steps = Vec::with_capacity(task.steps.len());
    for step in &task.steps {
        let started = Instant::now();
        // The fixtures (or located templates) this step needs, or why it cannot run.
        let needed: Result<Vec<Located<'_>>, String> = step
            .kind
            .needs()
            .into_iter()
            .map(|(_, name)| match fixtures.get(name) {
                Some(Some(found)) => Ok(*found),
                _ => Err(format!("not run: step '{name}' did not find its template")),
            })
            .collect();
        let measured = match needed {
            Ok(needed) => match run_step(step, image, templates, needed) {
                Ok(measured) => Ok(measured),
                Err(VisionError::OpenCv(error)) => return Err(VisionError::OpenCv(error)),
                Err(error) => Err(error.to_string()),
            },
            Err(reason) => Err(reason),
        };
        let (outcome, looked_at, located) = match measured {
            Ok(measured) => measured,
            Err(reason) => (
                CheckOutcome {
                    passed: false,
                    value: None,
                    reason,
                    found: None,
                    mask: None,
                },
                None,
                None,
            ),
        };
        fixtures.insert(step.name.as_str(), located);
        steps.push(StepResult {
            name: step.name.clone(),
            kind: step.kind.name(),
            passed: outcome.passed,
            value: outcome.value,
            reason: outcome.reason,
            millis: started.elapsed().as_secs_f64() * 1e3,
            region: looked_at,
            found: outcome.found,
            mask: outcome.mask,
            decides: task.pass.decides(&step.name),
        });
    }
    Ok(TaskResult {
        passed: task.pass.passed(&steps),
        steps,
    })
}

fn outcome(passed: bool, value: Option<f64>, reason: String) -> CheckOutcome {
    CheckOutcome {
        passed,
        value,
        reason,
        found: None,
        mask: None,
    }
}

/// One step: its outcome, where it looked, and (for a successful locate) what later steps use.
fn run_step<'a, T: Borrow<Template>>(
    step: &Step,
    image: &Mat,
    templates: &'a HashMap<String, T>,
    needed: Vec<Located<'a>>,
) -> Result<(CheckOutcome, Option<Rect>, Option<Located<'a>>), VisionError> {
    let template_of = |name: &str| {
        templates
            .get(name)
            .map(Borrow::borrow)
            .ok_or_else(|| VisionError::UnsupportedImage {
                reason: format!("no template '{name}'"),
            })
    };
    let fixture = needed
        .first()
        .map_or(Fixture::IDENTITY, |(fixture, _, _)| *fixture);
    let placed = |found: &Location, template: &Template| {
        Rect::new(
            found.top_left.x.round() as i32,
            found.top_left.y.round() as i32,
            template.image.cols(),
            template.image.rows(),
        )
    };
    Ok(match &step.kind {
        StepKind::Locate {
            template,
            params,
            min_score,
            ..
        } => {
            let template = template_of(template)?;
            let expected = fixture.map_rect(template.source_rect);
            let found = locate(
                image,
                &template.image,
                Point::new(expected.x, expected.y),
                params,
            )?;
            let at = placed(&found, template);
            let passed = found.score >= *min_score;
            let mut result = outcome(
                passed,
                Some(found.score),
                if passed {
                    format!(
                        "found at ({:.1}, {:.1}), turned {:.2}°, match {:.3}",
                        found.top_left.x, found.top_left.y, found.angle_deg, found.score
                    )
                } else {
                    format!(
                        "not found: best match {:.3} is under the minimum {min_score:.2}",
                        found.score
                    )
                },
            );
            result.found = Some(found);
            let located = passed.then(|| {
                (
                    Fixture::from_location(template.source_rect, &found),
                    at,
                    template,
                )
            });
            (result, Some(at), located)
        }
        StepKind::Fixture { .. } => {
            let [(first, at, template), (second, _, _)] = needed[..] else {
                return Err(VisionError::UnsupportedImage {
                    reason: "a fixture needs two located templates".into(),
                });
            };
            let (seen, reference) = (
                second.found - first.found,
                second.reference - first.reference,
            );
            if reference.norm() < 1.0 {
                return Err(VisionError::UnsupportedImage {
                    reason: "the two templates of a fixture must be apart".into(),
                });
            }
            // Counter-clockwise on screen (y down) is a negative mathematical angle.
            let turn = -(seen.y.atan2(seen.x) - reference.y.atan2(reference.x)).to_degrees();
            let turn = (turn + 180.0).rem_euclid(360.0) - 180.0;
            let fixture = Fixture {
                angle_deg: turn,
                ..first
            };
            let result = outcome(
                true,
                Some(turn),
                format!(
                    "turned {turn:.2}°, {:.1} px between the templates (reference {:.1})",
                    seen.norm(),
                    reference.norm()
                ),
            );
            (result, Some(at), Some((fixture, at, template)))
        }
        StepKind::Circle {
            preprocess: before,
            params,
            ..
        } => {
            let Some(&(_, at, template)) = needed.first() else {
                return Err(VisionError::UnsupportedImage {
                    reason: "circle needs its located template".into(),
                });
            };
            let seen = preprocess(&region(image, at)?, before)?;
            let wanted = preprocess(&template.image, before)?;
            (circle(&seen, &wanted, params)?, Some(at), None)
        }
        StepKind::ColorDiff {
            template,
            preprocess: before,
            params,
            ..
        } => {
            let template = template_of(template)?;
            let seen = preprocess(&fixture.warp(image, template.source_rect)?, before)?;
            let wanted = preprocess(&template.image, before)?;
            (
                color_diff(&seen, &wanted, params)?,
                Some(fixture.map_rect(template.source_rect)),
                None,
            )
        }
        StepKind::HeightRange {
            region: area,
            params,
            ..
        } => {
            let rect = fixture.map_rect(*area);
            (
                height_range(&region(image, rect)?, params)?,
                Some(rect),
                None,
            )
        }
        StepKind::Position {
            template, params, ..
        } => {
            let template = template_of(template)?;
            let result = position(
                image,
                &template.image,
                template.source_rect,
                &fixture,
                params,
            )?;
            let at = result.found.map(|found| placed(&found, template));
            (result, at, None)
        }
        StepKind::BlobCount {
            region: area,
            params,
            ..
        } => {
            let rect = fixture.map_rect(*area);
            (blob_count(&region(image, rect)?, params)?, Some(rect), None)
        }
        StepKind::HueSegment {
            region: area,
            params,
            ..
        } => {
            let rect = fixture.map_rect(*area);
            (
                hue_segment(&region(image, rect)?, params)?,
                Some(rect),
                None,
            )
        }
    })
}
