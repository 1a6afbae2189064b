//! The step kinds, defined once: each kind is a struct of its parameters exactly as task
//! documents write them (TOML or JSON, read by [`super::document`]), with their defaults and
//! their allowed ranges, and the check parameters it runs with.
//!
//! A new check kind is: its check in `checks/`, a line in the table below with its struct and
//! `check`/`params` here, its arm in `run.rs`, and its cost in `cost.rs` (docs/ARCHITECTURE.md
//! has the recipe).

use opencv::core::Rect;
use serde::{Deserialize, Deserializer, Serialize};

use super::checks::{
    BlobParams, CircleParams, ColorDiffParams, Comparison, HeightParams, HueSegmentParams,
    PositionParams,
};
use super::locate::{LocateParams, MAX_RADIUS_PX, MAX_ROTATION_DEG, MatchMethod, RotationSearch};
use super::preprocess::{Clahe, Preprocess};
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

/// Collects the violations of one step, each at its field's path.
struct Checker<'a> {
    at: &'a dyn Fn(&str) -> String,
    violations: Vec<Violation>,
}

impl Checker<'_> {
    fn check(&mut self, ok: bool, field: &str, message: impl Into<String>) {
        if !ok {
            self.violations.push(Violation {
                path: (self.at)(field),
                message: message.into(),
            });
        }
    }

    fn range(&mut self, value: f64, low: f64, high: f64, field: &str) {
        self.check(
            value.is_finite() && (low..=high).contains(&value),
            field,
            format!("{value} is not in {low}..{high}"),
        );
    }

    fn search(&mut self, radius_px: u32, rotation: Option<RotationSearch>) {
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

    fn preprocess(&mut self, clahe: Option<Clahe>, median: Option<i32>) {
        if let Some(clahe) = clahe {
            self.range(clahe.clip_limit, 0.1, 40.0, "clahe.clip_limit");
            self.range(f64::from(clahe.tiles), 1.0, 64.0, "clahe.tiles");
        }
        if let Some(size) = median {
            self.check(
                (3..=15).contains(&size) && size % 2 == 1,
                "median",
                format!("{size} is not an odd aperture from 3 to 15"),
            );
        }
    }

    fn region(&mut self, region: Rect) {
        self.check(
            region.x >= 0 && region.y >= 0 && region.width > 0 && region.height > 0,
            "region",
            "must be [x, y, width, height] with x, y >= 0 and a positive size",
        );
    }

    fn counts(&mut self, min_count: u32, max_count: u32) {
        self.check(
            min_count <= max_count,
            "max_count",
            "needs min_count <= max_count",
        );
    }

    fn scale(&mut self, mm_per_px: Option<f64>) {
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

impl LocateStep {
    fn check(&self, checker: &mut Checker) {
        checker.search(self.radius_px, self.rotation);
        checker.range(self.min_score, 0.0, 1.0, "min_score");
    }

    pub fn params(&self) -> LocateParams {
        LocateParams {
            method: self.method.unwrap_or_default(),
            radius_px: self.radius_px,
            rotation: self.rotation,
        }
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

impl FixtureStep {
    fn check(&self, _: &mut Checker) {}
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

impl CircleStep {
    fn check(&self, checker: &mut Checker) {
        checker.preprocess(self.clahe, self.median);
        checker.check(
            self.min_radius_px > 0 && self.max_radius_px >= self.min_radius_px,
            "max_radius_px",
            "needs 0 < min_radius_px <= max_radius_px",
        );
        checker.range(self.edge_threshold, 1.0, 1000.0, "edge_threshold");
        checker.range(self.votes, 1.0, 10_000.0, "votes");
        checker.range(self.tolerance_px, 0.1, 1000.0, "tolerance_px");
        checker.range(self.min_outline_share, 0.0, 1.0, "min_outline_share");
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

/// Colour difference of the template's place (fixtured) against the template.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorDiffStep {
    pub template: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clahe: Option<Clahe>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median: Option<i32>,
    /// A pixel differs when any HSV channel differs by more than this.
    #[serde(default = "defaults::color_threshold")]
    pub threshold: u8,
    /// The check fails above this many differing pixels.
    pub max_pixels: u64,
}

impl ColorDiffStep {
    fn check(&self, checker: &mut Checker) {
        checker.preprocess(self.clahe, self.median);
    }

    pub fn preprocess(&self) -> Preprocess {
        Preprocess {
            clahe: self.clahe,
            median: self.median,
        }
    }

    pub fn params(&self) -> ColorDiffParams {
        ColorDiffParams {
            threshold: self.threshold,
            max_pixels: self.max_pixels,
        }
    }
}

/// The screw's height in a region given in the reference image (fixtured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightRangeStep {
    pub fixture: String,
    #[serde(with = "rect_array")]
    pub region: Rect,
    pub min: f64,
    pub max: f64,
    /// Report millimetres at this scale instead of pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mm_per_px: Option<f64>,
}

impl HeightRangeStep {
    fn check(&self, checker: &mut Checker) {
        checker.region(self.region);
        checker.check(
            self.min.is_finite() && self.max.is_finite() && self.min <= self.max,
            "max",
            "needs min <= max",
        );
        checker.scale(self.mm_per_px);
    }

    pub fn params(&self) -> HeightParams {
        HeightParams {
            min: self.min,
            max: self.max,
            mm_per_px: self.mm_per_px,
        }
    }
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

impl PositionStep {
    fn check(&self, checker: &mut Checker) {
        checker.search(self.radius_px, self.rotation);
        checker.range(self.min_score, 0.0, 1.0, "min_score");
        checker.range(self.tolerance_deg, 0.0, 180.0, "tolerance_deg");
        checker.scale(self.mm_per_px);
        match (self.tolerance_px, self.tolerance_mm, self.mm_per_px) {
            (Some(pixels), None, _) => checker.range(pixels, 0.0, 10_000.0, "tolerance_px"),
            (None, Some(mm), Some(_)) => checker.range(mm, 0.0, 10_000.0, "tolerance_mm"),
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
            locate: LocateParams {
                method: self.method.unwrap_or_default(),
                radius_px: self.radius_px,
                rotation: self.rotation,
            },
            min_score: self.min_score,
            tolerance_px,
            tolerance_deg: self.tolerance_deg,
            compare: self.compare,
            mm_per_px: self.mm_per_px,
        }
    }
}

/// Blobs in a region of the reference image (fixtured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlobCountStep {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(with = "rect_array")]
    pub region: Rect,
    /// Count dark blobs on a light ground (else light on dark); Otsu picks the threshold.
    #[serde(default = "defaults::dark")]
    pub dark: bool,
    pub min_area_px: i32,
    pub min_count: u32,
    pub max_count: u32,
}

impl BlobCountStep {
    fn check(&self, checker: &mut Checker) {
        checker.region(self.region);
        checker.counts(self.min_count, self.max_count);
    }

    pub fn params(&self) -> BlobParams {
        BlobParams {
            dark: self.dark,
            min_area_px: self.min_area_px,
            min_count: self.min_count,
            max_count: self.max_count,
        }
    }
}

/// Uniformly coloured objects in a region of the reference image (fixtured), by ROVIS's
/// closed-loop hue segmentation; `hue` (OpenCV's 0..179) with `hue_tolerance` counts only
/// objects of that colour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HueSegmentStep {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(with = "rect_array")]
    pub region: Rect,
    /// Smallest object, pixels.
    #[serde(default = "defaults::object_area_px")]
    pub min_area_px: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hue: Option<u8>,
    #[serde(default = "defaults::hue_tolerance")]
    pub hue_tolerance: u8,
    #[serde(default = "defaults::min_count")]
    pub min_count: u32,
    #[serde(default = "defaults::max_count")]
    pub max_count: u32,
}

impl HueSegmentStep {
    fn check(&self, checker: &mut Checker) {
        checker.region(self.region);
        checker.counts(self.min_count, self.max_count);
        if let Some(hue) = self.hue {
            checker.range(f64::from(hue), 0.0, 179.0, "hue");
        }
        checker.range(f64::from(self.hue_tolerance), 0.0, 90.0, "hue_tolerance");
        checker.range(f64::from(self.min_area_px), 1.0, 1e8, "min_area_px");
    }

    pub fn params(&self) -> HueSegmentParams {
        HueSegmentParams {
            min_area_px: self.min_area_px,
            hue: self.hue.map(|hue| (hue, self.hue_tolerance)),
            min_count: self.min_count,
            max_count: self.max_count,
        }
    }
}

/// The defaults a document may leave out, the one place they are set (the check
/// parameters' own `Default`s use them too).
pub(crate) mod defaults {
    pub fn locate_radius_px() -> u32 {
        60
    }

    pub fn position_radius_px() -> u32 {
        100
    }

    pub fn min_score() -> f64 {
        0.6
    }

    pub fn edge_threshold() -> f64 {
        100.0
    }

    pub fn votes() -> f64 {
        40.0
    }

    pub fn circle_tolerance_px() -> f64 {
        6.0
    }

    pub fn min_outline_share() -> f64 {
        0.9
    }

    pub fn color_threshold() -> u8 {
        40
    }

    pub fn tolerance_deg() -> f64 {
        2.0
    }

    pub fn dark() -> bool {
        true
    }

    pub fn object_area_px() -> u32 {
        200
    }

    pub fn hue_tolerance() -> u8 {
        10
    }

    pub fn min_count() -> u32 {
        1
    }

    pub fn max_count() -> u32 {
        1000
    }
}

/// A rectangle as documents write it: `[x, y, width, height]`.
mod rect_array {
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
