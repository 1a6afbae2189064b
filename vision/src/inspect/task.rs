//! Inspection tasks as data: a named, versioned list of steps with typed parameters, run on
//! one image against a set of templates, with every step's measured value, reason and time.
//!
//! Steps refer to each other by name: a `locate` step finds a template near where it was cut
//! and becomes a fixture; later steps name it to have their regions follow it. A step whose
//! fixture failed does not run and fails with that reason, so one missing housing gives one
//! clear cause rather than a cascade of misleading ones. This is the one task model: the
//! kinds and their parameters are in [`super::steps`], documents (TOML or JSON) are read by
//! [`super::document`] and written by serde, and [`Task::violations`] checks them.

use std::collections::HashMap;

use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use serde::{Deserialize, Serialize};

use super::checks::{CircleParams, CircleReference};
use super::locate::{Prepared, PreparedKey};
use super::memo::Memo;
use super::preprocess::Preprocess;
use super::run::StepResult;
pub use super::steps::StepKind;

/// A template and where it was cut in its source image (its expected place).
#[derive(Debug)]
pub struct Template {
    pub image: Mat,
    pub source_rect: Rect,
    /// What searches and checks derive from the image alone, kept for the next inspection.
    pub(super) derived: Derived,
}

impl Template {
    pub fn new(image: Mat, source_rect: Rect) -> Self {
        Self {
            image,
            source_rect,
            derived: Derived::default(),
        }
    }
}

/// Pixels of an image, of any type.
pub(crate) fn pixel_count(image: &Mat) -> u64 {
    u64::from(image.cols().unsigned_abs()) * u64::from(image.rows().unsigned_abs())
}

impl Template {
    /// Pixels the template holds: its image and the copies searches and checks derived from
    /// it (a rotation search keeps a turned pyramid per angle, which can be hundreds of times
    /// the template), so that whoever keeps templates can hold them to a budget.
    pub fn resident_pixels(&self) -> u64 {
        pixel_count(&self.image)
            + self.derived.prepared.total(Prepared::pixels)
            + self.derived.preprocessed.total(pixel_count)
    }

    /// Drops the derived copies (they are made again when next needed).
    pub fn forget_derived(&self) {
        self.derived.prepared.clear();
        self.derived.circles.clear();
        self.derived.preprocessed.clear();
    }
}

#[derive(Debug, Default)]
pub(super) struct Derived {
    /// Turned and reduced for a search range (`locate_template`).
    pub(super) prepared: Memo<PreparedKey, Prepared>,
    /// Its own circle, for a circle check with this preprocessing and these parameters.
    pub(super) circles: Memo<(Preprocess, CircleParams), CircleReference>,
    /// Itself preprocessed, for a colour difference against a region preprocessed alike.
    pub(super) preprocessed: Memo<Preprocess, Mat>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub name: String,
    pub kind: StepKind,
}

/// A step as documents write it: `kind`, `name`, then the kind's parameters in one table (the
/// order stored documents have always had, so an unchanged task stays one version).
impl Serialize for Step {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Flat<'a> {
            kind: &'static str,
            name: &'a str,
            #[serde(flatten)]
            parameters: &'a StepKind,
        }
        Flat {
            kind: self.kind.name(),
            name: &self.name,
            parameters: &self.kind,
        }
        .serialize(serializer)
    }
}

/// Which steps' verdicts make the task's. Steps outside the rule still run and report what
/// they measured (a value to trend, a picture to look at), they just do not fail the part.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "PassTable", into = "PassTable")]
pub enum PassRule {
    /// Every step must pass.
    #[default]
    All,
    /// Every one of these steps must pass.
    AllOf(Vec<String>),
    /// At least one of these must pass (alternatives, such as two variants of a part).
    AnyOf(Vec<String>),
}

/// `[pass]` as documents write it: the steps, and whether `all` of them must pass or `any`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PassTable {
    steps: Vec<String>,
    #[serde(default)]
    rule: PassMode,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum PassMode {
    #[default]
    All,
    Any,
}

impl From<PassTable> for PassRule {
    fn from(table: PassTable) -> Self {
        match table.rule {
            PassMode::All => PassRule::AllOf(table.steps),
            PassMode::Any => PassRule::AnyOf(table.steps),
        }
    }
}

impl From<PassRule> for PassTable {
    fn from(rule: PassRule) -> Self {
        match rule {
            // Documents leave `pass` out for this (the task skips it when serialising).
            PassRule::All => PassTable {
                steps: Vec::new(),
                rule: PassMode::All,
            },
            PassRule::AllOf(steps) => PassTable {
                steps,
                rule: PassMode::All,
            },
            PassRule::AnyOf(steps) => PassTable {
                steps,
                rule: PassMode::Any,
            },
        }
    }
}

impl PassRule {
    pub fn is_all(&self) -> bool {
        matches!(self, PassRule::All)
    }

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

    pub(super) fn passed(&self, steps: &[StepResult]) -> bool {
        let mut deciding = steps.iter().filter(|step| step.decides);
        match self {
            PassRule::All | PassRule::AllOf(_) => deciding.all(|step| step.passed),
            PassRule::AnyOf(_) => deciding.any(|step| step.passed),
        }
    }
}

/// What a version of the task must show over its golden set before it becomes the active
/// one (`[gate]`; absent: no false reject, margins of at least 0.05).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatePolicy {
    /// Golden images expected to pass that may fail, and the version still be activated.
    pub false_reject_budget: u32,
    /// A deciding step whose margin (`StepResult::margin`) lies closer than this to its limit,
    /// either side, on any golden image refuses the activation: that verdict could flip with
    /// the next part's noise.
    pub min_margin: f64,
}

impl Default for GatePolicy {
    fn default() -> Self {
        Self {
            false_reject_budget: 0,
            min_margin: 0.05,
        }
    }
}

impl GatePolicy {
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// The most false rejects a gate may allow.
const MAX_FALSE_REJECT_BUDGET: u32 = 10_000;

/// Which of the task's production results keep their frame, lossless, in the replay archive
/// (`[archive]`; absent: the failed ones). What is kept can be re-run later exactly as it ran
/// (ReplayInspection) and become golden images; the server's `archive.max_bytes` bounds the
/// whole archive, the oldest records going first.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArchivePolicy {
    pub keep: ArchiveKeep,
    /// With `keep = "sample"`: the share of passed results kept, 0..1 (every failed one is).
    pub share: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArchiveKeep {
    /// Every result.
    All,
    /// Failed results: the ones a quality engineer goes back to.
    Failed,
    /// Every failed result and `share` of the passed ones (a spread over the shift, for
    /// backtesting a tolerance on good parts too).
    Sample,
    /// None.
    None,
}

impl Default for ArchivePolicy {
    fn default() -> Self {
        Self {
            keep: ArchiveKeep::Failed,
            share: 0.1,
        }
    }
}

impl ArchivePolicy {
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Whether result `id` (its verdict `passed`) is kept. A sample is drawn from the id's
    /// hash, not a random generator: the same results are kept on every replay of a shift,
    /// and a share of 0.1 keeps about every tenth passed part, spread over the ids.
    pub fn keeps(&self, id: u64, passed: bool) -> bool {
        match self.keep {
            ArchiveKeep::All => true,
            ArchiveKeep::Failed => !passed,
            ArchiveKeep::None => false,
            ArchiveKeep::Sample => !passed || (spread(id) as f64) < self.share * u64::MAX as f64,
        }
    }
}

/// SplitMix64's finaliser: consecutive ids spread evenly over the u64 range.
fn spread(id: u64) -> u64 {
    let mut z = id.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A task as documents write it: name and description, which steps decide (`[pass]`,
/// absent: every step), what activation needs (`[gate]`), which results the replay archive
/// keeps (`[archive]`), then the `[[steps]]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Task {
    pub name: String,
    pub description: String,
    #[serde(skip_serializing_if = "PassRule::is_all")]
    pub pass: PassRule,
    #[serde(skip_serializing_if = "GatePolicy::is_default")]
    pub gate: GatePolicy,
    #[serde(skip_serializing_if = "ArchivePolicy::is_default")]
    pub archive: ArchivePolicy,
    pub steps: Vec<Step>,
}

/// One problem of a task, at the path of the offending field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    pub path: String,
    pub message: String,
}

impl Task {
    /// Every problem at once: parameters out of their ranges, empty or repeated step names,
    /// references to steps that do not come earlier or are not `locate` steps, and templates
    /// `known` does not have.
    pub fn violations(&self, known: impl Fn(&str) -> bool) -> Vec<Violation> {
        let mut violations = Vec::new();
        if !(0.0..=1.0).contains(&self.gate.min_margin) {
            violations.push(Violation {
                path: "gate.min_margin".into(),
                message: format!("{} is outside 0..1", self.gate.min_margin),
            });
        }
        if self.gate.false_reject_budget > MAX_FALSE_REJECT_BUDGET {
            violations.push(Violation {
                path: "gate.false_reject_budget".into(),
                message: format!("must be at most {MAX_FALSE_REJECT_BUDGET}"),
            });
        }
        if !(0.0..=1.0).contains(&self.archive.share) {
            violations.push(Violation {
                path: "archive.share".into(),
                message: format!("{} is outside 0..1", self.archive.share),
            });
        }
        if self.steps.is_empty() {
            violations.push(Violation {
                path: "steps".into(),
                message: "a task needs at least one step".into(),
            });
        }
        // Parameters first (each step's own), then how the steps refer to each other.
        for (index, step) in self.steps.iter().enumerate() {
            violations.extend(
                step.kind
                    .check_ranges(&|field: &str| format!("steps[{index}].{field}")),
            );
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
                    ("fixture", Some(StepKind::Locate(_) | StepKind::Fixture(_))) => None,
                    (_, Some(StepKind::Locate(_))) => None,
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
