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
use super::locate::{LocateParams, MAX_RADIUS_PX, MAX_ROTATION_DEG, MatchMethod, RotationSearch};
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

            /// Parameters out of their ranges, at `at(field)`.
            pub(super) fn check_ranges(&self, at: &dyn Fn(&str) -> String) -> Vec<Violation> {
                let mut checker = Checker { at, violations: Vec::new() };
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

    pub(super) fn range(&mut self, value: f64, low: f64, high: f64, field: &str) {
        self.check(
            value.is_finite() && (low..=high).contains(&value),
            field,
            format!("{value} is not in {low}..{high}"),
        );
    }

    pub(super) fn search(&mut self, radius_px: u32, rotation: Option<RotationSearch>) {
        self.range(
            f64::from(radius_px),
            0.0,
            f64::from(MAX_RADIUS_PX),
            "radius_px",
        );
        if let Some(rotation) = rotation {
            self.range(rotation.max_deg, 0.0, MAX_ROTATION_DEG, "rotation.max_deg");
            self.range(
                rotation.step_deg,
                0.1,
                MAX_ROTATION_DEG,
                "rotation.step_deg",
            );
        }
    }

    pub(super) fn preprocess(&mut self, preprocess: &Preprocess) {
        for (field, value, allowed) in preprocess.out_of_range() {
            self.check(false, field, format!("{value} is out of range: {allowed}"));
        }
    }

    pub(super) fn region(&mut self, region: Rect) {
        self.check(
            region.x >= 0 && region.y >= 0 && region.width > 0 && region.height > 0,
            "region",
            "must be [x, y, width, height] with x, y >= 0 and a positive size",
        );
    }

    pub(super) fn counts(&mut self, min_count: u32, max_count: u32) {
        self.check(
            min_count <= max_count,
            "max_count",
            "needs min_count <= max_count",
        );
    }

    pub(super) fn scale(&mut self, mm_per_px: Option<f64>) {
        if let Some(scale) = mm_per_px {
            self.range(scale, 1e-6, 1000.0, "mm_per_px");
        }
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

impl LocateStep {
    fn check(&self, checker: &mut Checker) {
        checker.search(self.radius_px, self.rotation);
        checker.range(self.min_score, 0.0, 1.0, "min_score");
    }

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

impl FixtureStep {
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
