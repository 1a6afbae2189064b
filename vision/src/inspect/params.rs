//! Each step kind's parameters described as data: name, type, allowed range, default, unit and
//! help. One table per kind, beside its step struct; the document check reads the ranges from
//! it (`Checker::params`), and the server publishes it (ListStepKinds), so an editor builds
//! its forms from the rules the task check applies instead of a second copy of them. A test
//! (`document/tests.rs`) holds every table to its struct's serde form: the same names, the
//! required ones required, the defaults serde fills.

use serde_json::{Value, json};

use super::locate::{MAX_RADIUS_PX, MAX_ROTATION_DEG, MIN_ROTATION_STEP_DEG};
use super::preprocess::{CLIP_LIMIT, MEDIAN_APERTURE, TILES};
use super::steps::defaults;

/// One parameter of a step kind.
#[derive(Debug, Clone, Copy)]
pub struct Param {
    /// As documents write it.
    pub name: &'static str,
    pub ty: ParamType,
    pub presence: Presence,
    /// `px`, `deg`, `mm`, `mm/px`, … ; empty for a pure number.
    pub unit: &'static str,
    pub help: &'static str,
}

#[derive(Debug, Clone, Copy)]
pub enum ParamType {
    Number {
        min: f64,
        max: f64,
    },
    Integer {
        min: f64,
        max: f64,
    },
    Boolean,
    /// The name of an earlier step of one of these kinds.
    Step(&'static [&'static str]),
    /// The name of a stored template.
    Template,
    /// `[x, y, width, height]` in the reference image (where the templates were cut).
    Region,
    Choice(&'static [&'static str]),
    /// A table of its own parameters (`rotation = { max_deg = 10, step_deg = 1 }`).
    Table(&'static [Param]),
}

#[derive(Debug, Clone, Copy)]
pub enum Presence {
    Required,
    /// May be left out; what leaving it out means is in the help.
    Optional,
    /// Left out, it takes this value (serde's default, the same function).
    Default(fn() -> Value),
}

impl Param {
    pub fn required(&self) -> bool {
        matches!(self.presence, Presence::Required)
    }

    pub fn default_value(&self) -> Option<Value> {
        match self.presence {
            Presence::Default(value) => Some(value()),
            _ => None,
        }
    }

    /// The allowed range of a number.
    pub fn range(&self) -> Option<(f64, f64)> {
        match self.ty {
            ParamType::Number { min, max } | ParamType::Integer { min, max } => Some((min, max)),
            _ => None,
        }
    }

    const fn optional(self) -> Param {
        Param {
            presence: Presence::Optional,
            ..self
        }
    }
}

/// How a parameter bounds the step's measured value (`StepResult::value`): the step passes
/// while the value is at least (`Lower`) or at most (`Upper`) the parameter. An editor shows
/// from it which values keep every graded image right.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    Lower,
    Upper,
}

/// A step kind as an editor shows it.
#[derive(Debug, Clone, Copy)]
pub struct KindDescription {
    pub name: &'static str,
    pub help: &'static str,
    pub params: &'static [Param],
    /// The parameters that are limits on the step's value.
    pub limits: &'static [(&'static str, Limit)],
}

impl KindDescription {
    pub fn limit(&self, param: &str) -> Option<Limit> {
        self.limits
            .iter()
            .find(|(name, _)| *name == param)
            .map(|(_, limit)| *limit)
    }
}

/// What a step kind tells about itself; the table of kinds (`steps.rs`) collects them.
pub(super) trait Described {
    const HELP: &'static str;
    const PARAMS: &'static [Param];
    /// Its parameters that bound its value; none for kinds whose verdict is not one value
    /// against thresholds.
    const LIMITS: &'static [(&'static str, Limit)] = &[];
}

const FIXTURE_KINDS: &[&str] = &["locate", "fixture"];

const fn number(min: f64, max: f64) -> ParamType {
    ParamType::Number { min, max }
}

const fn integer(min: f64, max: f64) -> ParamType {
    ParamType::Integer { min, max }
}

/// The parameters several kinds share, written once.
pub(super) mod shared {
    use super::*;

    pub const TEMPLATE: Param = Param {
        name: "template",
        ty: ParamType::Template,
        presence: Presence::Required,
        unit: "",
        help: "The stored template to find: cut from the reference image, it is searched near where it was cut.",
    };

    pub const FIXTURE: Param = Param {
        name: "fixture",
        ty: ParamType::Step(FIXTURE_KINDS),
        presence: Presence::Required,
        unit: "",
        help: "An earlier locate or fixture step: the part's place found there moves this step's region with the part.",
    };

    pub const OPTIONAL_FIXTURE: Param = Param {
        help: "An earlier locate or fixture step whose place moves this step's region with the part; left out, the region stays where it is in the image.",
        ..FIXTURE
    }
    .optional();

    pub const REGION: Param = Param {
        name: "region",
        ty: ParamType::Region,
        presence: Presence::Required,
        unit: "px",
        help: "Where to look, [x, y, width, height] in the reference image (the image the templates were cut from); with a fixture it moves with the part.",
    };

    pub const RADIUS_PX: Param = Param {
        name: "radius_px",
        ty: integer(0.0, MAX_RADIUS_PX as f64),
        presence: Presence::Default(|| json!(defaults::locate_radius_px())),
        unit: "px",
        help: "How far the template's corner may lie from where it is expected: the search neighbourhood.",
    };

    pub const METHOD: Param = Param {
        name: "method",
        ty: ParamType::Choice(&["ccoeff_normed", "ccorr_normed"]),
        presence: Presence::Optional,
        unit: "",
        help: "How template and image are compared: ccoeff_normed (the default) ignores gain and offset of the light; ccorr_normed only gain, but is steadier on flat templates.",
    };

    pub const ROTATION: Param = Param {
        name: "rotation",
        ty: ParamType::Table(&[
            Param {
                name: "max_deg",
                ty: number(0.0, MAX_ROTATION_DEG),
                presence: Presence::Required,
                unit: "deg",
                help: "Largest turn searched, either way.",
            },
            Param {
                name: "step_deg",
                ty: number(MIN_ROTATION_STEP_DEG, MAX_ROTATION_DEG),
                presence: Presence::Required,
                unit: "deg",
                help: "Angle between the turns searched.",
            },
        ]),
        presence: Presence::Optional,
        unit: "",
        help: "Search turned copies of the template too; left out, only the template as cut.",
    };

    pub const MIN_SCORE: Param = Param {
        name: "min_score",
        ty: number(0.0, 1.0),
        presence: Presence::Default(|| json!(defaults::min_score())),
        unit: "",
        help: "Correlation the best match needs; below it the part is missing.",
    };

    pub const CLAHE: Param = Param {
        name: "clahe",
        ty: ParamType::Table(&[
            Param {
                name: "clip_limit",
                ty: number(CLIP_LIMIT.0, CLIP_LIMIT.1),
                presence: Presence::Required,
                unit: "",
                help: "Contrast limit per tile (OpenCV's clipLimit).",
            },
            Param {
                name: "tiles",
                ty: integer(TILES.0 as f64, TILES.1 as f64),
                presence: Presence::Required,
                unit: "",
                help: "Tiles per side.",
            },
        ]),
        presence: Presence::Optional,
        unit: "",
        help: "Equalise the lightness (L of L*a*b*, colours untouched) before the check; left out, no equalisation.",
    };

    pub const MEDIAN: Param = Param {
        name: "median",
        ty: integer(MEDIAN_APERTURE.0 as f64, MEDIAN_APERTURE.1 as f64),
        presence: Presence::Optional,
        unit: "px",
        help: "Median filter aperture (odd) against sensor noise and specks; left out, no filter.",
    };

    pub const MM_PER_PX: Param = Param {
        name: "mm_per_px",
        ty: number(1e-6, 1000.0),
        presence: Presence::Optional,
        unit: "mm/px",
        help: "The image's scale at the part; with it the value is reported in millimetres.",
    };

    pub const MIN_COUNT: Param = Param {
        name: "min_count",
        ty: integer(0.0, u32::MAX as f64),
        presence: Presence::Required,
        unit: "",
        help: "Fewest objects that pass.",
    };

    pub const MAX_COUNT: Param = Param {
        name: "max_count",
        help: "Most objects that pass.",
        ..MIN_COUNT
    };
}
