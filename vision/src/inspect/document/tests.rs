use super::*;
use crate::inspect::checks::CircleParams;
use crate::inspect::{HueSegmentStep, LocateParams, Param, ParamType, PositionStep, Presence};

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

/// The paths of what [`Task::violations`] finds in a document that reads (the screw's
/// template known).
fn problems(document: &str) -> Vec<String> {
    Task::from_toml(document)
        .unwrap()
        .violations(|name| name == "screw_base")
        .into_iter()
        .map(|violation| violation.path)
        .collect()
}

fn refused(document: &str) -> Violation {
    Task::from_toml(document).unwrap_err()
}

#[test]
fn a_good_document_reads_with_defaults_and_round_trips_in_both_forms() {
    let task = Task::from_toml(SCREW).unwrap();
    assert!(task.violations(|name| name == "screw_base").is_empty());
    assert_eq!(task.steps.len(), 2);
    let StepKind::Locate(locate) = &task.steps[0].kind else {
        panic!("{:?}", task.steps[0].kind);
    };
    assert_eq!((locate.min_score, locate.radius_px), (0.6, 60));
    assert_eq!(locate.params(), LocateParams::default());
    let again = Task::from_toml(&task.to_toml().unwrap()).unwrap();
    assert_eq!(again, task);
    let json = serde_json::to_string(&task).unwrap();
    assert_eq!(Task::from_json(&json).unwrap(), task);
}

#[test]
fn wrong_fields_are_named_by_path() {
    let typo = refused(&SCREW.replace("min = 270", "minimum = 270"));
    assert_eq!(typo.path, "steps[1].minimum", "{typo:?}");
    assert!(typo.message.contains("expected one of"), "{typo:?}");
    let wrong_type = refused(&SCREW.replace("min = 270", "min = \"low\""));
    assert_eq!(wrong_type.path, "steps[1].min", "{wrong_type:?}");
    let unknown_kind = refused(&SCREW.replace("kind = \"height_range\"", "kind = \"laser\""));
    assert_eq!(unknown_kind.path, "steps[1].kind");
    assert!(
        unknown_kind.message.contains("height_range"),
        "lists the kinds: {unknown_kind:?}"
    );
    let nameless = refused(&SCREW.replace("name = \"base\"", ""));
    assert_eq!(nameless.path, "steps[0].name");
    let nested = refused(&SCREW.replace(
        "template = \"screw_base\"",
        "template = \"screw_base\"\nrotation = { max_deg = 1, step = 0.5 }",
    ));
    assert_eq!(nested.path, "steps[0].rotation.step", "{nested:?}");
    let json = Task::from_json(
        r#"{"name": "x", "steps": [{"kind": "locate", "name": "a", "template": 5}]}"#,
    )
    .unwrap_err();
    assert_eq!(json.path, "steps[0].template", "{json:?}");
    let top = refused(&format!("colour = 3\n{SCREW}"));
    assert_eq!(top.path, "colour", "{top:?}");
    let syntax = refused("name = ");
    assert_eq!(syntax.path, "document", "{syntax:?}");
}

#[test]
fn every_problem_of_a_readable_document_comes_back_at_once_parameters_first() {
    let bad = SCREW.replace("min = 270", "min = 400").replace(
        "template = \"screw_base\"",
        "template = \"screw_bass\"\nmin_score = 1.5",
    );
    assert_eq!(
        problems(&bad),
        ["steps[0].min_score", "steps[1].max", "steps[0].template"]
    );
}

#[test]
fn a_hue_segment_step_takes_its_colour_and_counts_with_defaults_and_checks_them() {
    let with_colour = format!(
        "{SCREW}\n[[steps]]\nname = \"contact\"\nkind = \"hue_segment\"\nfixture = \"base\"\n\
             region = [2934, 1804, 640, 640]\nhue = 13\nmax_count = 1\n"
    );
    let task = Task::from_toml(&with_colour).unwrap();
    let StepKind::HueSegment(step @ HueSegmentStep { fixture, .. }) = &task.steps[2].kind else {
        panic!("{:?}", task.steps[2].kind);
    };
    assert_eq!(fixture.as_deref(), Some("base"));
    let params = step.params();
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
        problems(&bad),
        [
            "steps[2].hue",
            "steps[2].hue_tolerance",
            "steps[2].max_count"
        ]
    );
}

#[test]
fn a_pass_rule_names_the_deciding_steps_and_round_trips() {
    let ruled = SCREW.replace(
        "[[steps]]\n        name = \"base\"",
        "[pass]\n        steps = [\"height\"]\n        rule = \"any\"\n\n        [[steps]]\n        name = \"base\"",
    );
    let task = Task::from_toml(&ruled).unwrap();
    assert_eq!(task.pass, PassRule::AnyOf(vec!["height".into()]));
    assert_eq!(Task::from_toml(&task.to_toml().unwrap()).unwrap(), task);
    let typo = refused(&ruled.replace("rule = \"any\"", "rule = \"most\""));
    assert_eq!(typo.path, "pass.rule", "{typo:?}");
    let unknown = ruled.replace("steps = [\"height\"]", "steps = [\"height\", \"depth\"]");
    assert_eq!(problems(&unknown), ["pass.steps[1]"]);
    let empty = ruled.replace("steps = [\"height\"]", "steps = []");
    assert_eq!(problems(&empty), ["pass.steps"]);
    // Without `[pass]` every step decides, and the written form leaves it out.
    let plain = Task::from_toml(SCREW).unwrap();
    assert_eq!(plain.pass, PassRule::All);
    assert!(!plain.to_toml().unwrap().contains("[pass]"));
}

#[test]
fn a_position_tolerance_is_in_pixels_or_in_mm_with_a_scale() {
    let part = |tolerance: &str| {
        Task::from_toml(&format!(
            "name = \"lwr\"\n[[steps]]\nname = \"part\"\nkind = \"position\"\ntemplate = \"lwr\"\n{tolerance}\n"
        ))
        .unwrap()
    };
    let in_mm = part("tolerance_mm = 2.0\nmm_per_px = 0.1");
    assert!(in_mm.violations(|_| true).is_empty());
    let StepKind::Position(step @ PositionStep { .. }) = &in_mm.steps[0].kind else {
        panic!("{:?}", in_mm.steps[0].kind);
    };
    let params = step.params();
    assert_eq!((params.tolerance_px, params.mm_per_px), (20.0, Some(0.1)));
    for (tolerance, path) in [
        ("tolerance_mm = 2.0", "steps[0].mm_per_px"),
        (
            "tolerance_px = 5\ntolerance_mm = 2.0\nmm_per_px = 0.1",
            "steps[0].tolerance_mm",
        ),
        ("", "steps[0].tolerance_px"),
    ] {
        let found = part(tolerance).violations(|_| true);
        assert_eq!(found[0].path, path, "{tolerance}: {found:?}");
    }
}

/// One step of every kind, each with only its required parameters.
const EVERY_KIND: &str = r#"
    name = "every"
    [[steps]]
    name = "a"
    kind = "locate"
    template = "ring"
    [[steps]]
    name = "b"
    kind = "locate"
    template = "screw_base"
    [[steps]]
    name = "ab"
    kind = "fixture"
    first = "a"
    second = "b"
    [[steps]]
    name = "ring"
    kind = "circle"
    locate = "a"
    min_radius_px = 10
    max_radius_px = 200
    [[steps]]
    name = "colour"
    kind = "color_diff"
    template = "ring"
    max_pixels = 100
    [[steps]]
    name = "height"
    kind = "height_range"
    fixture = "b"
    region = [0, 0, 10, 10]
    min = 1
    max = 2
    [[steps]]
    name = "part"
    kind = "position"
    template = "ring"
    tolerance_px = 5
    compare = { metric = "mean_abs_diff", max = 12 }
    [[steps]]
    name = "holes"
    kind = "blob_count"
    region = [0, 0, 10, 10]
    min_area_px = 4
    min_count = 1
    max_count = 3
    [[steps]]
    name = "coloured"
    kind = "hue_segment"
    region = [0, 0, 10, 10]
"#;

/// Every kind reads, is valid with only its required parameters, writes back as it was read,
/// and a left-out check parameter is the check's own default.
#[test]
fn every_kind_reads_and_writes_itself_with_the_checks_defaults() {
    let task = Task::from_toml(EVERY_KIND).unwrap();
    assert!(task.violations(|_| true).is_empty());
    let mut kinds: Vec<&str> = task.steps.iter().map(|step| step.kind.name()).collect();
    kinds.dedup();
    assert_eq!(kinds, StepKind::KINDS, "one step of every kind, in order");
    let written = task.to_toml().unwrap();
    assert_eq!(Task::from_toml(&written).unwrap(), task, "{written}");
    let StepKind::Circle(circle) = &task.steps[3].kind else {
        panic!("{:?}", task.steps[3].kind);
    };
    assert_eq!(
        circle.params(),
        CircleParams {
            min_radius_px: 10,
            max_radius_px: 200,
            ..CircleParams::default()
        }
    );
}

/// The written form is the one stored documents have (kind, name, then the parameters in
/// their order; nested tables after), so an unchanged task written again is the same text and
/// stays one version.
#[test]
fn the_written_form_is_the_stored_one() {
    let task = Task::from_toml(include_str!("../../../../deploy/tasks/lwr_drive.toml")).unwrap();
    let written = task.to_toml().unwrap();
    let position = written.split("[[steps]]").nth(4).unwrap();
    assert_eq!(
        position.trim(),
        "kind = \"position\"\nname = \"lwr_position\"\ntemplate = \"lwr\"\nfixture = \"housing\"\n\
         radius_px = 100\nmin_score = 0.6\ntolerance_px = 10.0\ntolerance_deg = 2.0\n\n\
         [steps.rotation]\nmax_deg = 12.0\nstep_deg = 2.0\n\n\
         [steps.compare]\nmetric = \"one_minus_correlation\"\nmax = 0.3",
        "{written}"
    );
    assert!(
        written.starts_with("name = \"lwr_drive\"\ndescription = "),
        "{written}"
    );
}

#[test]
fn a_gate_policy_is_read_checked_and_written_only_when_not_the_default() {
    let gated = SCREW.replace(
        "[[steps]]\n        name = \"base\"",
        "[gate]\n        false_reject_budget = 2\n        min_margin = 0.1\n\n        [[steps]]\n        name = \"base\"",
    );
    let task = Task::from_toml(&gated).unwrap();
    assert_eq!(
        (task.gate.false_reject_budget, task.gate.min_margin),
        (2, 0.1)
    );
    assert_eq!(Task::from_toml(&task.to_toml().unwrap()).unwrap(), task);
    assert_eq!(
        problems(&gated.replace("min_margin = 0.1", "min_margin = 1.5")),
        ["gate.min_margin"]
    );
    let typo = refused(&gated.replace("min_margin", "min_margn"));
    assert!(typo.path.starts_with("gate"), "{typo:?}");
    let plain = Task::from_toml(SCREW).unwrap();
    assert!(plain.gate.is_default());
    assert!(!plain.to_toml().unwrap().contains("[gate]"));
}

#[test]
fn an_archive_policy_is_read_checked_and_written_only_when_not_the_default() {
    let sampled = SCREW.replace(
        "[[steps]]\n        name = \"base\"",
        "[archive]\n        keep = \"sample\"\n        share = 0.25\n\n        [[steps]]\n        name = \"base\"",
    );
    let task = Task::from_toml(&sampled).unwrap();
    assert_eq!(task.archive.keep, crate::inspect::ArchiveKeep::Sample);
    assert_eq!(Task::from_toml(&task.to_toml().unwrap()).unwrap(), task);
    assert_eq!(
        problems(&sampled.replace("share = 0.25", "share = 2")),
        ["archive.share"]
    );
    let typo = refused(&sampled.replace("\"sample\"", "\"sampled\""));
    assert!(typo.path.starts_with("archive"), "{typo:?}");
    let plain = Task::from_toml(SCREW).unwrap();
    assert_eq!(plain.archive.keep, crate::inspect::ArchiveKeep::Failed);
    assert!(!plain.to_toml().unwrap().contains("[archive]"));
}

#[test]
fn a_sampled_archive_keeps_every_failure_and_about_its_share_of_passes() {
    use crate::inspect::{ArchiveKeep, ArchivePolicy};
    let policy = ArchivePolicy {
        keep: ArchiveKeep::Sample,
        share: 0.1,
    };
    assert!((1..=1000).all(|id| policy.keeps(id, false)));
    let kept = (1..=10_000).filter(|&id| policy.keeps(id, true)).count();
    assert!((850..=1150).contains(&kept), "{kept} of 10000 passes kept");
    // The same ids every time: a replayed shift keeps the same parts.
    let again = (1..=10_000).filter(|&id| policy.keeps(id, true)).count();
    assert_eq!(kept, again);
    let none = ArchivePolicy {
        keep: ArchiveKeep::None,
        share: 1.0,
    };
    assert!(!none.keeps(7, false));
    let failed = ArchivePolicy::default();
    assert!(failed.keeps(7, false) && !failed.keeps(7, true));
}

/// The preprocessing's limits are written once (`Preprocess::out_of_range`): the document's
/// check names each parameter outside them by path, and a run refuses the same values.
#[test]
fn preprocessing_limits_are_one_rule_for_the_document_and_the_run() {
    let document = format!(
        "{SCREW}
        [[steps]]
        name = \"scratches\"
        kind = \"color_diff\"
        template = \"screw_base\"
        fixture = \"base\"
        median = 4
        clahe = {{ clip_limit = 50.0, tiles = 8 }}
        max_pixels = 10
        "
    );
    assert_eq!(
        problems(&document),
        ["steps[2].clahe.clip_limit", "steps[2].median"]
    );
    let task = Task::from_toml(&document).unwrap();
    let StepKind::ColorDiff(step) = &task.steps[2].kind else {
        panic!("{:?}", task.steps[2].kind);
    };
    let region = opencv::core::Mat::new_rows_cols_with_default(
        8,
        8,
        opencv::core::CV_8UC3,
        opencv::core::Scalar::all(0.0),
    )
    .unwrap();
    let refused = crate::inspect::preprocess(&region, &step.preprocess()).unwrap_err();
    assert!(
        refused.to_string().starts_with("clahe.clip_limit = 50"),
        "{refused}"
    );
}

/// A value of the parameter's type inside its range, every optional part given.
fn sample(param: &Param) -> serde_json::Value {
    use serde_json::json;
    match param.ty {
        ParamType::Number { min, .. } => json!(min),
        ParamType::Integer { min, .. } => json!(min as i64),
        ParamType::Boolean => json!(true),
        ParamType::Step(_) => json!("earlier"),
        ParamType::Template => json!("part"),
        ParamType::Region => json!([0, 0, 1, 1]),
        ParamType::Choice(choices) => json!(choices[0]),
        ParamType::Table(inner) => sampled(inner),
    }
}

fn sampled(params: &[Param]) -> serde_json::Value {
    params
        .iter()
        .map(|param| (param.name.to_owned(), sample(param)))
        .collect::<serde_json::Map<_, _>>()
        .into()
}

fn read(kind: &str, parameters: serde_json::Value) -> Result<StepKind, serde_json::Error> {
    StepKind::deserialize_kind(kind, parameters).unwrap()
}

#[test]
fn each_kinds_parameter_table_is_its_documents_form() {
    for kind in StepKind::described() {
        let full = sampled(kind.params);
        // Every name of the table is a field (unknown ones are refused), with the table's type.
        let step =
            read(kind.name, full.clone()).unwrap_or_else(|error| panic!("{}: {error}", kind.name));
        // Every field is in the table: written back, the step has exactly the table's names.
        let written = serde_json::to_value(&step).unwrap();
        let names = |value: &serde_json::Value| {
            let mut names: Vec<String> = value.as_object().unwrap().keys().cloned().collect();
            names.sort();
            names
        };
        assert_eq!(names(&written), names(&full), "{}", kind.name);
        // The sample lies inside every range (once position's two tolerances, which exclude
        // each other, are one).
        let mut valid = full.clone();
        valid.as_object_mut().unwrap().remove("tolerance_mm");
        assert_eq!(
            read(kind.name, valid).unwrap().check_ranges(&str::to_owned),
            [],
            "{}",
            kind.name
        );
        for param in kind.params {
            let mut without = full.clone();
            without.as_object_mut().unwrap().remove(param.name);
            let read = read(kind.name, without);
            match param.presence {
                Presence::Required => {
                    assert!(read.is_err(), "{}.{} is required", kind.name, param.name)
                }
                Presence::Optional => {
                    let written = serde_json::to_value(read.unwrap()).unwrap();
                    assert!(
                        written.get(param.name).is_none(),
                        "{}.{} left out stays out",
                        kind.name,
                        param.name
                    );
                }
                Presence::Default(default) => {
                    let written = serde_json::to_value(read.unwrap()).unwrap();
                    assert_eq!(
                        written.get(param.name),
                        Some(&default()),
                        "{}.{}'s default",
                        kind.name,
                        param.name
                    );
                }
            }
        }
    }
}

#[test]
fn a_kinds_value_limits_are_numbers_of_its_table() {
    for kind in StepKind::described() {
        for (name, _) in kind.limits {
            let param = kind.params.iter().find(|param| param.name == *name);
            assert!(
                param.and_then(Param::range).is_some(),
                "{}.{name}",
                kind.name
            );
        }
    }
}

#[test]
fn a_number_outside_its_tables_range_is_refused_at_its_path() {
    for kind in StepKind::described() {
        for param in kind.params.iter().filter(|param| param.range().is_some()) {
            let (_, max) = param.range().unwrap();
            let mut beyond = sampled(kind.params);
            // Past the largest value the field's type can hold the document does not read at
            // all; inside it, the table's range refuses it.
            beyond[param.name] = serde_json::json!(max + 1.0);
            let Ok(step) = read(kind.name, beyond) else {
                continue;
            };
            let paths: Vec<String> = step
                .check_ranges(&str::to_owned)
                .into_iter()
                .map(|violation| violation.path)
                .collect();
            assert!(
                paths.contains(&param.name.to_owned()),
                "{}.{}: {paths:?}",
                kind.name,
                param.name
            );
        }
    }
}
