//! The service's part of reading documents: its own rules beside the model's, and
//! overrides. How documents read and what the model checks is tested in the vision crate.

use rovis_vision::inspect::{HeightRangeStep, StepKind};

use super::*;

/// The paper's screw task as it ships.
const SCREW: &str = include_str!("../../../../deploy/tasks/screw.toml");

fn violations(error: ServiceError) -> Vec<(String, String)> {
    match error {
        ServiceError::InvalidArgument { violations } => violations
            .into_iter()
            .map(|violation| (violation.field, violation.description))
            .collect(),
        other => panic!("expected field violations, got {other}"),
    }
}

#[test]
fn the_services_rules_and_the_models_come_back_together() {
    let bad = SCREW
        .replace("name = \"screw\"", "name = \"../screw\"")
        .replace("min = 270", "min = 400")
        .replace("template = \"screw_base\"", "template = \"screw_bass\"")
        .replace("min_score = 0.6", "min_score = 1.5");
    let error = validated(from_toml(&bad).unwrap(), |name| name == "screw_base").unwrap_err();
    let paths: Vec<String> = violations(error)
        .into_iter()
        .map(|(path, _)| path)
        .collect();
    assert_eq!(
        paths,
        [
            "name",
            "steps[0].min_score",
            "steps[1].max",
            "steps[0].template"
        ]
    );
    let typo = from_toml(&SCREW.replace("min = 270", "minimum = 270")).unwrap_err();
    assert_eq!(violations(typo)[0].0, "steps[1].minimum");
}

#[test]
fn overrides_change_one_parameter_and_are_checked() {
    let document = from_toml(SCREW).unwrap();
    let changed =
        with_overrides(&document, &[("height".into(), "max".into(), "330".into())]).unwrap();
    let StepKind::HeightRange(HeightRangeStep { max, .. }) = &changed.steps[1].kind else {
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
