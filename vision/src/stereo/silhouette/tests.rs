use super::bar::{bar_hull, hull_extent};
use super::standing::{End, end_along};
use super::*;

/// A circle seen a little from above: its top row is its far rim's, above its centre's.
/// Placed from that row, the circle's centre comes back from a start 2 cm off.
#[test]
fn an_end_is_placed_where_its_circle_reaches_the_edge() {
    let camera = Camera::of(&Matrix3x4::new(
        800.0, 0.0, 512.0, 0.0, 0.0, 800.0, 384.0, 0.0, 0.0, 0.0, 1.0, 0.0,
    ));
    // An axis tilted towards the camera, as the head's 15° tilt gives.
    let point = Vector3::new(-0.1, -0.05, 1.0);
    let direction = Vector3::new(0.0, -1.0, -0.27).normalize();
    let radius = |_: f64| 0.03;
    let truth = 0.12;
    // The far rim's top row, from a fine sampling of the circle.
    let centre = point + direction * truth;
    let u = direction.cross(&Vector3::x()).normalize();
    let v = direction.cross(&u);
    let top = (0..100_000)
        .map(|index| {
            let angle = std::f64::consts::TAU * f64::from(index) / 100_000.0;
            camera
                .project(&(centre + (u * angle.cos() + v * angle.sin()) * 0.03))
                .unwrap()
                .y
        })
        .fold(f64::INFINITY, f64::min);
    let found = end_along(
        &camera,
        &point,
        &direction,
        radius,
        End::Top,
        top,
        truth + 0.02,
    )
    .expect("settles");
    assert!((found - truth).abs() < 1e-5, "{found} vs {truth}");
    // The top row lies above the centre's projection by the rim's apparent half-height.
    let middle = camera.project(&centre).unwrap();
    assert!(middle.y - top > 1.5, "{} vs {top}", middle.y);
}

#[test]
fn the_hull_of_two_discs_spans_the_bar() {
    let camera = Camera::of(&Matrix3x4::new(
        800.0, 0.0, 512.0, 0.0, 0.0, 800.0, 384.0, 0.0, 0.0, 0.0, 1.0, 0.0,
    ));
    let hull = bar_hull(
        &camera,
        &Vector3::new(-0.1, 0.0, 1.0),
        &Vector3::new(0.1, 0.0, 1.0),
        0.01,
    );
    let (low, high) = hull_extent(&hull, 1, 384.0).unwrap();
    // The ends' rims nearest the optical axis... and the discs' own extent seen edge-on.
    assert!((low - (512.0 - 80.0)).abs() < 1.0, "{low}");
    assert!((high - (512.0 + 80.0)).abs() < 1.0, "{high}");
    assert!(hull_extent(&hull, 1, 384.0 + 7.9).is_some());
    assert!(hull_extent(&hull, 1, 384.0 + 8.1).is_none());
    let (top, bottom) = hull_extent(&hull, 0, 512.0).unwrap();
    assert!(
        (top - 376.0).abs() < 0.01 && (bottom - 392.0).abs() < 0.01,
        "{top} {bottom}"
    );
}
