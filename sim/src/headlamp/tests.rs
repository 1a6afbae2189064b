use opencv::core::Rect;
use opencv::prelude::*;

use super::workcell::WORKCELL_DEFECTS;
use super::*;

#[test]
fn the_same_seed_gives_the_same_image_and_the_truth_follows_the_play() {
    let good = HeadlampAssembly::GOOD;
    let first = headlamp(&good, &Variation::WORKCELL, 5).unwrap();
    let again = headlamp(&good, &Variation::WORKCELL, 5).unwrap();
    assert_eq!(
        first.image.data_bytes().unwrap(),
        again.image.data_bytes().unwrap()
    );
    assert_eq!(first.truth, again.truth);
    let other = headlamp(&good, &Variation::WORKCELL, 6).unwrap();
    assert_ne!(first.truth.housing_center, other.truth.housing_center);
    let truth = &first.truth;
    assert!((truth.housing_center.x - 2304.0).abs() <= 20.0);
    assert!(truth.housing_angle_deg.abs() <= 0.5);
    assert!((0.85..=1.15).contains(&truth.gain));
    // The ring keeps its place on the housing: its offset turns with the housing.
    let offset = truth.ring_center - truth.housing_center;
    assert!((offset.norm() - RING_CENTER.0.hypot(RING_CENTER.1)).abs() < 1e-6);
}

#[test]
fn the_workcell_cycle_shows_every_defect_between_good_assemblies() {
    let shown: Vec<_> = (0..18).map(|index| workcell_assembly(index, 1)).collect();
    for (index, (assembly, label)) in shown.iter().enumerate() {
        assert_eq!(index % 2 == 0, *label == "good", "{index}: {label}");
        assert_eq!(*label == "good", *assembly == HeadlampAssembly::GOOD);
    }
    let defects: std::collections::BTreeSet<_> = shown.iter().map(|(_, label)| *label).collect();
    assert_eq!(defects.len(), WORKCELL_DEFECTS.len() + 1);
    assert_eq!(workcell_assembly(18, 1), shown[0]);
    // Each defect has the check that rejects it; the four checks all have one.
    let checks: std::collections::BTreeSet<_> = WORKCELL_DEFECTS
        .iter()
        .map(|(label, _, _)| rejected_by(label).unwrap())
        .collect();
    assert_eq!(checks.len(), 4, "{checks:?}");
    assert_eq!(rejected_by("good"), None);
    // Three good ones per defect.
    let labels: Vec<_> = (0..8).map(|index| workcell_assembly(index, 3).1).collect();
    assert_eq!(labels[..3], ["good"; 3]);
    assert_eq!(labels[3], WORKCELL_DEFECTS[0].0);
    assert_eq!(labels[7], WORKCELL_DEFECTS[1].0);
}

#[test]
fn the_templates_frame_their_parts_in_the_nominal_image() {
    let center = |rect: Rect| {
        (
            f64::from(rect.x) + f64::from(rect.width) / 2.0 - 2304.0,
            f64::from(rect.y) + f64::from(rect.height) / 2.0 - 1644.0,
        )
    };
    let parts = [SCREW_BASE_CENTER, LWR_CENTER, BULB_CENTER];
    for (spec, part) in TEMPLATES[1..].iter().zip(parts) {
        let (x, y) = center(spec.rect);
        assert!(
            (x - part.0).abs() <= 1.0 && (y - part.1).abs() <= 1.0,
            "{}",
            spec.name
        );
    }
    // The ring's template also holds the maker's mark to its right.
    let (x, y) = center(TEMPLATES[0].rect);
    assert!(x > RING_CENTER.0 && (y - RING_CENTER.1).abs() <= 1.0);
    // The screw stands inside its area, right above the base.
    let area = SCREW_AREA;
    let base = TEMPLATES[1].rect;
    assert_eq!(area.y + area.height, base.y + 10);
    assert!(area.x > base.x && area.x + area.width < base.x + base.width);
}

#[test]
fn the_nominal_image_has_everything_where_the_constants_say() {
    let scene = headlamp(&HeadlampAssembly::GOOD, &Variation::NONE, 1).unwrap();
    let truth = &scene.truth;
    assert_eq!(truth.housing_center, Point2::new(2304.0, 1644.0));
    assert_eq!(truth.housing_angle_deg, 0.0);
    assert_eq!(
        truth.lwr,
        Some((
            Point2::new(2304.0 + LWR_CENTER.0, 1644.0 + LWR_CENTER.1),
            0.0
        ))
    );
    // The ring's dark band is where its radius says.
    let (x, y) = (
        (truth.ring_center.x + RING_RADIUS - RING_THICKNESS / 2.0) as i32,
        truth.ring_center.y as i32,
    );
    let pixel = scene.image.at_2d::<opencv::core::Vec3b>(y, x).unwrap();
    assert!(pixel[0] < 80, "{pixel:?}");

    let moved = HeadlampAssembly {
        lwr: Placement::Displaced(30.0, -20.0),
        bulb_holder: Placement::Missing,
        ..HeadlampAssembly::GOOD
    };
    let scene = headlamp(&moved, &Variation::NONE, 1).unwrap();
    let (center, angle) = scene.truth.lwr.unwrap();
    assert_eq!(
        center,
        Point2::new(2304.0 + LWR_CENTER.0 + 30.0, 1644.0 + LWR_CENTER.1 - 20.0)
    );
    assert_eq!(angle, 0.0);
    assert_eq!(scene.truth.bulb_holder, None);
    let turned = HeadlampAssembly {
        lwr: Placement::Rotated(6.0),
        ..HeadlampAssembly::GOOD
    };
    let (_, angle) = headlamp(&turned, &Variation::NONE, 1)
        .unwrap()
        .truth
        .lwr
        .unwrap();
    assert!((angle - 6.0).abs() < 1e-9);
}
