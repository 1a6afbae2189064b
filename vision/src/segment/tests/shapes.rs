//! Hu-moment features on OpenCV's shape pictures (pic1..pic6): invariant to the rotations and
//! scales a camera sees, and different between different shapes.

use opencv::core::{BORDER_CONSTANT, Mat, Point2f, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::segment::*;

use crate::test_support::opencv_sample as picture;

/// Dark shapes on a light ground, by Otsu's threshold.
fn dark_shapes(grey: &Mat) -> Vec<SegmentedObject> {
    let mut mask = Mat::default();
    imgproc::threshold(
        grey,
        &mut mask,
        0.0,
        255.0,
        imgproc::THRESH_BINARY_INV | imgproc::THRESH_OTSU,
    )
    .unwrap();
    objects_in_mask(&mask, 1500).unwrap()
}

/// The picture on a larger white canvas, turned by `angle_deg` and scaled about its centre;
/// also the affine map from the original's coordinates.
fn turned(grey: &Mat, angle_deg: f64, scale: f64) -> (Mat, Mat) {
    const PAD: i32 = 250;
    let mut padded = Mat::default();
    opencv::core::copy_make_border(
        grey,
        &mut padded,
        PAD,
        PAD,
        PAD,
        PAD,
        BORDER_CONSTANT,
        Scalar::all(255.0),
    )
    .unwrap();
    let centre = Point2f::new(padded.cols() as f32 / 2.0, padded.rows() as f32 / 2.0);
    let mut map = imgproc::get_rotation_matrix_2d(centre, angle_deg, scale).unwrap();
    let mut out = Mat::default();
    imgproc::warp_affine(
        &padded,
        &mut out,
        &map,
        Size::new(padded.cols(), padded.rows()),
        imgproc::INTER_LINEAR,
        BORDER_CONSTANT,
        Scalar::all(255.0),
    )
    .unwrap();
    // From original coordinates: shift by the padding first.
    for row in 0..2 {
        let (a, b) = (
            *map.at_2d::<f64>(row, 0).unwrap(),
            *map.at_2d::<f64>(row, 1).unwrap(),
        );
        *map.at_2d_mut::<f64>(row, 2).unwrap() += a * f64::from(PAD) + b * f64::from(PAD);
    }
    (out, map)
}

fn apply(map: &Mat, x: f64, y: f64) -> (f64, f64) {
    let value = |row: i32, column: i32| *map.at_2d::<f64>(row, column).unwrap();
    (
        value(0, 0) * x + value(0, 1) * y + value(0, 2),
        value(1, 0) * x + value(1, 1) * y + value(1, 2),
    )
}

fn hu_distance(a: &SegmentedObject, b: &SegmentedObject) -> f64 {
    ((a.hu_moments[0] - b.hu_moments[0]).powi(2) + (a.hu_moments[1] - b.hu_moments[1]).powi(2))
        .sqrt()
}

#[test]
fn pic1_shapes_keep_their_hu_moments_when_turned_and_scaled() {
    let grey = picture("pic1.png", opencv::imgcodecs::IMREAD_GRAYSCALE);
    let originals = dark_shapes(&grey);
    // Verified by eye: the dotted panel, the tilted box, the head, the upright bar, the
    // triangle (the question mark is smaller than the area limit).
    assert_eq!(
        originals.len(),
        5,
        "{:?}",
        originals.iter().map(|o| o.bbox).collect::<Vec<_>>()
    );
    for (angle, scale) in [
        (30.0, 1.0),
        (45.0, 0.6),
        (90.0, 1.0),
        (-20.0, 1.4),
        (160.0, 0.8),
    ] {
        let (image, map) = turned(&grey, angle, scale);
        let moved = dark_shapes(&image);
        assert_eq!(moved.len(), originals.len(), "{angle}° x{scale}");
        for original in &originals {
            let (x, y) = apply(&map, original.centroid.x, original.centroid.y);
            let same = moved
                .iter()
                .min_by(|a, b| {
                    let distance = |o: &SegmentedObject| (o.centroid.x - x).hypot(o.centroid.y - y);
                    distance(a).total_cmp(&distance(b))
                })
                .unwrap();
            assert!(
                (same.hu_moments[0] - original.hu_moments[0]).abs() < 0.02,
                "{angle}° x{scale} {:?}: hu1 {} vs {}",
                original.bbox,
                same.hu_moments[0],
                original.hu_moments[0]
            );
            // Recognisable: the turned shape is nearest to itself among the originals.
            let nearest = originals
                .iter()
                .min_by(|a, b| hu_distance(a, same).total_cmp(&hu_distance(b, same)))
                .unwrap();
            assert_eq!(
                nearest.bbox, original.bbox,
                "{angle}° x{scale}: {:?} looks like {:?}",
                original.bbox, nearest.bbox
            );
        }
    }
}

#[test]
fn boxes_at_different_angles_and_sizes_in_pic5_and_pic1_agree_and_a_triangle_differs() {
    // pic5 by hue: the orange box is turned by about 25°, the yellow one upright; pic1's
    // tilted box is dark on white. All three have sides about 4:3.
    let colour = picture("pic5.png", opencv::imgcodecs::IMREAD_COLOR);
    let whole = Rect::new(0, 0, colour.cols(), colour.rows());
    let found = segment(&colour, whole, &SegmentParams::default()).unwrap();
    let at = |x: i32, y: i32| {
        found
            .candidates
            .iter()
            .find(|candidate| {
                candidate
                    .object
                    .bbox
                    .contains(opencv::core::Point::new(x, y))
            })
            .map(|candidate| candidate.object.clone())
            .unwrap_or_else(|| panic!("nothing segmented at ({x}, {y})"))
    };
    let orange = at(295, 80);
    let yellow = at(260, 170);
    let grey = picture("pic1.png", opencv::imgcodecs::IMREAD_GRAYSCALE);
    let shapes = dark_shapes(&grey);
    let tilted = shapes
        .iter()
        .find(|shape| shape.bbox.contains(opencv::core::Point::new(320, 110)))
        .unwrap();
    let triangle = shapes
        .iter()
        .find(|shape| shape.bbox.contains(opencv::core::Point::new(310, 230)))
        .unwrap();
    for (a, b) in [(&orange, &yellow), (&orange, tilted), (&yellow, tilted)] {
        assert!(
            hu_distance(a, b) < 0.35,
            "{:?} {:?} vs {:?} {:?}",
            a.bbox,
            &a.hu_moments[..2],
            b.bbox,
            &b.hu_moments[..2]
        );
    }
    // What tells a triangle from a box is the third moment: it vanishes for shapes symmetric
    // about their centre (a large log value, whatever its noise) and not for a triangle.
    for shape in [&orange, &yellow, tilted] {
        assert!(
            shape.hu_moments[2] > 5.0,
            "{:?}: {:?}",
            shape.bbox,
            shape.hu_moments
        );
    }
    assert!(triangle.hu_moments[2] < 3.0, "{:?}", triangle.hu_moments);
}
