use opencv::core::{Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;

use super::*;

fn camera(illumination: Illumination) -> SyntheticStereoCamera {
    SyntheticStereoCamera::new(StereoRig::default(), illumination, crate::FRIDGE_VIEW, 42).unwrap()
}

const NEUTRAL_OFFICE: Illumination = Illumination {
    illuminance_lux: 570.0,
    color_temperature_k: 6500.0,
};

fn mean_hsv(image: &Mat, rect: Rect) -> [f64; 3] {
    let mut hsv = Mat::default();
    imgproc::cvt_color(
        &Mat::roi(image, rect).unwrap(),
        &mut hsv,
        imgproc::COLOR_BGR2HSV,
        0,
    )
    .unwrap();
    let mean = opencv::core::mean(&hsv, &opencv::core::no_array()).unwrap();
    [mean[0], mean[1], mean[2]]
}

/// Distance between two OpenCV hues on the 180-step circle.
fn hue_distance(a: f64, b: f64) -> f64 {
    let difference = (a - b).rem_euclid(180.0);
    difference.min(180.0 - difference)
}

fn patch_around(point: Point2<f64>, half: i32) -> Rect {
    Rect::new(
        point.x.round() as i32 - half,
        point.y.round() as i32 - half,
        2 * half + 1,
        2 * half + 1,
    )
}

#[test]
fn every_object_is_in_view_with_consistent_ground_truth() {
    let camera = camera(NEUTRAL_OFFICE);
    let truth = camera.ground_truth().unwrap();
    assert_eq!(
        truth
            .iter()
            .filter(|object| object.class == ObjectClass::Bottle)
            .count(),
        2
    );
    assert_eq!(
        truth
            .iter()
            .filter(|object| object.class == ObjectClass::Handle)
            .count(),
        1
    );
    for object in &truth {
        let bbox = object
            .left_bbox
            .unwrap_or_else(|| panic!("{} out of view", object.name));
        assert!(
            bbox.x > 0 && bbox.y > 0 && bbox.x + bbox.width < 1024 && bbox.y + bbox.height < 768,
            "{} {bbox:?}",
            object.name
        );
        // About a metre away, as in FRIEND.
        assert!(
            (0.7..1.4).contains(&object.position_m.norm()),
            "{} at {}",
            object.name,
            object.position_m
        );
        for point in &object.points {
            let (left, right) = (point.left_px.unwrap(), point.right_px.unwrap());
            assert!((left.y - right.y).abs() < 1e-9, "rectified rows");
            let expected_disparity = 800.0 * 0.12 / point.position_m.z;
            assert!((left.x - right.x - expected_disparity).abs() < 1e-9);
        }
        if object.class == ObjectClass::Bottle {
            let top = &object.points[0];
            let bottom = &object.points[1];
            assert_eq!((top.name, bottom.name), ("top_neck", "bottom"));
            assert!((top.position_m - bottom.position_m).norm() - object.height_m < 1e-9);
            assert!(
                top.left_px.unwrap().y < bottom.left_px.unwrap().y,
                "the top is higher in the image"
            );
        }
    }
    let hues: Vec<u8> = truth.iter().map(|object| object.hue).collect();
    assert!(
        hues.windows(2)
            .all(|pair| hue_distance(f64::from(pair[0]), f64::from(pair[1])) > 20.0),
        "distinct colours {hues:?}"
    );
}

#[test]
fn objects_show_their_colour_where_ground_truth_puts_them() {
    let mut camera = camera(NEUTRAL_OFFICE);
    let frame = camera.render(1).unwrap();
    assert_eq!(
        (frame.left.cols(), frame.left.rows(), frame.left.typ()),
        (1024, 768, opencv::core::CV_8UC3)
    );
    for object in camera.ground_truth().unwrap() {
        let bbox = object.left_bbox.unwrap();
        let centre = Point2::new(
            f64::from(bbox.x) + f64::from(bbox.width) / 2.0,
            f64::from(bbox.y) + f64::from(bbox.height) * 0.6,
        );
        let [hue, saturation, _] = mean_hsv(&frame.left, patch_around(centre, 3));
        assert!(
            hue_distance(hue, f64::from(object.hue)) < 4.0,
            "{}: hue {hue} vs {}",
            object.name,
            object.hue
        );
        assert!(
            saturation > 100.0,
            "{} is chromatic: {saturation}",
            object.name
        );
        // The same object appears in the right eye, shifted by its disparity.
        let point = &object.points[0];
        let right_px = point.right_px.unwrap();
        let below_top = Point2::new(right_px.x, right_px.y + 4.0);
        let [right_hue, ..] = mean_hsv(&frame.right, patch_around(below_top, 1));
        assert!(
            hue_distance(right_hue, f64::from(object.hue)) < 6.0,
            "{} right eye hue {right_hue}",
            object.name
        );
    }
}

#[test]
fn dim_light_is_dark_and_noisy_and_frames_are_seeded() {
    let mut office = camera(NEUTRAL_OFFICE);
    let mut candle = camera(Illumination {
        illuminance_lux: 15.0,
        color_temperature_k: 6500.0,
    });
    let bright = office.render(5).unwrap().left;
    let dark = candle.render(5).unwrap().left;
    let mean = |image: &Mat| opencv::core::mean(image, &opencv::core::no_array()).unwrap()[1];
    assert!(
        mean(&dark) < 0.35 * mean(&bright),
        "{} vs {}",
        mean(&dark),
        mean(&bright)
    );

    let again = candle.render(5).unwrap().left;
    assert_eq!(
        dark.data_bytes().unwrap(),
        again.data_bytes().unwrap(),
        "same index, same pixels"
    );
    assert_eq!(
        candle.render_left(5).unwrap().data_bytes().unwrap(),
        dark.data_bytes().unwrap(),
        "the left eye alone is the pair's left eye"
    );
    let next = candle.render(6).unwrap().left;
    assert_ne!(
        dark.data_bytes().unwrap(),
        next.data_bytes().unwrap(),
        "noise differs between frames"
    );
}

#[test]
fn warm_light_shifts_white_towards_orange() {
    let mut bulb = camera(Illumination {
        illuminance_lux: 570.0,
        color_temperature_k: 2800.0,
    });
    let frame = bulb.render(1).unwrap().left;
    // The back wall above the bottles is white.
    let wall = mean_hsv(&frame, Rect::new(500, 150, 20, 10));
    // Auto white balance leaves a slight warmth: orange-ish, but far from saturated.
    assert!((5.0..35.0).contains(&wall[0]), "orange hue: {wall:?}");
    assert!(
        wall[1] > 8.0 && wall[1] < 50.0,
        "a warm cast, not a colour: {wall:?}"
    );
    let mut daylight = camera(NEUTRAL_OFFICE);
    let neutral = mean_hsv(
        &daylight.render(1).unwrap().left,
        Rect::new(500, 150, 20, 10),
    );
    assert!(
        neutral[1] < wall[1],
        "daylight white is more neutral: {neutral:?} vs {wall:?}"
    );
}

#[test]
fn panning_moves_the_view_and_limits_are_enforced() {
    let mut camera = camera(NEUTRAL_OFFICE);
    let before = camera.ground_truth().unwrap()[0].points[0].left_px.unwrap();
    camera
        .set_pan_tilt(PanTilt {
            pan_deg: 10.0,
            tilt_deg: 15.0,
        })
        .unwrap();
    let after = camera.ground_truth().unwrap()[0].points[0].left_px.unwrap();
    assert!(
        after.x < before.x - 100.0,
        "turning right moves objects left: {before} -> {after}"
    );
    let frame = camera.render(1).unwrap();
    assert_eq!(frame.left.cols(), 1024);

    let refused = camera.set_pan_tilt(PanTilt {
        pan_deg: 90.0,
        tilt_deg: 0.0,
    });
    assert!(matches!(
        refused,
        Err(VisionError::ParameterOutOfRange {
            name: "pan_deg",
            ..
        })
    ));
    assert!(
        camera
            .set_pan_tilt(PanTilt {
                pan_deg: f64::NAN,
                tilt_deg: 0.0
            })
            .is_err()
    );
    assert_eq!(
        camera.pan_tilt().pan_deg,
        10.0,
        "a refused move changes nothing"
    );
    assert!(
        camera
            .set_illumination(Illumination {
                illuminance_lux: 0.0,
                color_temperature_k: 5000.0
            })
            .is_err()
    );
}

#[test]
fn edges_are_anti_aliased() {
    // The noiseless reflectance the sensor exposes: a mixed pixel there is partial coverage,
    // never noise. Along the red bottle's left edge, rows where the silhouette crosses a pixel
    // take a blend of the bottle and the wall in quarters (2x2 supersampling); the bare wall
    // beside it is uniform.
    let mut camera = camera(NEUTRAL_OFFICE);
    camera.refresh_cache().unwrap();
    let reflectance = &camera.cache.as_ref().unwrap().left;
    let truth = camera.ground_truth().unwrap();
    let bbox = truth[0].left_bbox.unwrap();
    let red = |row: i32, column: i32| {
        f64::from(
            reflectance
                .at_2d::<opencv::core::Vec3f>(row, column)
                .unwrap()[2],
        )
    };
    let mut blends = Vec::new();
    for row in (bbox.y + bbox.height / 2)..(bbox.y + bbox.height * 9 / 10) {
        let (wall, bottle) = (red(row, bbox.x - 4), red(row, bbox.x + 4));
        let (low, high) = (wall.min(bottle), wall.max(bottle));
        let margin = (high - low) * 0.1;
        blends.extend(
            ((bbox.x - 2)..=(bbox.x + 2))
                .map(|column| red(row, column))
                .filter(|value| (low + margin..high - margin).contains(value))
                .map(|value| (row, (value - low) / (high - low))),
        );
    }
    // The edge is nearly vertical, so its subpixel place changes slowly down the rows: about
    // a quarter of the 88 rows here fall where it covers part of a pixel.
    assert!(
        blends.len() >= 10,
        "only {} mixed pixels at the bottle's left edge",
        blends.len()
    );
    for (row, blend) in &blends {
        let quarters = blend * 4.0;
        assert!(
            (quarters - quarters.round()).abs() < 0.08,
            "row {row}: a blend of {blend:.3} is no whole number of 2x2 samples"
        );
    }
    let wall = red(bbox.y + bbox.height / 2, bbox.x - 40);
    for row in (bbox.y + bbox.height / 2)..(bbox.y + bbox.height / 2 + 20) {
        for column in (bbox.x - 60)..(bbox.x - 40) {
            assert!(
                (red(row, column) - wall).abs() < 1e-3,
                "wall at ({column}, {row})"
            );
        }
    }
}

/// The varied layouts vary the tray as real ones do (the handle's radius over 5–12 mm, both
/// mountings, gaps up to 2 cm, bright faces on dark trays) and move nothing else of the
/// seeded layout they start from.
#[test]
fn varied_layouts_vary_the_tray_and_keep_the_rest() {
    let layouts: Vec<Layout> = VARIED_EVALUATION_LAYOUTS.map(Layout::varied).collect();
    let radii: Vec<f64> = layouts
        .iter()
        .map(|layout| layout.tray.handle_radius)
        .collect();
    let (thinnest, thickest) = radii
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(low, high), r| {
            (low.min(*r), high.max(*r))
        });
    assert!(thinnest < 0.006 && thickest > 0.011, "radii {radii:?}");
    let in_front: Vec<f64> = layouts
        .iter()
        .filter_map(|layout| match layout.tray.mount {
            Mount::Front { gap, .. } => Some(gap),
            Mount::Above { .. } => None,
        })
        .collect();
    assert!(in_front.len() >= 10 && in_front.len() <= 25, "{in_front:?}");
    assert!(in_front.iter().any(|gap| *gap < 0.003) && in_front.iter().any(|gap| *gap > 0.015));
    assert!(layouts.iter().any(|layout| {
        layout.tray.face_colour.green > 0.7 && layout.tray.body_colour.green < 0.2
    }));
    let bottles: Vec<&Standing> = layouts
        .iter()
        .flat_map(|layout| &layout.standing)
        .filter(|standing| standing.rim_radius.is_none())
        .collect();
    assert!(bottles.iter().any(|bottle| bottle.neck_radius < 0.009));
    assert!(bottles.iter().any(|bottle| bottle.shoulder > 0.68));
    let seeded_colours: Vec<Reflectance> = VARIED_EVALUATION_LAYOUTS
        .flat_map(|seed| Layout::seeded(seed).standing)
        .map(|standing| standing.colour)
        .collect();
    let tinted = bottles
        .iter()
        .filter(|bottle| !seeded_colours.contains(&bottle.colour))
        .count();
    assert!(
        (bottles.len() / 4..=bottles.len() * 3 / 4).contains(&tinted),
        "{tinted} of {} bottles in tinted glass",
        bottles.len()
    );
    for layout in &layouts {
        let seed = layout.seed.unwrap();
        let seeded = Layout::seeded(seed);
        for (varied, standing) in layout.standing.iter().zip(&seeded.standing) {
            assert_eq!(
                (
                    varied.x,
                    varied.z,
                    varied.height,
                    varied.radius,
                    varied.rim_radius
                ),
                (
                    standing.x,
                    standing.z,
                    standing.height,
                    standing.radius,
                    standing.rim_radius
                ),
                "layout {seed}: {}",
                standing.name
            );
        }
        assert_eq!(
            (
                layout.tray.front_x,
                layout.tray.front_z,
                layout.tray.yaw_deg
            ),
            (
                seeded.tray.front_x,
                seeded.tray.front_z,
                seeded.tray.yaw_deg
            )
        );
        assert_eq!(layout.shading, Shading::ByNormal);
        if let Mount::Front { height, .. } = layout.tray.mount {
            let radius = layout.tray.handle_radius;
            assert!(height - radius > 0.0 && height + radius < layout.tray.height);
        }
    }
}

/// Lit by the normal, a bar is brighter on top than below and its side's shade changes
/// across it; uniformly shaded, it is one colour from top to bottom.
#[test]
fn lit_objects_are_shaded_by_their_normal() {
    let across_the_bar = |shading: Shading| {
        let mut layout = Layout::fixed();
        layout.shading = shading;
        let mut camera = SyntheticStereoCamera::with_layout(
            StereoRig::default(),
            NEUTRAL_OFFICE,
            crate::FRIDGE_VIEW,
            42,
            &layout,
        )
        .unwrap();
        camera.refresh_cache().unwrap();
        let truth = camera.ground_truth().unwrap();
        let handle = truth
            .iter()
            .find(|object| object.class == ObjectClass::Handle)
            .unwrap();
        let bbox = handle.left_bbox.unwrap();
        let reflectance = &camera.cache.as_ref().unwrap().left;
        let column = bbox.x + bbox.width / 2;
        ((bbox.y + 3)..(bbox.y + bbox.height - 3))
            .map(|row| {
                let pixel = reflectance
                    .at_2d::<opencv::core::Vec3f>(row, column)
                    .unwrap();
                f64::from(pixel[0] + pixel[1] + pixel[2])
            })
            .collect::<Vec<f64>>()
    };
    let uniform = across_the_bar(Shading::Uniform);
    let spread = |values: &[f64]| {
        let high = values.iter().copied().fold(0.0, f64::max);
        let low = values.iter().copied().fold(f64::INFINITY, f64::min);
        (high - low) / high
    };
    assert!(spread(&uniform) < 1e-3, "{uniform:?}");
    let lit = across_the_bar(Shading::ByNormal);
    assert!(
        lit.first().unwrap() > &(lit.last().unwrap() * 1.2),
        "the top is lit, the bottom is not: {lit:?}"
    );
    assert!(spread(&lit) > 0.2, "{lit:?}");
}
