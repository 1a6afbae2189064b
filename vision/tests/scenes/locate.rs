//! Template location on textured images with known shifts, gains and turns, and against the
//! full-frame matchTemplate a user would write first.

use nalgebra::Point2;
use opencv::core::{CV_8UC3, Mat, Point, Point2f, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use rovis_vision::VisionError;
use rovis_vision::inspect::*;

/// A grey-ish workpiece surface with parts of every size on it, seeded.
fn workpiece(width: i32, height: i32, seed: u64) -> Mat {
    let mut image =
        Mat::new_rows_cols_with_default(height, width, CV_8UC3, Scalar::all(90.0)).unwrap();
    rovis_sim::draw_random_shapes(&mut image, (width * height / 4000) as usize, 8..90, seed)
        .unwrap();
    image
}

/// `image` moved by (dx, dy) pixels (subpixel, bilinear) and turned by `angle_deg` about
/// `centre`, with its brightness scaled by `gain`.
fn moved(image: &Mat, dx: f64, dy: f64, angle_deg: f64, centre: Point2f, gain: f64) -> Mat {
    let mut transform = imgproc::get_rotation_matrix_2d(centre, angle_deg, 1.0).unwrap();
    *transform.at_2d_mut::<f64>(0, 2).unwrap() += dx;
    *transform.at_2d_mut::<f64>(1, 2).unwrap() += dy;
    let mut warped = Mat::default();
    imgproc::warp_affine(
        image,
        &mut warped,
        &transform,
        image.size().unwrap(),
        imgproc::INTER_LINEAR,
        opencv::core::BORDER_REFLECT,
        Scalar::default(),
    )
    .unwrap();
    let mut lit = Mat::default();
    warped.convert_to(&mut lit, -1, gain, 0.0).unwrap();
    lit
}

fn cut(image: &Mat, rect: Rect) -> Mat {
    Mat::roi(image, rect).unwrap().try_clone().unwrap()
}

#[test]
fn a_shifted_part_is_found_to_subpixel_under_a_gain_change() {
    let original = workpiece(1400, 1000, 7);
    let place = Rect::new(500, 380, 220, 160);
    let template = cut(&original, place);
    for (dx, dy, gain) in [(17.3, -9.6, 1.0), (-41.8, 33.25, 0.85), (0.0, 0.0, 1.15)] {
        let image = moved(&original, dx, dy, 0.0, Point2f::new(0.0, 0.0), gain);
        let found = locate(
            &image,
            &template,
            Point::new(place.x, place.y),
            &LocateParams::default(),
        )
        .unwrap();
        let truth = Point2::new(f64::from(place.x) + dx, f64::from(place.y) + dy);
        let off = (found.top_left - truth).norm();
        assert!(
            off < 0.2,
            "moved ({dx}, {dy}) x{gain}: found {found:?}, {off:.3} px off"
        );
        assert!(found.score > 0.9, "{found:?}");
        assert!(found.levels >= 2, "a pyramid was used: {found:?}");
    }
}

#[test]
fn a_turned_part_is_found_with_its_angle() {
    let original = workpiece(1400, 1000, 8);
    let place = Rect::new(560, 400, 240, 200);
    let template = cut(&original, place);
    let centre = Point2f::new(
        place.x as f32 + (place.width - 1) as f32 / 2.0,
        place.y as f32 + (place.height - 1) as f32 / 2.0,
    );
    let params = LocateParams {
        rotation: Some(RotationSearch {
            max_deg: 10.0,
            step_deg: 2.0,
        }),
        ..LocateParams::default()
    };
    for angle in [-7.0, 3.3, 8.0] {
        let image = moved(&original, 12.0, -5.0, angle, centre, 1.0);
        let found = locate(&image, &template, Point::new(place.x, place.y), &params).unwrap();
        let true_centre = Point2::new(f64::from(centre.x) + 12.0, f64::from(centre.y) - 5.0);
        assert!(
            (found.angle_deg - angle).abs() < 0.6,
            "turned {angle}°: found {found:?}"
        );
        assert!(
            (found.center - true_centre).norm() < 1.0,
            "turned {angle}°: centre {found:?} vs {true_centre:?}"
        );
        assert!(found.score > 0.8, "{found:?}");
    }
}

#[test]
fn the_pyramid_search_agrees_with_a_full_frame_match_and_a_missing_part_scores_low() {
    let image = workpiece(1600, 1200, 9);
    let place = Rect::new(900, 640, 180, 140);
    let template = cut(&image, place);
    let found = locate(
        &image,
        &template,
        Point::new(place.x - 35, place.y + 28),
        &LocateParams::default(),
    )
    .unwrap();
    let mut grey_image = Mat::default();
    let mut grey_template = Mat::default();
    imgproc::cvt_color(&image, &mut grey_image, imgproc::COLOR_BGR2GRAY, 0).unwrap();
    imgproc::cvt_color(&template, &mut grey_template, imgproc::COLOR_BGR2GRAY, 0).unwrap();
    let mut scores = Mat::default();
    imgproc::match_template(
        &grey_image,
        &grey_template,
        &mut scores,
        imgproc::TM_CCOEFF_NORMED,
        &opencv::core::no_array(),
    )
    .unwrap();
    let mut at = Point::default();
    opencv::core::min_max_loc(
        &scores,
        None,
        None,
        None,
        Some(&mut at),
        &opencv::core::no_array(),
    )
    .unwrap();
    assert!((found.top_left - Point2::new(f64::from(at.x), f64::from(at.y))).norm() < 1.0);

    // Another workpiece has no such part: the best it finds is a poor match.
    let other = workpiece(1600, 1200, 10);
    let missing = locate(
        &other,
        &template,
        Point::new(place.x, place.y),
        &LocateParams::default(),
    )
    .unwrap();
    assert!(found.score > 0.95, "{found:?}");
    assert!(missing.score < 0.7, "{missing:?}");
    // CCORR_NORMED is selectable and finds the part too.
    let ccorr = locate(
        &image,
        &template,
        Point::new(place.x, place.y),
        &LocateParams {
            method: MatchMethod::CcorrNormed,
            ..LocateParams::default()
        },
    )
    .unwrap();
    assert!((ccorr.top_left - found.top_left).norm() < 0.5);
}

#[test]
fn impossible_searches_are_refused_by_name() {
    let image = workpiece(400, 300, 11);
    let big = workpiece(500, 200, 12);
    assert!(matches!(
        locate(&image, &big, Point::new(0, 0), &LocateParams::default()),
        Err(VisionError::TemplateTooLarge { .. })
    ));
    let template = cut(&image, Rect::new(10, 10, 50, 50));
    assert!(matches!(
        locate(
            &image,
            &template,
            Point::new(900, 900),
            &LocateParams::default()
        ),
        Err(VisionError::SearchOutsideImage { .. })
    ));
    let wide = LocateParams {
        radius_px: 1_000_000,
        ..LocateParams::default()
    };
    assert!(matches!(
        locate(&image, &template, Point::new(10, 10), &wide),
        Err(VisionError::ParameterOutOfRange {
            name: "radius_px",
            ..
        })
    ));
    let spin = LocateParams {
        rotation: Some(RotationSearch {
            max_deg: 90.0,
            step_deg: 5.0,
        }),
        ..LocateParams::default()
    };
    assert!(locate(&image, &template, Point::new(10, 10), &spin).is_err());
    // A neighbourhood reaching over the border is cut to the image, not refused.
    let textured = cut(&image, Rect::new(30, 25, 120, 90));
    let corner = locate(
        &image,
        &textured,
        Point::new(-20, -30),
        &LocateParams::default(),
    )
    .unwrap();
    assert!(
        (corner.top_left - Point2::new(30.0, 25.0)).norm() < 0.2,
        "{corner:?}"
    );
}
