//! A step document into the vision crate's typed step, each parameter checked with its path.

use opencv::core::Rect;
use rovis_vision::inspect::checks::{
    BlobParams, CircleParams, ColorDiffParams, Comparison, HeightParams, HueSegmentParams,
    PositionParams,
};
use rovis_vision::inspect::{
    Clahe, LocateParams, MatchMethod, Preprocess, RotationSearch, Step, StepKind,
};

use super::*;
use crate::error::FieldViolation;

/// Collects violations with their paths.
#[derive(Debug, Default)]
pub(super) struct Checker {
    pub(super) violations: Vec<FieldViolation>,
}

impl Checker {
    pub(super) fn check(&mut self, ok: bool, path: String, message: impl Into<String>) {
        if !ok {
            self.violations.push(FieldViolation {
                field: path,
                description: message.into(),
            });
        }
    }

    pub(super) fn range(&mut self, value: f64, low: f64, high: f64, path: String) {
        self.check(
            value.is_finite() && (low..=high).contains(&value),
            path,
            format!("{value} is not in {low}..{high}"),
        );
    }
}

/// The document's method; left out, the vision crate's default.
fn method(method: Option<Method>) -> MatchMethod {
    match method {
        Some(Method::CcoeffNormed) => MatchMethod::CcoeffNormed,
        Some(Method::CcorrNormed) => MatchMethod::CcorrNormed,
        None => MatchMethod::default(),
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

impl StepDocument {
    pub(super) fn to_step(&self, index: usize, checker: &mut Checker) -> Step {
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
