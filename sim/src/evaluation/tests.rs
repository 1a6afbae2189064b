use super::*;

/// The experiment at the extremes and the tuning level (the full run is the example's):
/// the closed loop finds everything within millimetres; the open loop loses objects in
/// candle light.
#[test]
fn closed_loop_reconstructs_everything_where_open_loop_loses_objects() {
    let experiment = illumination_experiment(
        &[Layout::fixed()],
        &[15.0, 200.0, 570.0],
        &COLOUR_TEMPERATURES_K,
        5,
        |_| {},
    )
    .unwrap();
    let [open, closed] = &experiment.summaries;
    assert_eq!(closed.detected, closed.total, "{closed:?}");
    assert!(open.detected < open.total, "{open:?}");
    // The targets (mean ≤ 1 mm, max ≤ 3 mm on every axis and the size).
    for axis in 0..4 {
        assert!(closed.mean[axis] < 0.001, "closed mean {:?}", closed.mean);
        assert!(closed.max[axis] < 0.003, "closed max {:?}", closed.max);
    }
    let table = experiment.table_markdown();
    assert!(table.contains("| closed loop | mean |"), "{table}");
    let svg = experiment.plot_svg();
    assert_eq!(svg.matches("class=\"series\"").count(), 4);
    assert!(
        svg.contains("class=\"lost\""),
        "the open loop's losses are marked"
    );
}

/// The odd tuning layouts hide part of one bottle behind another: its depth comes from
/// its visible side (the hidden one shows the occluder's disparity) and stays within
/// millimetres, where taking both sides put it 5-10 mm off.
#[test]
fn partly_hidden_bottles_are_placed_from_their_visible_side() {
    let layouts = [1, 3, 5].map(Layout::seeded);
    let experiment =
        illumination_experiment(&layouts, &[200.0], &COLOUR_TEMPERATURES_K, 5, |_| {}).unwrap();
    let closed = &experiment.summaries[1];
    assert_eq!(closed.detected, closed.total, "{closed:?}");
    let depths: Vec<(f64, f64)> = experiment
        .samples
        .iter()
        .filter(|sample| sample.method == Method::ClosedLoop)
        .filter_map(|sample| sample.depth)
        .collect();
    for (error, sigma) in &depths {
        assert!(error.abs() < 0.003, "{error} m off (σ {sigma})");
    }
    assert!(closed.mean[2] < 0.001, "mean |Ze| {}", closed.mean[2]);
}

/// Candle light under a bulb on the evaluation layouts whose bottles fade below the saturation
/// floor (1002, 1003): the dim-light retry finds them, and their depth stays within the
/// paper's maximum.
#[test]
fn candle_light_under_a_bulb_loses_no_object_on_unseen_layouts() {
    let layouts = [1002, 1003].map(Layout::seeded);
    let experiment = illumination_experiment(&layouts, &[15.0], &[2800.0], 5, |_| {}).unwrap();
    let closed = &experiment.summaries[1];
    assert_eq!(closed.detected, closed.total, "{closed:?}");
    assert!(
        closed.max[2] < 0.0029,
        "max |Ze| {}: {:?}",
        closed.max[2],
        experiment.samples
    );
}

/// The 3x3 covariance each position comes with is honest on the layouts nothing is tuned on:
/// 95 % of the true positions inside its 95 % ellipsoid over all classes, in candle light, dim
/// light and office light under both colour temperatures. Per class it is as honest as the
/// depth's σ it holds: a glass's depth misses its 2σ a little more often than 5 % at some noise
/// seeds (93 % here), which the depth issue's per-class σ work is for; 90 % is the floor a
/// class must keep meanwhile.
#[test]
fn the_claimed_covariance_holds_the_true_position() {
    let layouts = crate::EVALUATION_LAYOUTS.map(Layout::seeded);
    let experiment = illumination_experiment(
        &layouts,
        &[15.0, 100.0, 570.0],
        &COLOUR_TEMPERATURES_K,
        5,
        |_| {},
    )
    .unwrap();
    let table = experiment.depth_by_class_markdown();
    let overall = experiment.inside_ellipsoid(None);
    assert!(overall >= 0.95, "{:.0} % inside\n{table}", overall * 1e2);
    for class in ObjectClass::ALL {
        let inside = experiment.inside_ellipsoid(Some(class));
        assert!(
            inside >= 0.9,
            "{}: {:.0} % inside\n{table}",
            class.name(),
            inside * 1e2,
        );
    }
}
