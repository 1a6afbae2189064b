//! The step kinds as documents write them: one table of kinds, each a struct of its
//! parameters with their defaults.

use rovis_vision::inspect::LocateParams;
use rovis_vision::inspect::checks::CircleParams;
use serde::{Deserialize, Serialize};

/// The table of step kinds: each kind's name as documents write it, its variant, and the
/// struct of its parameters (below). A new check kind is a line here, its struct, and its arm
/// in `to_step` — beside the check itself in the vision crate, whose `StepKind::name` the test
/// `every_kind_is_named_as_the_vision_crate_names_it` holds to this table.
macro_rules! step_kinds {
    ($($kind:literal => $variant:ident($step:ident),)+) => {
        /// One step; `kind` says which, the other fields are that kind's parameters.
        #[derive(Debug, Clone, PartialEq, Serialize)]
        #[serde(tag = "kind")]
        pub enum StepDocument {
            $(#[serde(rename = $kind)] $variant($step),)+
        }

        impl StepDocument {
            /// Every kind, as documents write them.
            pub const KINDS: &[&str] = &[$($kind),+];

            pub fn name(&self) -> &str {
                match self {
                    $(StepDocument::$variant(step) => &step.name,)+
                }
            }

            /// The `kind` as written in documents.
            pub fn kind(&self) -> &'static str {
                match self {
                    $(StepDocument::$variant(_) => $kind,)+
                }
            }

            /// A step's table without its `kind`, read as that kind with the path of a wrong
            /// field; `None` when no kind has that name.
            pub(super) fn parse(
                kind: &str,
                value: serde_json::Value,
            ) -> Option<Result<Self, serde_path_to_error::Error<serde_json::Error>>> {
                match kind {
                    $($kind => Some(serde_path_to_error::deserialize(value).map(StepDocument::$variant)),)+
                    _ => None,
                }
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

// Defaults a document may leave out. Where the vision crate has a default for the parameter,
// it is that one; the rest are the document's own.

fn default_radius() -> u32 {
    LocateParams::default().radius_px
}

fn default_part_radius() -> u32 {
    100
}

fn default_min_score() -> f64 {
    0.6
}

fn default_edge_threshold() -> f64 {
    CircleParams::default().edge_threshold
}

fn default_votes() -> f64 {
    CircleParams::default().votes
}

fn default_circle_tolerance() -> f64 {
    CircleParams::default().tolerance_px
}

fn default_outline_share() -> f64 {
    CircleParams::default().min_outline_share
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
