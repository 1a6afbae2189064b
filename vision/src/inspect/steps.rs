//! The step kinds, defined once: each kind is a struct of its parameters exactly as task
//! documents write them (TOML or JSON, read by [`super::document`]), with their defaults and
//! their allowed ranges, and the check parameters it runs with.
//!
//! A check kind's step struct lives with its check (`checks/<kind>.rs`): its fields, serde
//! defaults, ranges (`check`), references and the check parameters it runs with (`params`). This
//! file has the table of kinds, what every kind shares, and the two kinds that are no checks
//! (locate, fixture). docs/ARCHITECTURE.md has the recipe for a new kind.

use opencv::core::Rect;
use serde::{Deserialize, Deserializer, Serialize};

pub use super::checks::{
    BlobCountStep, CircleStep, ColorDiffStep, HeightRangeStep, HueSegmentStep, PositionStep,
};
use super::locate::{LocateParams, MatchMethod, RotationSearch};
use super::params::{Described, KindDescription, Limit, Param, ParamType, shared};
use super::preprocess::Preprocess;
use super::task::Violation;

/// The table of step kinds: each kind's name as documents write it, its variant, and the
/// struct of its parameters.
macro_rules! step_kinds {
    ($($kind:literal => $variant:ident($step:ident),)+) => {
        /// What a step does, with its parameters. Documents write the kind as `kind = "..."`
        /// beside the parameters; serialised alone, it is only its parameters (the step
        /// writes the kind and its name before them).
        #[derive(Debug, Clone, PartialEq, Serialize)]
        #[serde(untagged)]
        pub enum StepKind {
            $($variant($step),)+
        }

        impl StepKind {
            /// Every kind, as documents write them.
            pub const KINDS: &[&str] = &[$($kind),+];

            /// The kind as documents write it.
            pub fn name(&self) -> &'static str {
                match self {
                    $(StepKind::$variant(_) => $kind,)+
                }
            }

            /// A step's parameters (its table without `name` and `kind`) read as `kind`;
            /// `None` when no kind has that name. Taking the deserializer lets the caller
            /// track the path of a wrong field.
            pub fn deserialize_kind<'de, D: Deserializer<'de>>(
                kind: &str,
                parameters: D,
            ) -> Option<Result<Self, D::Error>> {
                match kind {
                    $($kind => Some($step::deserialize(parameters).map(StepKind::$variant)),)+
                    _ => None,
                }
            }

            /// The earlier steps this one needs, with the field that names each.
            pub(super) fn needs(&self) -> Vec<(&'static str, &str)> {
                match self {
                    $(StepKind::$variant(step) => step.needs(),)+
                }
            }

            /// The region of the reference image the step looks at, for the kinds that take
            /// one.
            pub fn region(&self) -> Option<Rect> {
                match self {
                    $(StepKind::$variant(step) => step.region(),)+
                }
            }

            /// The template the step names, if it names one.
            pub fn template(&self) -> Option<&str> {
                match self {
                    $(StepKind::$variant(step) => step.template(),)+
                }
            }

            /// Every kind with its parameters, for editors (the table each check reads).
            pub fn described() -> Vec<KindDescription> {
                vec![$(KindDescription {
                    name: $kind,
                    help: <$step as Described>::HELP,
                    params: <$step as Described>::PARAMS,
                    limits: <$step as Described>::LIMITS,
                },)+]
            }

            /// The kind's parameter table.
            pub fn params(&self) -> &'static [Param] {
                match self {
                    $(StepKind::$variant(_) => <$step as Described>::PARAMS,)+
                }
            }

            /// Parameters out of their ranges (the kind's table) or breaking a rule between
            /// them (the kind's `check`), at `at(field)`.
            pub(super) fn check_ranges(&self, at: &dyn Fn(&str) -> String) -> Vec<Violation> {
                let mut checker = Checker { at, violations: Vec::new() };
                // Serialising plain data to a JSON value cannot fail; non-finite numbers
                // become null, which the table check reports.
                if let Ok(written) = serde_json::to_value(self) {
                    checker.params("", self.params(), &written);
                }
                match self {
                    $(StepKind::$variant(step) => step.check(&mut checker),)+
                }
                checker.violations
            }
        }
    };
}

step_kinds! {
    "locate" => Locate(LocateStep),
    "fixture" => Fixture(FixtureStep),
    "circle" => Circle(CircleStep),
    "color_diff" => ColorDiff(ColorDiffStep),
    "height_range" => HeightRange(HeightRangeStep),
    "position" => Position(PositionStep),
    "blob_count" => BlobCount(BlobCountStep),
    "hue_segment" => HueSegment(HueSegmentStep),
}

/// What a kind's step refers to; a kind says only what it has.
pub(super) trait References {
    /// The earlier steps it needs, with the field that names each.
    fn needs(&self) -> Vec<(&'static str, &str)> {
        Vec::new()
    }

    /// The region of the reference image it looks at.
    fn region(&self) -> Option<Rect> {
        None
    }

    /// The template it names.
    fn template(&self) -> Option<&str> {
        None
    }
}

/// An optional `fixture` field as a need.
pub(super) fn fixture_need(fixture: &Option<String>) -> Vec<(&'static str, &str)> {
    fixture
        .as_deref()
        .map(|fixture| ("fixture", fixture))
        .into_iter()
        .collect()
}

/// Collects the violations of one step, each at its field's path.
pub(super) struct Checker<'a> {
    at: &'a dyn Fn(&str) -> String,
    violations: Vec<Violation>,
}

impl Checker<'_> {
    pub(super) fn check(&mut self, ok: bool, field: &str, message: impl Into<String>) {
        if !ok {
            self.violations.push(Violation {
                path: (self.at)(field),
                message: message.into(),
            });
        }
    }

    /// Every parameter of `params` present in `written` (a step's JSON form) inside its
    /// range; a region with a positive size.
    pub(super) fn params(&mut self, within: &str, params: &[Param], written: &serde_json::Value) {
        for param in params {
            let Some(value) = written.get(param.name) else {
                continue;
            };
            let field = format!("{within}{}", param.name);
            match param.ty {
                ParamType::Number { min, max } | ParamType::Integer { min, max } => {
                    match value.as_f64() {
                        Some(number) => self.check(
                            (min..=max).contains(&number),
                            &field,
                            format!("{number} is not in {min}..{max}"),
                        ),
                        None => self.check(false, &field, "must be a finite number"),
                    }
                }
                ParamType::Region => {
                    let ok = matches!(
                        serde_json::from_value::<[i64; 4]>(value.clone()),
                        Ok([x, y, width, height]) if x >= 0 && y >= 0 && width > 0 && height > 0
                    );
                    self.check(
                        ok,
                        &field,
                        "must be [x, y, width, height] with x, y >= 0 and a positive size",
                    );
                }
                ParamType::Table(inner) => self.params(&format!("{field}."), inner, value),
                ParamType::Boolean
                | ParamType::Step(_)
                | ParamType::Template
                | ParamType::Choice(_) => {}
            }
        }
    }

    /// The preprocessing's rules beyond its ranges.
    pub(super) fn preprocess(&mut self, preprocess: &Preprocess) {
        if let Some(size) = preprocess.median {
            self.check(
                size % 2 == 1,
                "median",
                format!("{size} is even: the aperture must be odd"),
            );
        }
    }

    pub(super) fn counts(&mut self, min_count: u32, max_count: u32) {
        self.check(
            min_count <= max_count,
            "max_count",
            "needs min_count <= max_count",
        );
    }
}

/// Find a template near its expected place (moved by `fixture` when given); fails below
/// `min_score`. Later steps may use it as their fixture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocateStep {
    pub template: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    /// How far the template's top-left corner may be from the expected one, pixels.
    #[serde(default = "defaults::locate_radius_px")]
    pub radius_px: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<MatchMethod>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationSearch>,
    #[serde(default = "defaults::min_score")]
    pub min_score: f64,
}

impl References for LocateStep {
    fn needs(&self) -> Vec<(&'static str, &str)> {
        fixture_need(&self.fixture)
    }

    fn template(&self) -> Option<&str> {
        Some(&self.template)
    }
}

impl Described for LocateStep {
    const HELP: &'static str = "Find a template near its expected place (moved by `fixture` when given); fails below `min_score`. Later steps may use it as their fixture.";
    const PARAMS: &'static [Param] = &[
        shared::TEMPLATE,
        shared::OPTIONAL_FIXTURE,
        shared::RADIUS_PX,
        shared::METHOD,
        shared::ROTATION,
        shared::MIN_SCORE,
    ];
    /// Its value is the match's score.
    const LIMITS: &'static [(&'static str, Limit)] = &[("min_score", Limit::Lower)];
}

impl LocateStep {
    /// Its ranges are all in its table.
    fn check(&self, _: &mut Checker) {}

    pub fn params(&self) -> LocateParams {
        search_params(self.method, self.radius_px, self.rotation)
    }
}

/// The template search a locate or position step writes: its method (the search's default
/// when left out), neighbourhood and rotation range.
pub(super) fn search_params(
    method: Option<MatchMethod>,
    radius_px: u32,
    rotation: Option<RotationSearch>,
) -> LocateParams {
    LocateParams {
        method: method.unwrap_or_default(),
        radius_px,
        rotation,
    }
}

/// A fixture from two located templates far apart: the first's place, and the turn of the
/// line between them, which a single template tells poorly (a ring is nearly symmetric).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureStep {
    pub first: String,
    pub second: String,
}

impl References for FixtureStep {
    fn needs(&self) -> Vec<(&'static str, &str)> {
        vec![("first", &self.first), ("second", &self.second)]
    }
}

const FIXTURE_FIRST: Param = Param {
    name: "first",
    ty: ParamType::Step(&["locate"]),
    presence: super::params::Presence::Required,
    unit: "",
    help: "The earlier locate step whose place the fixture takes.",
};

impl Described for FixtureStep {
    const HELP: &'static str = "A fixture from two located templates far apart: the first's place, and the turn of the line between them, which a single template tells poorly (a ring is nearly symmetric).";
    const PARAMS: &'static [Param] = &[
        FIXTURE_FIRST,
        Param {
            name: "second",
            help: "The earlier locate step, far from the first, that gives the turn.",
            ..FIXTURE_FIRST
        },
    ];
}

impl FixtureStep {
    /// Its references are checked with every step's.
    fn check(&self, _: &mut Checker) {}
}

/// Declares the defaults as the functions serde's `default = "..."` names.
macro_rules! defaults {
    ($($name:ident: $type:ty = $value:expr,)+) => {
        $(pub fn $name() -> $type {
            $value
        })+
    };
}

/// The defaults a document may leave out, the one place they are set (the check
/// parameters' own `Default`s use them too).
pub(crate) mod defaults {
    defaults! {
        locate_radius_px: u32 = 60,
        position_radius_px: u32 = 100,
        min_score: f64 = 0.6,
        edge_threshold: f64 = 100.0,
        votes: f64 = 40.0,
        circle_tolerance_px: f64 = 6.0,
        min_outline_share: f64 = 0.9,
        color_threshold: u8 = 40,
        tolerance_deg: f64 = 2.0,
        dark: bool = true,
        object_area_px: u32 = 200,
        hue_tolerance: u8 = 10,
        min_count: u32 = 1,
        max_count: u32 = 1000,
    }
}

/// A rectangle as documents write it: `[x, y, width, height]`.
pub(super) mod rect_array {
    use opencv::core::Rect;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(rect: &Rect, serializer: S) -> Result<S::Ok, S::Error> {
        [rect.x, rect.y, rect.width, rect.height].serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Rect, D::Error> {
        let [x, y, width, height] = <[i32; 4]>::deserialize(deserializer)?;
        Ok(Rect::new(x, y, width, height))
    }
}
