//! The paper's four checks on synthetic headlamp assemblies: templates cut from the nominal
//! image (template selection), then good and defective assemblies with the housing's play and
//! the light varied.

use opencv::core::{Mat, Point, Rect};

use rovis_sim::headlamp::{
    HeadlampAssembly, Placement, SCREW_AREA, TEMPLATES, Variation, headlamp,
};
use rovis_vision::Cancel;
use rovis_vision::corners::grey;
use rovis_vision::inspect::checks::*;
use rovis_vision::inspect::locate::{LocateParams, RotationSearch, locate};
use rovis_vision::inspect::preprocess::{Clahe, Preprocess, preprocess};

/// Template rectangles in the nominal image (housing centred, not turned), as the workcell's
/// tasks use them.
const RING: Rect = TEMPLATES[0].rect;
const SCREW_BASE: Rect = TEMPLATES[1].rect;
const LWR: Rect = TEMPLATES[2].rect;
const BULB: Rect = TEMPLATES[3].rect;

struct Templates {
    ring: Mat,
    screw_base: Mat,
    lwr: Mat,
    bulb: Mat,
}

fn templates() -> Templates {
    let nominal = headlamp(&HeadlampAssembly::GOOD, &Variation::NONE, 1)
        .unwrap()
        .image;
    let cut = |rect: Rect| region(&nominal, rect).unwrap();
    Templates {
        ring: cut(RING),
        screw_base: cut(SCREW_BASE),
        lwr: cut(LWR),
        bulb: cut(BULB),
    }
}

/// A template as an inspection keeps it: the cut and where it was cut.
fn stored(template: &Mat, rect: Rect) -> Template {
    Template::new(template.clone(), rect)
}

/// The housing's fixture: the ring's template (it carries the maker's mark, so it tells the
/// angle too) located near its nominal place.
fn ring_fixture(image: &Mat, templates: &Templates) -> (Fixture, Rect) {
    let params = LocateParams {
        radius_px: 60,
        rotation: Some(RotationSearch {
            max_deg: 1.0,
            step_deg: 0.25,
        }),
        ..LocateParams::default()
    };
    let found = locate(image, &templates.ring, Point::new(RING.x, RING.y), &params).unwrap();
    assert!(found.score > 0.8, "ring template found: {found:?}");
    let fixture = Fixture::from_location(RING, &found);
    (fixture, fixture.map_rect(RING))
}

fn scene(assembly: HeadlampAssembly, seed: u64) -> Mat {
    headlamp(&assembly, &Variation::WORKCELL, seed)
        .unwrap()
        .image
}

#[test]
fn the_ring_check_passes_intact_rings_and_fails_broken_ones() {
    let templates = templates();
    let enhance = Preprocess {
        clahe: Some(Clahe {
            clip_limit: 2.0,
            tiles: 8,
        }),
        median: Some(5),
    };
    let params = CircleParams {
        min_radius_px: 240,
        max_radius_px: 280,
        ..CircleParams::default()
    };
    let template = preprocess(&templates.ring, &enhance).unwrap();
    // 1_000_014, 1_000_031 and 1_000_046 once failed intact rings: Hough's radius ran 3 px
    // off the edge, and the outline was sampled on that circle alone.
    for (seed, damaged) in [
        (11, false),
        (12, true),
        (13, false),
        (14, true),
        (1_000_014, false),
        (1_000_031, false),
        (1_000_046, false),
        (1_000_015, true),
    ] {
        let image = scene(
            HeadlampAssembly {
                ring_damaged: damaged,
                ..HeadlampAssembly::GOOD
            },
            seed,
        );
        let (_, at) = ring_fixture(&image, &templates);
        let located = preprocess(&region(&image, at).unwrap(), &enhance).unwrap();
        let outcome = circle(&located, &template, &params).unwrap();
        assert_eq!(outcome.passed, !damaged, "seed {seed}: {}", outcome.reason);
        if damaged {
            assert!(outcome.reason.starts_with("damaged"), "{}", outcome.reason);
        }
    }
}

#[test]
fn the_screw_check_measures_the_height_above_its_base() {
    let templates = templates();
    let params = HeightParams {
        min: 280.0,
        max: 320.0,
        mm_per_px: None,
    };
    for (seed, height, passes) in [
        (21, 300.0, true),
        (22, 420.0, false),
        (23, 200.0, false),
        (24, 310.0, true),
    ] {
        let image = scene(
            HeadlampAssembly {
                screw_height_px: height,
                ..HeadlampAssembly::GOOD
            },
            seed,
        );
        let base = locate(
            &image,
            &templates.screw_base,
            Point::new(SCREW_BASE.x, SCREW_BASE.y),
            &LocateParams::default(),
        )
        .unwrap();
        let fixture = Fixture::from_location(SCREW_BASE, &base);
        let area = region(&image, fixture.map_rect(SCREW_AREA)).unwrap();
        let outcome = height_range(&area, &params).unwrap();
        let measured = outcome.value.unwrap();
        // Head and shaft are measured; the washer between them is not part of the screw.
        assert!(
            (measured - (height - 12.0)).abs() <= 3.0 || (measured - height).abs() <= 3.0,
            "seed {seed}: screw {height} px measured {measured}"
        );
        assert_eq!(outcome.passed, passes, "seed {seed}: {}", outcome.reason);
    }
}

fn position_params() -> PositionParams {
    PositionParams {
        locate: LocateParams {
            radius_px: 100,
            rotation: Some(RotationSearch {
                max_deg: 12.0,
                step_deg: 2.0,
            }),
            ..LocateParams::default()
        },
        min_score: 0.6,
        tolerance_px: 10.0,
        tolerance_deg: 2.0,
        compare: Some(Comparison::OneMinusCorrelation { max: 0.3 }),
        mm_per_px: None,
    }
}

#[test]
fn the_position_checks_tell_good_displaced_rotated_and_missing_parts_apart() {
    let templates = templates();
    let cases = [
        (31, Placement::Correct, "in place"),
        (32, Placement::Displaced(35.0, -20.0), "displaced"),
        (33, Placement::Rotated(6.0), "rotated"),
        (34, Placement::Missing, "missing"),
        (35, Placement::Displaced(15.0, 0.0), "displaced"),
        (36, Placement::Rotated(-3.0), "rotated"),
        (37, Placement::Correct, "in place"),
    ];
    for (seed, placement, expected) in cases {
        for (name, template, nominal) in [
            ("lwr", &templates.lwr, LWR),
            ("bulb", &templates.bulb, BULB),
        ] {
            let assembly = if name == "lwr" {
                HeadlampAssembly {
                    lwr: placement,
                    ..HeadlampAssembly::GOOD
                }
            } else {
                HeadlampAssembly {
                    bulb_holder: placement,
                    ..HeadlampAssembly::GOOD
                }
            };
            let image = scene(assembly, seed);
            let (fixture, _) = ring_fixture(&image, &templates);
            let outcome = position(
                &image,
                &stored(template, nominal),
                nominal,
                &fixture,
                &position_params(),
                &Cancel::never(),
            )
            .unwrap();
            assert!(
                outcome.reason.starts_with(expected),
                "{name}, seed {seed}, {placement:?}: {}",
                outcome.reason
            );
            assert_eq!(outcome.passed, expected == "in place");
        }
    }
}

#[test]
fn the_mean_difference_compares_a_part_as_found_turned_back_and_flags_another_part() {
    let templates = templates();
    let params = |max| PositionParams {
        tolerance_deg: 5.0,
        compare: Some(Comparison::MeanAbsDiff { max }),
        ..position_params()
    };
    // Turned 4° (inside the 5° tolerance): compared turned back, it is the template.
    let turned = scene(
        HeadlampAssembly {
            bulb_holder: Placement::Rotated(4.0),
            ..HeadlampAssembly::GOOD
        },
        51,
    );
    let (fixture, _) = ring_fixture(&turned, &templates);
    let outcome = position(
        &turned,
        &stored(&templates.bulb, BULB),
        BULB,
        &fixture,
        &params(12.0),
        &Cancel::never(),
    )
    .unwrap();
    assert!(outcome.passed, "{}", outcome.reason);
    // Cut upright instead, its rim and tabs sit up to 18 px off: far more difference.
    let found = outcome.found.unwrap();
    let upright = region(
        &turned,
        Rect::new(
            found.top_left.x.round() as i32,
            found.top_left.y.round() as i32,
            BULB.width,
            BULB.height,
        ),
    )
    .unwrap();
    let mut difference = Mat::default();
    opencv::core::absdiff(
        &grey(&upright).unwrap(),
        &grey(&templates.bulb).unwrap(),
        &mut difference,
    )
    .unwrap();
    let upright_difference = opencv::core::mean(&difference, &opencv::core::no_array()).unwrap()[0];
    let turned_back = outcome
        .reason
        .rsplit(' ')
        .next()
        .unwrap()
        .parse::<f64>()
        .unwrap();
    assert!(
        upright_difference > 2.0 * turned_back,
        "upright {upright_difference:.2} vs turned back {turned_back:.2}"
    );
    // The LWR drive's template where the bulb holder should be: it differs.
    let good = scene(HeadlampAssembly::GOOD, 52);
    let (fixture, _) = ring_fixture(&good, &templates);
    let wrong_part = PositionParams {
        min_score: 0.0,
        tolerance_px: 1e4,
        tolerance_deg: 90.0,
        ..params(12.0)
    };
    let outcome = position(
        &good,
        &stored(&templates.lwr, LWR),
        BULB,
        &fixture,
        &wrong_part,
        &Cancel::never(),
    )
    .unwrap();
    assert!(!outcome.passed, "{}", outcome.reason);
    assert!(outcome.reason.starts_with("differs"), "{}", outcome.reason);
}

#[test]
fn color_difference_flags_a_turned_bulb_holder_and_passes_a_good_one_under_other_light() {
    let templates = templates();
    let params = ColorDiffParams {
        threshold: 40,
        max_pixels: 2000,
    };
    for (seed, placement, passes) in [
        (41, Placement::Correct, true),
        (42, Placement::Rotated(8.0), false),
    ] {
        let image = scene(
            HeadlampAssembly {
                bulb_holder: placement,
                ..HeadlampAssembly::GOOD
            },
            seed,
        );
        let (fixture, _) = ring_fixture(&image, &templates);
        let aligned = fixture.warp(&image, BULB).unwrap();
        let outcome = color_diff(&aligned, &templates.bulb, &params).unwrap();
        assert_eq!(outcome.passed, passes, "seed {seed}: {}", outcome.reason);
        assert!(outcome.mask.is_some());
    }
}

#[test]
fn hue_segmentation_finds_the_bulb_holders_orange_contact_without_being_told_its_colour() {
    let templates = templates();
    // Around the bulb holder, in the nominal image (fixtured by the ring).
    let area = Rect::new(
        BULB.x - 60,
        BULB.y - 60,
        BULB.width + 120,
        BULB.height + 120,
    );
    let any = HueSegmentParams {
        min_area_px: 300,
        hue: None,
        min_count: 1,
        max_count: 3,
    };
    let orange = HueSegmentParams {
        hue: Some((13, 10)),
        min_count: 1,
        max_count: 1,
        ..any
    };
    for (seed, placement, passes) in [
        (61, Placement::Correct, true),
        (62, Placement::Rotated(7.0), true),
        (63, Placement::Missing, false),
    ] {
        let image = scene(
            HeadlampAssembly {
                bulb_holder: placement,
                ..HeadlampAssembly::GOOD
            },
            seed,
        );
        let (fixture, _) = ring_fixture(&image, &templates);
        let cut = region(&image, fixture.map_rect(area)).unwrap();
        let coloured = hue_segment(&cut, &any, &Cancel::never()).unwrap();
        let contact = hue_segment(&cut, &orange, &Cancel::never()).unwrap();
        assert_eq!(contact.passed, passes, "{placement:?}: {}", contact.reason);
        assert_eq!(
            coloured.passed, passes,
            "{placement:?}: {}",
            coloured.reason
        );
        if passes {
            assert!(contact.reason.contains("hue 1"), "{}", contact.reason);
        }
    }
    // A colour that is not there.
    let image = scene(HeadlampAssembly::GOOD, 64);
    let (fixture, _) = ring_fixture(&image, &templates);
    let cut = region(&image, fixture.map_rect(area)).unwrap();
    let green = HueSegmentParams {
        hue: Some((60, 10)),
        ..orange
    };
    let outcome = hue_segment(&cut, &green, &Cancel::never()).unwrap();
    assert!(
        !outcome.passed && outcome.value == Some(0.0),
        "{}",
        outcome.reason
    );
}

#[test]
fn blobs_are_counted_above_the_speck_floor_and_judged_by_the_bounds() {
    // Three dark holes (discs of radius 16, about 800 px each) and two specks (radius 5, about
    // 80 px) on a light plate, like the LWR drive's holes on its block.
    let mut plate = Mat::new_rows_cols_with_default(
        300,
        440,
        opencv::core::CV_8UC3,
        opencv::core::Scalar::all(180.0),
    )
    .unwrap();
    let dark = opencv::core::Scalar::all(20.0);
    for (x, y, radius) in [
        (60, 60, 16),
        (200, 60, 16),
        (380, 240, 16),
        (120, 220, 5),
        (300, 150, 5),
    ] {
        opencv::imgproc::circle(
            &mut plate,
            Point::new(x, y),
            radius,
            dark,
            -1,
            opencv::imgproc::LINE_8,
            0,
        )
        .unwrap();
    }
    let count = |dark: bool, min_area_px: i32, min_count: u32, max_count: u32| {
        blob_count(
            &plate,
            &BlobParams {
                dark,
                min_area_px,
                min_count,
                max_count,
            },
        )
        .unwrap()
    };
    let holes = count(true, 500, 3, 3);
    assert_eq!(holes.value, Some(3.0), "{}", holes.reason);
    assert!(holes.passed, "{}", holes.reason);
    // An exact count met is one object from failing either way.
    assert_eq!(holes.margin, Some(1.0));
    // A lower floor counts the specks too; bounds that the count misses fail with the count.
    assert_eq!(count(true, 50, 0, 10).value, Some(5.0));
    let too_few = count(true, 500, 4, 10);
    assert!(!too_few.passed);
    assert_eq!(too_few.reason, "3 blobs (expected 4..10)");
    assert_eq!(too_few.margin, Some(-1.0), "one blob short");
    // Bright blobs: the plate around the holes is one.
    assert_eq!(count(false, 500, 1, 1).value, Some(1.0));
}

// --- the paper's four tasks as data ---------------------------------------------------------

use std::collections::HashMap;

use rovis_vision::inspect::run;
use rovis_vision::inspect::task::{PassRule, StepKind, Task, Template};

fn template_set() -> HashMap<String, Template> {
    rovis_sim::headlamp::workcell_templates().unwrap()
}

/// The paper's four tasks as the workcell ships them (deploy/tasks), the one copy of them.
fn paper_tasks() -> Vec<Task> {
    [
        include_str!("../../../deploy/tasks/housing.toml"),
        include_str!("../../../deploy/tasks/screw.toml"),
        include_str!("../../../deploy/tasks/lwr_drive.toml"),
        include_str!("../../../deploy/tasks/bulb_holder.toml"),
    ]
    .into_iter()
    .map(|document| Task::from_toml(document).expect("a shipped task reads"))
    .collect()
}

#[test]
fn the_four_tasks_pass_good_assemblies_and_reject_each_defect_with_its_reason() {
    let templates = template_set();
    let tasks = paper_tasks();
    for task in &tasks {
        assert!(
            task.violations(|name| templates.contains_key(name))
                .is_empty()
        );
    }
    let good = HeadlampAssembly::GOOD;
    let cases: Vec<(HeadlampAssembly, Option<(&str, &str)>)> = vec![
        (good, None),
        (
            HeadlampAssembly {
                ring_damaged: true,
                ..good
            },
            Some(("housing", "damaged")),
        ),
        (
            HeadlampAssembly {
                screw_height_px: 380.0,
                ..good
            },
            Some(("screw", "height")),
        ),
        (
            HeadlampAssembly {
                lwr: Placement::Displaced(-25.0, 30.0),
                ..good
            },
            Some(("lwr_drive", "displaced")),
        ),
        (
            HeadlampAssembly {
                lwr: Placement::Rotated(-5.0),
                ..good
            },
            Some(("lwr_drive", "rotated")),
        ),
        (
            HeadlampAssembly {
                bulb_holder: Placement::Missing,
                ..good
            },
            Some(("bulb_holder", "missing")),
        ),
        (good, None),
    ];
    for (seed, (assembly, defect)) in cases.iter().enumerate() {
        let image = scene(*assembly, 100 + seed as u64);
        for task in &tasks {
            let result = run(task, &image, &templates, &Cancel::never()).unwrap();
            let expect_fail = defect.is_some_and(|(name, _)| name == task.name);
            let reasons: Vec<String> = result
                .steps
                .iter()
                .map(|step| format!("{}: {}", step.name, step.reason))
                .collect();
            assert_eq!(
                result.passed, !expect_fail,
                "{assembly:?} / {}: {reasons:?}",
                task.name
            );
            if let Some((_, reason)) = defect.filter(|_| expect_fail) {
                let failed = result.steps.iter().find(|step| !step.passed).unwrap();
                assert!(
                    failed.reason.contains(reason),
                    "{}: {}",
                    task.name,
                    failed.reason
                );
            }
            assert!(result.steps.iter().all(|step| step.millis >= 0.0));
            assert_margins_agree(&result, &task.name);
            if expect_fail {
                let failed = result.steps.iter().find(|step| !step.passed).unwrap();
                assert!(
                    failed.margin.is_some_and(|margin| margin < 0.0),
                    "{}: the defect is outside a limit: {failed:?}",
                    task.name
                );
            }
        }
    }
}

/// Every measured step's margin agrees with its verdict: at least 0 when it passed, at most 0
/// when it failed; and every located or checked step that ran has one.
fn assert_margins_agree(result: &rovis_vision::inspect::TaskResult, task: &str) {
    for step in &result.steps {
        if let Some(margin) = step.margin {
            assert!(
                margin.is_finite() && (margin >= 0.0) == step.passed || margin == 0.0,
                "{task}/{}: margin {margin} but passed {} ({})",
                step.name,
                step.passed,
                step.reason
            );
        } else {
            assert!(
                step.kind == "fixture" || !step.passed,
                "{task}/{}: a passing {} step has no margin",
                step.name,
                step.kind
            );
        }
    }
}

/// The workcell camera's whole cycle as it ships (seed 1, one good assembly per defect), twice
/// over (every defect with two plays and lights): each shipped task judges each frame as its
/// label says. The one place the paper's tasks are judged on the camera's frames; the
/// end-to-end smoke runs them through rovisd.
#[test]
fn the_shipped_tasks_judge_two_workcell_cycles_as_the_labels_say() {
    let templates = template_set();
    let tasks = paper_tasks();
    for index in 0..36 {
        let (scene, label) = rovis_sim::headlamp::workcell_frame(index, 1, 1).unwrap();
        for task in &tasks {
            let result = run(task, &scene.image, &templates, &Cancel::never()).unwrap();
            let reasons: Vec<&str> = result
                .steps
                .iter()
                .map(|step| step.reason.as_str())
                .collect();
            assert_eq!(
                result.passed,
                rovis_sim::headlamp::rejected_by(label) != Some(task.name.as_str()),
                "{} on frame {index} ({label}): {reasons:?}",
                task.name
            );
            assert_margins_agree(&result, &task.name);
        }
    }
}

#[test]
fn task_documents_are_checked_for_every_broken_reference_at_once() {
    let templates = template_set();
    let broken = Task::from_toml(&format!(
        r#"
        name = "broken"
        [[steps]]
        name = "height"
        kind = "height_range"
        fixture = "base"
        region = [{}, {}, {}, {}]
        min = 1
        max = 2
        [[steps]]
        name = "height"
        kind = "position"
        template = "headlight"
        fixture = "height"
        tolerance_px = 10
        "#,
        SCREW_AREA.x, SCREW_AREA.y, SCREW_AREA.width, SCREW_AREA.height
    ))
    .unwrap();
    let violations = broken.violations(|name| templates.contains_key(name));
    let paths: Vec<&str> = violations
        .iter()
        .map(|violation| violation.path.as_str())
        .collect();
    assert_eq!(
        paths,
        [
            "steps[0].fixture",
            "steps[1].name",
            "steps[1].fixture",
            "steps[1].template"
        ],
        "{violations:?}"
    );
    assert!(violations[2].message.contains("must be a locate step"));
    let empty = Task::from_toml("name = \"empty\"\nsteps = []").unwrap();
    assert_eq!(empty.violations(|_| true)[0].path, "steps");

    // A step whose fixture failed does not run and says why.
    let image = scene(HeadlampAssembly::GOOD, 150);
    let mut lost = paper_tasks().remove(1);
    if let StepKind::Locate(base) = &mut lost.steps[0].kind {
        base.min_score = 1.1;
    }
    let result = run(&lost, &image, &templates, &Cancel::never()).unwrap();
    assert!(!result.passed);
    assert!(result.steps[0].reason.starts_with("not found"));
    assert!(
        result.steps[1].reason.starts_with("not run: step 'base'"),
        "{}",
        result.steps[1].reason
    );
}

#[test]
fn the_pass_rule_decides_with_the_steps_it_names_while_the_others_still_report() {
    let templates = template_set();
    // A screw too high: the height step fails, the base is found.
    let image = scene(
        HeadlampAssembly {
            screw_height_px: 420.0,
            ..HeadlampAssembly::GOOD
        },
        160,
    );
    let with_rule = |pass: PassRule| Task {
        pass,
        ..paper_tasks().remove(1)
    };
    let all = run(
        &with_rule(PassRule::All),
        &image,
        &templates,
        &Cancel::never(),
    )
    .unwrap();
    assert!(!all.passed && all.steps.iter().all(|step| step.decides));
    let base_only = run(
        &with_rule(PassRule::AllOf(vec!["base".into()])),
        &image,
        &templates,
        &Cancel::never(),
    )
    .unwrap();
    assert!(base_only.passed);
    assert!(!base_only.steps[1].passed && !base_only.steps[1].decides);
    assert!(base_only.steps[1].value.is_some(), "still measured");
    let either = PassRule::AnyOf(vec!["base".into(), "height".into()]);
    assert!(
        run(&with_rule(either), &image, &templates, &Cancel::never())
            .unwrap()
            .passed
    );
    let height = PassRule::AnyOf(vec!["height".into()]);
    assert!(
        !run(&with_rule(height), &image, &templates, &Cancel::never())
            .unwrap()
            .passed
    );
    // The rule names steps of the task, and at least one.
    let unknown = with_rule(PassRule::AllOf(vec!["base".into(), "heigth".into()]));
    let violations = unknown.violations(|_| true);
    assert_eq!(violations.len(), 1, "{violations:?}");
    assert_eq!(violations[0].path, "pass.steps[1]");
    let empty = with_rule(PassRule::AnyOf(Vec::new())).violations(|_| true);
    assert_eq!(empty[0].path, "pass.steps");
}

#[test]
fn a_position_with_a_scale_measures_and_reports_millimetres() {
    let templates = templates();
    let image = scene(
        HeadlampAssembly {
            lwr: Placement::Displaced(30.0, -40.0),
            ..HeadlampAssembly::GOOD
        },
        71,
    );
    let (fixture, _) = ring_fixture(&image, &templates);
    let params = PositionParams {
        mm_per_px: Some(0.1),
        ..position_params()
    };
    let outcome = position(
        &image,
        &stored(&templates.lwr, LWR),
        LWR,
        &fixture,
        &params,
        &Cancel::never(),
    )
    .unwrap();
    // 50 px off at 0.1 mm per pixel; the 10 px tolerance is 1 mm.
    let value = outcome.value.unwrap();
    assert!((value - 5.0).abs() < 0.3, "{value}");
    assert!(
        outcome
            .reason
            .contains("mm from its place (tolerance 1.0 mm)"),
        "{}",
        outcome.reason
    );
}
