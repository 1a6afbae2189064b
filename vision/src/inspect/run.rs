//! Running a task: its steps in order, each with the fixtures it names, every step's
//! measured value, reason and time, and the pass rule's verdict.

use std::borrow::Borrow;
use std::collections::HashMap;
use std::time::Instant;

use opencv::core::{Mat, Point, Rect};
use opencv::prelude::*;

use super::checks::{
    CheckOutcome, CircleReference, Fixture, blob_count, circle_against, color_diff, height_range,
    hue_segment, margin, position, region,
};
use super::locate::{Location, locate_template};
use super::preprocess::preprocess;
use super::task::{Step, StepKind, Task, Template};
use crate::{Cancel, VisionError};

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
    /// The region is another step's (a fixture's is its first template's), so an overlay
    /// that draws every step's region draws it once.
    pub borrowed_region: bool,
    pub found: Option<Location>,
    pub mask: Option<Mat>,
    /// How far inside the limits that decided its verdict the step's measurements lie, as a
    /// share of each limit's scale (`checks::margin`): at least 0 when it passed, at most 0
    /// when it failed; `None` where no limit decided (not run, nothing measured).
    pub margin: Option<f64>,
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
/// template is unknown) fails with the reason; only OpenCV failures and a cancel (checked
/// before every step, and inside the searches) end the run with an error.
pub fn run<T: Borrow<Template>>(
    task: &Task,
    image: &Mat,
    templates: &HashMap<String, T>,
    cancel: &Cancel,
) -> Result<TaskResult, VisionError> {
    let mut fixtures: HashMap<&str, Option<Located<'_>>> = HashMap::new();
    let mut steps = Vec::with_capacity(task.steps.len());
    for step in &task.steps {
        cancel.check()?;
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
            Ok(needed) => match run_step(step, image, templates, needed, cancel) {
                Ok(measured) => Ok(measured),
                Err(error @ (VisionError::OpenCv(_) | VisionError::Cancelled)) => {
                    return Err(error);
                }
                Err(error) => Err(error.to_string()),
            },
            Err(reason) => Err(reason),
        };
        let (outcome, looked_at, located) = match measured {
            Ok(measured) => measured,
            Err(reason) => (CheckOutcome::new(false, None, reason), None, None),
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
            borrowed_region: matches!(step.kind, StepKind::Fixture(_)),
            found: outcome.found,
            mask: outcome.mask,
            margin: outcome.margin,
            decides: task.pass.decides(&step.name),
        });
    }
    Ok(TaskResult {
        passed: task.pass.passed(&steps),
        steps,
    })
}

/// One step: its outcome, where it looked, and (for a successful locate) what later steps use.
fn run_step<'a, T: Borrow<Template>>(
    step: &Step,
    image: &Mat,
    templates: &'a HashMap<String, T>,
    needed: Vec<Located<'a>>,
    cancel: &Cancel,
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
        StepKind::Locate(step) => {
            let min_score = &step.min_score;
            let template = template_of(&step.template)?;
            let expected = fixture.map_rect(template.source_rect);
            let found = locate_template(
                image,
                template,
                Point::new(expected.x, expected.y),
                &step.params(),
                cancel,
            )?;
            let at = placed(&found, template);
            let passed = found.score >= *min_score;
            let mut result = CheckOutcome::new(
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
            )
            .within([margin::at_least(found.score, *min_score)]);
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
        StepKind::Fixture(_) => {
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
            let result = CheckOutcome::new(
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
        StepKind::Circle(step) => {
            let (before, params) = (&step.preprocess(), &step.params());
            let Some(&(_, at, template)) = needed.first() else {
                return Err(VisionError::UnsupportedImage {
                    reason: "circle needs its located template".into(),
                });
            };
            let seen = preprocess(&region(image, at)?, before)?;
            let reference = template
                .derived
                .circles
                .get_or_make((*before, *params), || {
                    CircleReference::of(&preprocess(&template.image, before)?, params)
                })?;
            (circle_against(&seen, &reference, params)?, Some(at), None)
        }
        StepKind::ColorDiff(step) => {
            let (before, params) = (&step.preprocess(), &step.params());
            let template = template_of(&step.template)?;
            let seen = preprocess(&fixture.warp(image, template.source_rect)?, before)?;
            let wanted = template
                .derived
                .preprocessed
                .get_or_make(*before, || preprocess(&template.image, before))?;
            (
                color_diff(&seen, &wanted, params)?,
                Some(fixture.map_rect(template.source_rect)),
                None,
            )
        }
        StepKind::HeightRange(step) => {
            let rect = fixture.map_rect(step.region);
            (
                height_range(&region(image, rect)?, &step.params())?,
                Some(rect),
                None,
            )
        }
        StepKind::Position(step) => {
            let template = template_of(&step.template)?;
            let result = position(
                image,
                template,
                template.source_rect,
                &fixture,
                &step.params(),
                cancel,
            )?;
            let at = result.found.map(|found| placed(&found, template));
            (result, at, None)
        }
        StepKind::BlobCount(step) => {
            let rect = fixture.map_rect(step.region);
            (
                blob_count(&region(image, rect)?, &step.params())?,
                Some(rect),
                None,
            )
        }
        StepKind::HueSegment(step) => {
            let rect = fixture.map_rect(step.region);
            (
                hue_segment(&region(image, rect)?, &step.params(), cancel)?,
                Some(rect),
                None,
            )
        }
    })
}
