//! The inspection task document: what users write (TOML, or JSON through the API), parsed
//! with the path of any wrong field, checked for every semantic problem at once, and turned
//! into the vision crate's typed [`Task`].
//!
//! ```toml
//! name = "screw"
//! description = "adjusting screw height above its base"
//! [[steps]]
//! name = "base"
//! kind = "locate"
//! template = "screw_base"
//! [[steps]]
//! name = "height"
//! kind = "height_range"
//! fixture = "base"
//! region = [2934, 564, 140, 520]   # x, y, width, height in the template's source image
//! min = 270
//! max = 320
//! ```

use opencv::core::Rect;
use rovis_vision::inspect::checks::{
    BlobParams, CircleParams, ColorDiffParams, Comparison, HeightParams, HueSegmentParams,
    PositionParams,
};
use rovis_vision::inspect::{
    Clahe, LocateParams, MatchMethod, PassRule, Preprocess, RotationSearch, Step, StepKind, Task,
};
use serde::{Deserialize, Serialize};

use crate::error::{FieldViolation, ServiceError};

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskDocument {
    pub name: String,
    pub description: String,
    /// Which steps decide the verdict; absent: every step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pass: Option<PassDocument>,
    pub steps: Vec<StepDocument>,
}

/// `[pass]`: the steps whose verdicts make the task's (the others are measured and shown, and
/// do not fail the part), and whether `all` of them must pass or `any` one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassDocument {
    pub steps: Vec<String>,
    #[serde(default)]
    pub rule: PassMode,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PassMode {
    #[default]
    All,
    Any,
}

/// The document's top level as read, its steps still raw (each is parsed by its kind).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    pass: Option<PassDocument>,
    steps: Vec<serde_json::Value>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    CcoeffNormed,
    CcorrNormed,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationDocument {
    pub max_deg: f64,
    pub step_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaheDocument {
    pub clip_limit: f64,
    pub tiles: i32,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    MeanAbsDiff,
    OneMinusCorrelation,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareDocument {
    pub metric: Metric,
    pub max: f64,
}

fn default_radius() -> u32 {
    60
}
fn default_part_radius() -> u32 {
    100
}
fn default_min_score() -> f64 {
    0.6
}
fn default_edge_threshold() -> f64 {
    100.0
}
fn default_votes() -> f64 {
    40.0
}
fn default_circle_tolerance() -> f64 {
    6.0
}
fn default_outline_share() -> f64 {
    0.9
}
fn default_threshold() -> u8 {
    40
}
fn default_tolerance_deg() -> f64 {
    2.0
}
fn default_true() -> bool {
    true
}

/// One step; `kind` says which, the other fields are that kind's parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StepDocument {
    Locate(LocateStep),
    Fixture(FixtureStep),
    Circle(CircleStep),
    ColorDiff(ColorDiffStep),
    HeightRange(HeightRangeStep),
    Position(PositionStep),
    BlobCount(BlobCountStep),
    HueSegment(HueSegmentStep),
}

/// The kinds as documents name them, with a parser each: the step's table without its `kind`,
/// deserialised with the path of a wrong field.
type StepParser =
    fn(serde_json::Value) -> Result<StepDocument, serde_path_to_error::Error<serde_json::Error>>;

fn step_parsers() -> [(&'static str, StepParser); 8] {
    fn parse<T: serde::de::DeserializeOwned>(
        value: serde_json::Value,
        wrap: fn(T) -> StepDocument,
    ) -> Result<StepDocument, serde_path_to_error::Error<serde_json::Error>> {
        serde_path_to_error::deserialize(value).map(wrap)
    }
    [
        ("locate", |value| parse(value, StepDocument::Locate)),
        ("fixture", |value| parse(value, StepDocument::Fixture)),
        ("circle", |value| parse(value, StepDocument::Circle)),
        ("color_diff", |value| parse(value, StepDocument::ColorDiff)),
        ("height_range", |value| {
            parse(value, StepDocument::HeightRange)
        }),
        ("position", |value| parse(value, StepDocument::Position)),
        ("blob_count", |value| parse(value, StepDocument::BlobCount)),
        ("hue_segment", |value| {
            parse(value, StepDocument::HueSegment)
        }),
    ]
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocateStep {
    pub name: String,
    pub template: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(default = "default_radius")]
    pub radius_px: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<Method>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationDocument>,
    #[serde(default = "default_min_score")]
    pub min_score: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureStep {
    pub name: String,
    pub first: String,
    pub second: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircleStep {
    pub name: String,
    pub locate: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clahe: Option<ClaheDocument>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median: Option<i32>,
    pub min_radius_px: i32,
    pub max_radius_px: i32,
    #[serde(default = "default_edge_threshold")]
    pub edge_threshold: f64,
    #[serde(default = "default_votes")]
    pub votes: f64,
    #[serde(default = "default_circle_tolerance")]
    pub tolerance_px: f64,
    #[serde(default = "default_outline_share")]
    pub min_outline_share: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorDiffStep {
    pub name: String,
    pub template: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clahe: Option<ClaheDocument>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median: Option<i32>,
    #[serde(default = "default_threshold")]
    pub threshold: u8,
    pub max_pixels: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightRangeStep {
    pub name: String,
    pub fixture: String,
    pub region: [i32; 4],
    pub min: f64,
    pub max: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mm_per_px: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionStep {
    pub name: String,
    pub template: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(default = "default_part_radius")]
    pub radius_px: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<Method>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationDocument>,
    #[serde(default = "default_min_score")]
    pub min_score: f64,
    /// Exactly one of `tolerance_px` and `tolerance_mm` (which needs `mm_per_px`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance_px: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mm_per_px: Option<f64>,
    #[serde(default = "default_tolerance_deg")]
    pub tolerance_deg: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compare: Option<CompareDocument>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlobCountStep {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    pub region: [i32; 4],
    #[serde(default = "default_true")]
    pub dark: bool,
    pub min_area_px: i32,
    pub min_count: u32,
    pub max_count: u32,
}

/// Uniformly coloured objects in a region, found by the closed loop; `hue` (OpenCV's 0..179)
/// with `hue_tolerance` counts only objects of that colour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HueSegmentStep {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    pub region: [i32; 4],
    #[serde(default = "default_object_area")]
    pub min_area_px: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hue: Option<u8>,
    #[serde(default = "default_hue_tolerance")]
    pub hue_tolerance: u8,
    #[serde(default = "default_one")]
    pub min_count: u32,
    #[serde(default = "default_many")]
    pub max_count: u32,
}

fn default_object_area() -> u32 {
    200
}
fn default_hue_tolerance() -> u8 {
    10
}
fn default_one() -> u32 {
    1
}
fn default_many() -> u32 {
    1000
}

/// Collects violations with their paths.
#[derive(Debug, Default)]
struct Checker {
    violations: Vec<FieldViolation>,
}

impl Checker {
    fn check(&mut self, ok: bool, path: String, message: impl Into<String>) {
        if !ok {
            self.violations.push(FieldViolation {
                field: path,
                description: message.into(),
            });
        }
    }

    fn range(&mut self, value: f64, low: f64, high: f64, path: String) {
        self.check(
            value.is_finite() && (low..=high).contains(&value),
            path,
            format!("{value} is not in {low}..{high}"),
        );
    }
}

fn method(method: Option<Method>) -> MatchMethod {
    match method {
        Some(Method::CcorrNormed) => MatchMethod::CcorrNormed,
        _ => MatchMethod::CcoeffNormed,
    }
}

fn rotation(
    rotation: Option<RotationDocument>,
    at: &dyn Fn(&str) -> String,
    checker: &mut Checker,
) -> Option<RotationSearch> {
    rotation.map(|rotation| {
        checker.range(rotation.max_deg, 0.0, 30.0, at("rotation.max_deg"));
        checker.range(rotation.step_deg, 0.1, 30.0, at("rotation.step_deg"));
        RotationSearch {
            max_deg: rotation.max_deg,
            step_deg: rotation.step_deg,
        }
    })
}

fn preprocess(
    clahe: Option<ClaheDocument>,
    median: Option<i32>,
    at: &dyn Fn(&str) -> String,
    checker: &mut Checker,
) -> Preprocess {
    if let Some(clahe) = clahe {
        checker.range(clahe.clip_limit, 0.1, 40.0, at("clahe.clip_limit"));
        checker.range(f64::from(clahe.tiles), 1.0, 64.0, at("clahe.tiles"));
    }
    if let Some(size) = median {
        checker.check(
            (3..=15).contains(&size) && size % 2 == 1,
            at("median"),
            format!("{size} is not an odd aperture from 3 to 15"),
        );
    }
    Preprocess {
        clahe: clahe.map(|clahe| Clahe {
            clip_limit: clahe.clip_limit,
            tiles: clahe.tiles,
        }),
        median,
    }
}

fn region(value: [i32; 4], path: String, checker: &mut Checker) -> Rect {
    let [x, y, width, height] = value;
    checker.check(
        x >= 0 && y >= 0 && width > 0 && height > 0,
        path,
        "must be [x, y, width, height] with x, y >= 0 and a positive size",
    );
    Rect::new(x, y, width, height)
}

impl TaskDocument {
    /// Parses TOML, naming the field of a type error (a syntax error names `document`, with
    /// the line and column).
    pub fn from_toml(text: &str) -> Result<Self, ServiceError> {
        let table: toml::Table = toml::from_str(text)
            .map_err(|error| ServiceError::invalid("document", error.to_string()))?;
        let value = serde_json::to_value(table)
            .map_err(|error| ServiceError::invalid("document", error.to_string()))?;
        Self::from_value(value)
    }

    pub fn from_json(text: &str) -> Result<Self, ServiceError> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|error| ServiceError::invalid("document", error.to_string()))?;
        Self::from_value(value)
    }

    /// The document from its JSON form: the top level, then each step by its `kind`, every
    /// error with the path of its field.
    pub fn from_value(value: serde_json::Value) -> Result<Self, ServiceError> {
        let raw: RawTask = serde_path_to_error::deserialize(value).map_err(|error| {
            ServiceError::invalid(
                path_or(&error.path().to_string(), "document"),
                error.inner().to_string(),
            )
        })?;
        let parsers = step_parsers();
        let kinds: Vec<&str> = parsers.iter().map(|(kind, _)| *kind).collect();
        let mut steps = Vec::with_capacity(raw.steps.len());
        for (index, mut step) in raw.steps.into_iter().enumerate() {
            let at = format!("steps[{index}]");
            let kind = step
                .as_object_mut()
                .and_then(|table| table.remove("kind"))
                .and_then(|kind| kind.as_str().map(str::to_owned))
                .ok_or_else(|| {
                    ServiceError::invalid(
                        format!("{at}.kind"),
                        format!("is required: one of {}", kinds.join(", ")),
                    )
                })?;
            let (_, parse) = parsers
                .iter()
                .find(|(name, _)| *name == kind)
                .ok_or_else(|| {
                    ServiceError::invalid(
                        format!("{at}.kind"),
                        format!("'{kind}' is not a step kind; one of {}", kinds.join(", ")),
                    )
                })?;
            steps.push(parse(step).map_err(|error| {
                let inner = error.path().to_string();
                ServiceError::invalid(
                    if inner == "." || inner.is_empty() {
                        at.clone()
                    } else {
                        format!("{at}.{inner}")
                    },
                    error.inner().to_string(),
                )
            })?);
        }
        Ok(Self {
            name: raw.name,
            description: raw.description,
            pass: raw.pass,
            steps,
        })
    }

    /// The canonical stored form.
    pub fn to_toml(&self) -> Result<String, ServiceError> {
        toml::to_string(self)
            .map_err(|error| ServiceError::Internal(format!("task to TOML: {error}")))
    }

    /// The typed task, or every violation at once (name, parameters, references, templates
    /// `known` lacks).
    pub fn to_task(&self, known: impl Fn(&str) -> bool) -> Result<Task, ServiceError> {
        let mut checker = Checker::default();
        checker.check(
            crate::config::is_safe_name(&self.name),
            "name".into(),
            format!(
                "'{}' must be 1..64 lowercase letters, digits, '-' or '_'",
                self.name
            ),
        );
        checker.check(
            self.description.chars().count() <= 500,
            "description".into(),
            "is longer than 500 characters",
        );
        checker.check(
            self.steps.len() <= 64,
            "steps".into(),
            "a task has at most 64 steps",
        );
        let steps: Vec<Step> = self
            .steps
            .iter()
            .enumerate()
            .map(|(index, step)| step.to_step(index, &mut checker))
            .collect();
        let task = Task {
            name: self.name.clone(),
            steps,
            pass: match &self.pass {
                None => PassRule::All,
                Some(PassDocument {
                    steps,
                    rule: PassMode::All,
                }) => PassRule::AllOf(steps.clone()),
                Some(PassDocument {
                    steps,
                    rule: PassMode::Any,
                }) => PassRule::AnyOf(steps.clone()),
            },
        };
        for violation in task.violations(known) {
            checker.violations.push(FieldViolation {
                field: violation.path,
                description: violation.message,
            });
        }
        if checker.violations.is_empty() {
            Ok(task)
        } else {
            Err(ServiceError::InvalidArgument {
                violations: checker.violations,
            })
        }
    }
}

impl StepDocument {
    pub fn name(&self) -> &str {
        match self {
            StepDocument::Locate(LocateStep { name, .. })
            | StepDocument::Fixture(FixtureStep { name, .. })
            | StepDocument::Circle(CircleStep { name, .. })
            | StepDocument::ColorDiff(ColorDiffStep { name, .. })
            | StepDocument::HeightRange(HeightRangeStep { name, .. })
            | StepDocument::Position(PositionStep { name, .. })
            | StepDocument::BlobCount(BlobCountStep { name, .. })
            | StepDocument::HueSegment(HueSegmentStep { name, .. }) => name,
        }
    }

    /// The `kind` as written in documents.
    pub fn kind(&self) -> &'static str {
        match self {
            StepDocument::Locate(LocateStep { .. }) => "locate",
            StepDocument::Fixture(FixtureStep { .. }) => "fixture",
            StepDocument::Circle(CircleStep { .. }) => "circle",
            StepDocument::ColorDiff(ColorDiffStep { .. }) => "color_diff",
            StepDocument::HeightRange(HeightRangeStep { .. }) => "height_range",
            StepDocument::Position(PositionStep { .. }) => "position",
            StepDocument::BlobCount(BlobCountStep { .. }) => "blob_count",
            StepDocument::HueSegment(HueSegmentStep { .. }) => "hue_segment",
        }
    }

    /// The template the step names, if it names one.
    pub fn template(&self) -> Option<&str> {
        match self {
            StepDocument::Locate(LocateStep { template, .. })
            | StepDocument::ColorDiff(ColorDiffStep { template, .. })
            | StepDocument::Position(PositionStep { template, .. }) => Some(template),
            _ => None,
        }
    }

    fn to_step(&self, index: usize, checker: &mut Checker) -> Step {
        let at = |field: &str| format!("steps[{index}].{field}");
        let kind = match self.clone() {
            StepDocument::Locate(LocateStep {
                template,
                fixture,
                radius_px,
                method: chosen,
                rotation: turn,
                min_score,
                ..
            }) => {
                checker.range(f64::from(radius_px), 0.0, 2000.0, at("radius_px"));
                checker.range(min_score, 0.0, 1.0, at("min_score"));
                StepKind::Locate {
                    template,
                    fixture,
                    params: LocateParams {
                        method: method(chosen),
                        radius_px,
                        rotation: rotation(turn, &at, checker),
                    },
                    min_score,
                }
            }
            StepDocument::Fixture(FixtureStep { first, second, .. }) => {
                StepKind::Fixture { first, second }
            }
            StepDocument::Circle(CircleStep {
                locate,
                clahe,
                median,
                min_radius_px,
                max_radius_px,
                edge_threshold,
                votes,
                tolerance_px,
                min_outline_share,
                ..
            }) => {
                checker.check(
                    min_radius_px > 0 && max_radius_px >= min_radius_px,
                    at("max_radius_px"),
                    "needs 0 < min_radius_px <= max_radius_px",
                );
                checker.range(edge_threshold, 1.0, 1000.0, at("edge_threshold"));
                checker.range(votes, 1.0, 10_000.0, at("votes"));
                checker.range(tolerance_px, 0.1, 1000.0, at("tolerance_px"));
                checker.range(min_outline_share, 0.0, 1.0, at("min_outline_share"));
                StepKind::Circle {
                    locate,
                    preprocess: preprocess(clahe, median, &at, checker),
                    params: CircleParams {
                        min_radius_px,
                        max_radius_px,
                        edge_threshold,
                        votes,
                        tolerance_px,
                        min_outline_share,
                    },
                }
            }
            StepDocument::ColorDiff(ColorDiffStep {
                template,
                fixture,
                clahe,
                median,
                threshold,
                max_pixels,
                ..
            }) => StepKind::ColorDiff {
                template,
                fixture,
                preprocess: preprocess(clahe, median, &at, checker),
                params: ColorDiffParams {
                    threshold,
                    max_pixels,
                },
            },
            StepDocument::HeightRange(HeightRangeStep {
                fixture,
                region: area,
                min,
                max,
                mm_per_px,
                ..
            }) => {
                checker.check(
                    min.is_finite() && max.is_finite() && min <= max,
                    at("max"),
                    "needs min <= max",
                );
                if let Some(scale) = mm_per_px {
                    checker.range(scale, 1e-6, 1000.0, at("mm_per_px"));
                }
                StepKind::HeightRange {
                    fixture,
                    region: region(area, at("region"), checker),
                    params: HeightParams {
                        min,
                        max,
                        mm_per_px,
                    },
                }
            }
            StepDocument::Position(PositionStep {
                template,
                fixture,
                radius_px,
                method: chosen,
                rotation: turn,
                min_score,
                tolerance_px,
                tolerance_mm,
                mm_per_px,
                tolerance_deg,
                compare,
                ..
            }) => {
                checker.range(f64::from(radius_px), 0.0, 2000.0, at("radius_px"));
                checker.range(min_score, 0.0, 1.0, at("min_score"));
                checker.range(tolerance_deg, 0.0, 180.0, at("tolerance_deg"));
                if let Some(scale) = mm_per_px {
                    checker.range(scale, 1e-6, 1000.0, at("mm_per_px"));
                }
                let tolerance_px = match (tolerance_px, tolerance_mm, mm_per_px) {
                    (Some(pixels), None, _) => {
                        checker.range(pixels, 0.0, 10_000.0, at("tolerance_px"));
                        pixels
                    }
                    (None, Some(mm), Some(scale)) if scale > 0.0 => {
                        checker.range(mm, 0.0, 10_000.0, at("tolerance_mm"));
                        mm / scale
                    }
                    (None, Some(_), _) => {
                        checker.check(
                            false,
                            at("mm_per_px"),
                            "is required with tolerance_mm: the image's scale at the part",
                        );
                        0.0
                    }
                    (Some(_), Some(_), _) => {
                        checker.check(
                            false,
                            at("tolerance_mm"),
                            "give tolerance_px or tolerance_mm, not both",
                        );
                        0.0
                    }
                    (None, None, _) => {
                        checker.check(
                            false,
                            at("tolerance_px"),
                            "is required (or tolerance_mm with mm_per_px): how far the part may sit off its place",
                        );
                        0.0
                    }
                };
                StepKind::Position {
                    template,
                    fixture,
                    params: PositionParams {
                        locate: LocateParams {
                            method: method(chosen),
                            radius_px,
                            rotation: rotation(turn, &at, checker),
                        },
                        min_score,
                        tolerance_px,
                        tolerance_deg,
                        mm_per_px,
                        compare: compare.map(|compare| match compare.metric {
                            Metric::MeanAbsDiff => Comparison::MeanAbsDiff { max: compare.max },
                            Metric::OneMinusCorrelation => {
                                Comparison::OneMinusCorrelation { max: compare.max }
                            }
                        }),
                    },
                }
            }
            StepDocument::BlobCount(BlobCountStep {
                fixture,
                region: area,
                dark,
                min_area_px,
                min_count,
                max_count,
                ..
            }) => {
                checker.check(
                    min_count <= max_count,
                    at("max_count"),
                    "needs min_count <= max_count",
                );
                StepKind::BlobCount {
                    fixture,
                    region: region(area, at("region"), checker),
                    params: BlobParams {
                        dark,
                        min_area_px,
                        min_count,
                        max_count,
                    },
                }
            }
            StepDocument::HueSegment(HueSegmentStep {
                fixture,
                region: area,
                min_area_px,
                hue,
                hue_tolerance,
                min_count,
                max_count,
                ..
            }) => {
                checker.check(
                    min_count <= max_count,
                    at("max_count"),
                    "needs min_count <= max_count",
                );
                if let Some(hue) = hue {
                    checker.range(f64::from(hue), 0.0, 179.0, at("hue"));
                }
                checker.range(f64::from(hue_tolerance), 0.0, 90.0, at("hue_tolerance"));
                checker.range(f64::from(min_area_px), 1.0, 1e8, at("min_area_px"));
                StepKind::HueSegment {
                    fixture,
                    region: region(area, at("region"), checker),
                    params: HueSegmentParams {
                        min_area_px,
                        hue: hue.map(|hue| (hue, hue_tolerance)),
                        min_count,
                        max_count,
                    },
                }
            }
        };
        Step {
            name: self.name().to_owned(),
            kind,
        }
    }
}

/// The document with `STEP.PARAM=VALUE` overrides applied (values in TOML syntax), each
/// checked like the document itself; a bad override names `overrides[i]`.
pub fn with_overrides(
    document: &TaskDocument,
    overrides: &[(String, String, String)],
) -> Result<TaskDocument, ServiceError> {
    if overrides.is_empty() {
        return Ok(document.clone());
    }
    let mut value = serde_json::to_value(document)
        .map_err(|error| ServiceError::Internal(format!("task to JSON: {error}")))?;
    for (index, (step, parameter, raw)) in overrides.iter().enumerate() {
        let field = format!("overrides[{index}]");
        let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("value = {raw}"))
            .ok()
            .and_then(|mut table| table.remove("value"))
            .ok_or_else(|| {
                ServiceError::invalid(
                    field.clone(),
                    format!("'{raw}' is not a value (write numbers as 4 or 0.5, text in quotes)"),
                )
            })?;
        let steps = value
            .get_mut("steps")
            .and_then(serde_json::Value::as_array_mut)
            .ok_or_else(|| ServiceError::Internal("task without steps".into()))?;
        let target = steps
            .iter_mut()
            .find(|candidate| candidate.get("name").and_then(|name| name.as_str()) == Some(step))
            .ok_or_else(|| {
                ServiceError::invalid(field.clone(), format!("the task has no step '{step}'"))
            })?;
        if parameter == "name" || parameter == "kind" {
            return Err(ServiceError::invalid(
                field,
                "a step's name and kind cannot be overridden",
            ));
        }
        let json = serde_json::to_value(parsed)
            .map_err(|error| ServiceError::invalid(field.clone(), error.to_string()))?;
        if let Some(object) = target.as_object_mut() {
            object.insert(parameter.clone(), json);
        }
    }
    TaskDocument::from_value(value).map_err(|error| {
        ServiceError::invalid(
            "overrides",
            format!("the overridden task is invalid: {error}"),
        )
    })
}

fn path_or(path: &str, whole: &str) -> String {
    if path == "." || path.is_empty() {
        whole.to_owned()
    } else {
        path.to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCREW: &str = r#"
        name = "screw"
        [[steps]]
        name = "base"
        kind = "locate"
        template = "screw_base"
        [[steps]]
        name = "height"
        kind = "height_range"
        fixture = "base"
        region = [2934, 564, 140, 520]
        min = 270
        max = 320
    "#;

    fn violations(error: ServiceError) -> Vec<(String, String)> {
        match error {
            ServiceError::InvalidArgument { violations } => violations
                .into_iter()
                .map(|violation| (violation.field, violation.description))
                .collect(),
            other => panic!("expected field violations, got {other}"),
        }
    }

    /// The paths of what `to_task` refuses in a document that parses (the screw's template
    /// known).
    fn semantic_problems(document: &str) -> Vec<String> {
        let error = TaskDocument::from_toml(document)
            .unwrap()
            .to_task(|name| name == "screw_base")
            .unwrap_err();
        violations(error)
            .into_iter()
            .map(|(path, _)| path)
            .collect()
    }

    #[test]
    fn a_good_document_becomes_a_task_and_round_trips() {
        let document = TaskDocument::from_toml(SCREW).unwrap();
        let task = document.to_task(|name| name == "screw_base").unwrap();
        assert_eq!(task.steps.len(), 2);
        assert!(matches!(
            task.steps[0].kind,
            StepKind::Locate { min_score, params: LocateParams { radius_px: 60, .. }, .. } if min_score == 0.6
        ));
        let again = TaskDocument::from_toml(&document.to_toml().unwrap()).unwrap();
        assert_eq!(again, document);
        let json = serde_json::to_string(&document).unwrap();
        assert_eq!(TaskDocument::from_json(&json).unwrap(), document);
    }

    #[test]
    fn wrong_fields_are_named_by_path() {
        let typo = SCREW.replace("min = 270", "minimum = 270");
        let found = violations(TaskDocument::from_toml(&typo).unwrap_err());
        assert_eq!(found[0].0, "steps[1].minimum", "{found:?}");
        assert!(found[0].1.contains("expected one of"), "{found:?}");
        let wrong_type = SCREW.replace("min = 270", "min = \"low\"");
        let found = violations(TaskDocument::from_toml(&wrong_type).unwrap_err());
        assert_eq!(found[0].0, "steps[1].min", "{found:?}");
        let unknown_kind = SCREW.replace("kind = \"height_range\"", "kind = \"laser\"");
        let found = violations(TaskDocument::from_toml(&unknown_kind).unwrap_err());
        assert_eq!(found[0].0, "steps[1].kind", "{found:?}");
        assert!(
            found[0].1.contains("height_range"),
            "lists the kinds: {found:?}"
        );
        let json = violations(
            TaskDocument::from_json(
                r#"{"name": "x", "steps": [{"kind": "locate", "name": "a", "template": 5}]}"#,
            )
            .unwrap_err(),
        );
        assert_eq!(json[0].0, "steps[0].template", "{json:?}");
    }

    #[test]
    fn every_semantic_problem_comes_back_at_once() {
        let bad = SCREW
            .replace("name = \"screw\"", "name = \"../screw\"")
            .replace("min = 270", "min = 400")
            .replace(
                "template = \"screw_base\"",
                "template = \"screw_bass\"\nmin_score = 1.5",
            );
        assert_eq!(
            semantic_problems(&bad),
            [
                "name",
                "steps[0].min_score",
                "steps[1].max",
                "steps[0].template"
            ]
        );
    }

    #[test]
    fn a_hue_segment_step_takes_its_colour_and_counts_with_defaults_and_checks_them() {
        let with_colour = format!(
            "{SCREW}\n[[steps]]\nname = \"contact\"\nkind = \"hue_segment\"\nfixture = \"base\"\n\
             region = [2934, 1804, 640, 640]\nhue = 13\nmax_count = 1\n"
        );
        let task = TaskDocument::from_toml(&with_colour)
            .unwrap()
            .to_task(|name| name == "screw_base")
            .unwrap();
        let StepKind::HueSegment {
            params, fixture, ..
        } = &task.steps[2].kind
        else {
            panic!("{:?}", task.steps[2].kind);
        };
        assert_eq!(fixture.as_deref(), Some("base"));
        assert_eq!(
            (
                params.hue,
                params.min_count,
                params.max_count,
                params.min_area_px
            ),
            (Some((13, 10)), 1, 1, 200)
        );
        let bad = with_colour
            .replace("hue = 13", "hue = 200\nhue_tolerance = 95")
            .replace("max_count = 1", "min_count = 3\nmax_count = 1");
        assert_eq!(
            semantic_problems(&bad),
            [
                "steps[2].max_count",
                "steps[2].hue",
                "steps[2].hue_tolerance"
            ]
        );
    }

    #[test]
    fn a_pass_rule_names_the_deciding_steps_and_round_trips() {
        let ruled = SCREW.replace(
            "[[steps]]\n        name = \"base\"",
            "[pass]\n        steps = [\"height\"]\n        rule = \"any\"\n\n        [[steps]]\n        name = \"base\"",
        );
        let document = TaskDocument::from_toml(&ruled).unwrap();
        let task = document.to_task(|name| name == "screw_base").unwrap();
        assert_eq!(task.pass, PassRule::AnyOf(vec!["height".into()]));
        let again = TaskDocument::from_toml(&document.to_toml().unwrap()).unwrap();
        assert_eq!(again, document);
        let typo = ruled.replace("rule = \"any\"", "rule = \"most\"");
        let found = violations(TaskDocument::from_toml(&typo).unwrap_err());
        assert_eq!(found[0].0, "pass.rule", "{found:?}");
        let unknown = ruled.replace("steps = [\"height\"]", "steps = [\"height\", \"depth\"]");
        assert_eq!(semantic_problems(&unknown), ["pass.steps[1]"]);
        // Without `[pass]` every step decides.
        let plain = TaskDocument::from_toml(SCREW).unwrap();
        assert_eq!(
            plain.to_task(|name| name == "screw_base").unwrap().pass,
            PassRule::All
        );
    }

    #[test]
    fn a_position_tolerance_is_in_pixels_or_in_mm_with_a_scale() {
        let part = |tolerance: &str| {
            format!(
                "name = \"lwr\"\n[[steps]]\nname = \"part\"\nkind = \"position\"\ntemplate = \"lwr\"\n{tolerance}\n"
            )
        };
        let task = |tolerance: &str| {
            TaskDocument::from_toml(&part(tolerance))
                .unwrap()
                .to_task(|name| name == "lwr")
        };
        let in_mm = task("tolerance_mm = 2.0\nmm_per_px = 0.1").unwrap();
        let StepKind::Position { params, .. } = &in_mm.steps[0].kind else {
            panic!("{:?}", in_mm.steps[0].kind);
        };
        assert_eq!((params.tolerance_px, params.mm_per_px), (20.0, Some(0.1)));
        for (tolerance, path) in [
            ("tolerance_mm = 2.0", "steps[0].mm_per_px"),
            (
                "tolerance_px = 5\ntolerance_mm = 2.0\nmm_per_px = 0.1",
                "steps[0].tolerance_mm",
            ),
            ("", "steps[0].tolerance_px"),
        ] {
            let found = violations(task(tolerance).unwrap_err());
            assert_eq!(found[0].0, path, "{tolerance}: {found:?}");
        }
    }

    #[test]
    fn overrides_change_one_parameter_and_are_checked() {
        let document = TaskDocument::from_toml(SCREW).unwrap();
        let changed =
            with_overrides(&document, &[("height".into(), "max".into(), "330".into())]).unwrap();
        let StepDocument::HeightRange(HeightRangeStep { max, .. }) = &changed.steps[1] else {
            panic!("kind kept");
        };
        assert_eq!(*max, 330.0);
        let error =
            with_overrides(&document, &[("nope".into(), "max".into(), "1".into())]).unwrap_err();
        assert_eq!(violations(error)[0].0, "overrides[0]");
        let error = with_overrides(&document, &[("height".into(), "max".into(), "high".into())])
            .unwrap_err();
        assert_eq!(violations(error)[0].0, "overrides[0]");
        let error = with_overrides(
            &document,
            &[("height".into(), "max".into(), "\"high\"".into())],
        )
        .unwrap_err();
        assert_eq!(violations(error)[0].0, "overrides");
    }
}
