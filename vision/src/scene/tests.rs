use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use opencv::core::Rect;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::*;

/// A camera at the base's origin looking along its z axis, the whole 640x480 image searched.
fn view(time_ms: i64) -> View {
    View {
        camera_id: "bumblebee".into(),
        base_t_camera: Isometry3::identity(),
        intrinsics: PinholeIntrinsics::centred(640, 480, 500.0),
        searched: Rect::new(0, 0, 640, 480),
        time_ms,
    }
}

fn bottle(at: Vector3<f64>, sigma_m: f64) -> Observation {
    Observation {
        class: ObjectClass::Bottle,
        position: UncertainPoint {
            position: at,
            covariance: Matrix3::identity() * sigma_m * sigma_m,
        },
        primitive: Primitive {
            shape: Shape::Cylinder {
                radius_m: 0.035,
                height_m: 0.2,
            },
            pose: Isometry3::from_parts(
                Translation3::from(at + Vector3::new(0.0, 0.1, 0.0)),
                UnitQuaternion::identity(),
            ),
        },
    }
}

fn noisy(truth: Vector3<f64>, sigma_m: f64, rng: &mut Xoshiro256PlusPlus) -> Vector3<f64> {
    let normal = Normal::new(0.0, sigma_m).unwrap();
    truth + Vector3::from_fn(|_, _| normal.sample(rng))
}

#[test]
fn one_bottle_seen_from_five_views_is_one_object_nearer_the_truth() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let truth = Vector3::new(0.05, 0.0, 0.8);
    let mut scene = Scene::default();
    for time in 0..5 {
        let observed = scene.observe(
            &view(time),
            vec![bottle(noisy(truth, 0.002, &mut rng), 0.002)],
        );
        let changes = &observed.changes;
        assert_eq!(changes.len(), 1, "{changes:?}");
        assert_eq!(
            matches!(changes[0], Change::Added(_)),
            time == 0,
            "{changes:?}"
        );
        assert_eq!(observed.ids, ["bottle-0"]);
    }
    let [object] = scene.objects() else {
        panic!("{:?}", scene.objects());
    };
    assert_eq!((object.id.as_str(), object.observations), ("bottle-0", 5));
    assert_eq!((object.first_seen_ms, object.last_seen_ms), (0, 4));
    // Five views' information: σ² / 5 per axis.
    assert!((object.position.covariance[(0, 0)] - 0.002f64.powi(2) / 5.0).abs() < 1e-12);
    assert!(object.position.mahalanobis_squared(&truth) < GATE_CHI_SQUARED);
    // The primitive moved with the fused point.
    let centre = object.primitive.pose.translation.vector;
    assert!((centre - object.position.position - Vector3::new(0.0, 0.1, 0.0)).norm() < 1e-12);
}

#[test]
fn two_bottles_side_by_side_stay_two_over_many_views() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let (a, b) = (Vector3::new(0.0, 0.0, 0.8), Vector3::new(0.072, 0.0, 0.8));
    let mut scene = Scene::default();
    for time in 0..20 {
        // A generous claimed σ, which puts each inside the other's χ² gate.
        let sigma = 0.02;
        let observations = vec![
            bottle(noisy(b, 0.003, &mut rng), sigma),
            bottle(noisy(a, 0.003, &mut rng), sigma),
        ];
        scene.observe(&view(time), observations);
    }
    let objects = scene.objects();
    assert_eq!(objects.len(), 2, "{objects:?}");
    for truth in [a, b] {
        assert!(
            objects.iter().any(|object| {
                (object.position.position - truth).norm() < 0.003 && object.observations == 20
            }),
            "{truth} in {objects:?}"
        );
    }
}

#[test]
fn a_biased_view_is_merged_when_nearer_than_two_bottles_can_stand() {
    let mut scene = Scene::default();
    let truth = Vector3::new(0.0, 0.0, 0.8);
    scene.observe(&view(0), vec![bottle(truth, 0.001)]);
    // 6 mm off with a claimed 1 mm: outside the χ² gate, inside the bottle's radius.
    let biased = bottle(truth + Vector3::new(0.006, 0.0, 0.0), 0.001);
    let changes = scene.observe(&view(1), vec![biased]).changes;
    assert!(matches!(&changes[..], [Change::Updated(_)]), "{changes:?}");
    assert_eq!(scene.objects().len(), 1);
}

#[test]
fn classes_are_never_merged() {
    let mut scene = Scene::default();
    let at = Vector3::new(0.0, 0.0, 0.8);
    scene.observe(&view(0), vec![bottle(at, 0.002)]);
    let glass = Observation {
        class: ObjectClass::Glass,
        ..bottle(at, 0.002)
    };
    let observed = scene.observe(&view(1), vec![glass, bottle(at, 0.002)]);
    assert_eq!(observed.ids, ["glass-1", "bottle-0"], "{observed:?}");
    assert_eq!(scene.objects().len(), 2);
}

#[test]
fn an_object_missing_where_it_should_be_is_stale_then_removed_and_one_out_of_view_is_kept() {
    let mut scene = Scene::default();
    let (here, behind) = (Vector3::new(0.0, 0.0, 0.8), Vector3::new(0.0, 0.0, -0.8));
    scene.observe(&view(0), vec![bottle(here, 0.002), bottle(behind, 0.002)]);
    let changes = scene.observe(&view(1), Vec::new()).changes;
    let [Change::Updated(stale)] = &changes[..] else {
        panic!("{changes:?}");
    };
    assert!(stale.is_stale() && stale.id == "bottle-0", "{stale:?}");
    // Found again: no longer stale.
    scene.observe(&view(2), vec![bottle(here, 0.002)]);
    assert!(!scene.objects()[0].is_stale());
    scene.observe(&view(3), Vec::new());
    let changes = scene.observe(&view(4), Vec::new()).changes;
    let [Change::Removed { id, reason }] = &changes[..] else {
        panic!("{changes:?}");
    };
    assert_eq!(id, "bottle-0");
    assert!(reason.contains("2 views"), "{reason}");
    // Behind the camera: never expected, never a miss.
    let [kept] = scene.objects() else {
        panic!("{:?}", scene.objects());
    };
    assert_eq!((kept.id.as_str(), kept.misses), ("bottle-1", 0));
}

#[test]
fn only_the_searched_region_counts_as_seen() {
    let mut scene = Scene::default();
    let at = Vector3::new(0.2, 0.0, 0.8); // u = 445
    scene.observe(&view(0), vec![bottle(at, 0.002)]);
    let left_half = View {
        searched: Rect::new(0, 0, 320, 480),
        ..view(1)
    };
    assert!(scene.observe(&left_half, Vec::new()).changes.is_empty());
    assert!(!left_half.expects(&at) && view(1).expects(&at));
}

#[test]
fn beyond_its_limit_the_scene_drops_what_it_saw_least_recently() {
    let mut scene = Scene::default();
    let at = |x: f64| Vector3::new(x, 0.0, 0.8);
    // Three bottles 20 cm apart, each seen once at its own time; the first seen again last.
    for (time, x) in [(0, -0.2), (1, 0.0), (2, 0.2)] {
        let mut looking = view(time);
        // Each view searches only where its bottle is, so the others are not missed.
        looking.searched = Rect::new(0, 0, 1, 1);
        scene.observe(&looking, vec![bottle(at(x), 0.002)]);
    }
    let mut again = view(3);
    again.searched = Rect::new(0, 0, 1, 1);
    scene.observe(&again, vec![bottle(at(-0.2), 0.002)]);
    assert!(scene.evict_beyond(3).is_empty());
    let changes = scene.evict_beyond(2);
    assert_eq!(changes.len(), 1, "{changes:?}");
    let Change::Removed { id, reason } = &changes[0] else {
        panic!("{changes:?}");
    };
    assert_eq!(id, "bottle-1", "the one seen at time 1 and not since");
    assert!(reason.contains("at most 2 objects"), "{reason}");
    let left: Vec<&str> = scene
        .objects()
        .iter()
        .map(|object| object.id.as_str())
        .collect();
    assert_eq!(left, ["bottle-0", "bottle-2"]);
    assert_eq!(scene.evict_beyond(0).len(), 2);
    assert!(scene.objects().is_empty());
}

#[test]
fn ids_are_never_reused() {
    let mut scene = Scene::default();
    let at = Vector3::new(0.0, 0.0, 0.8);
    scene.observe(&view(0), vec![bottle(at, 0.002)]);
    assert_eq!(
        scene.forget("bottle-0").map(|object| object.id),
        Some("bottle-0".into())
    );
    assert_eq!(scene.forget("bottle-0"), None);
    scene.observe(&view(1), vec![bottle(at, 0.002)]);
    assert_eq!(scene.clear().len(), 1);
    assert_eq!(
        scene.observe(&view(2), vec![bottle(at, 0.002)]).ids,
        ["bottle-2"]
    );
    let restored = Scene::restored(scene.objects().to_vec(), scene.next_id());
    assert_eq!(restored, scene);
}

#[test]
fn the_picture_shows_every_object_in_both_views_and_marks_the_stale() {
    let mut scene = Scene::default();
    let (a, b) = (Vector3::new(0.0, 0.0, 0.8), Vector3::new(0.2, 0.0, 0.8));
    scene.observe(&view(0), vec![bottle(a, 0.002), bottle(b, 0.002)]);
    scene.observe(&view(1), vec![bottle(a, 0.002)]);
    let svg = scene_svg(scene.objects(), "scene <test>");
    assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
    assert!(svg.contains("scene &lt;test&gt;"));
    assert_eq!(svg.matches("<polygon").count(), 4, "two objects, two views");
    assert_eq!(
        svg.matches("stroke-dasharray").count(),
        2,
        "bottle-1 stale in both"
    );
    assert!(svg.contains(">bottle-0<") && svg.contains(">bottle-1 (stale)<"));
    let empty = scene_svg(&[], "nothing");
    assert!(empty.contains("the scene is empty") && !empty.contains("<polygon"));
}

#[test]
fn the_hull_of_a_square_with_inner_points_is_its_corners() {
    let hull = picture::convex_hull(vec![
        (0.0, 0.0),
        (1.0, 0.0),
        (0.5, 0.5),
        (1.0, 1.0),
        (0.0, 1.0),
        (0.2, 0.7),
        (1.0, 0.5),
    ]);
    assert_eq!(hull, [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]);
}
