use rovis_vision::inspect::{LocateParams, StepKind};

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
    let error =
        with_overrides(&document, &[("height".into(), "max".into(), "high".into())]).unwrap_err();
    assert_eq!(violations(error)[0].0, "overrides[0]");
    let error = with_overrides(
        &document,
        &[("height".into(), "max".into(), "\"high\"".into())],
    )
    .unwrap_err();
    assert_eq!(violations(error)[0].0, "overrides");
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

/// The table's kind names are the vision crate's: a result names its step's kind by
/// `StepKind::name`, and a user writes it back into a document.
#[test]
fn every_kind_is_named_as_the_vision_crate_names_it() {
    let document = TaskDocument::from_toml(EVERY_KIND).unwrap();
    let mut written: Vec<&str> = document.steps.iter().map(StepDocument::kind).collect();
    written.dedup();
    assert_eq!(
        written,
        StepDocument::KINDS,
        "one step of every kind, in the table's order"
    );
    let task = document.to_task(|_| true).unwrap();
    for (step, typed) in document.steps.iter().zip(&task.steps) {
        assert_eq!(step.kind(), typed.kind.name(), "step {}", step.name());
        assert_eq!(step.name(), typed.name);
    }
}

/// Parameters a document leaves out take the vision crate's defaults where it has them.
#[test]
fn left_out_parameters_take_the_vision_defaults() {
    let task = TaskDocument::from_toml(EVERY_KIND)
        .unwrap()
        .to_task(|_| true)
        .unwrap();
    let StepKind::Locate { params, .. } = &task.steps[0].kind else {
        panic!("{:?}", task.steps[0].kind);
    };
    assert_eq!(params.radius_px, LocateParams::default().radius_px);
    let StepKind::Circle { params, .. } = &task.steps[3].kind else {
        panic!("{:?}", task.steps[3].kind);
    };
    let vision = rovis_vision::inspect::checks::CircleParams::default();
    assert_eq!(
        (
            params.edge_threshold,
            params.votes,
            params.tolerance_px,
            params.min_outline_share
        ),
        (
            vision.edge_threshold,
            vision.votes,
            vision.tolerance_px,
            vision.min_outline_share
        )
    );
}
