use opencv::core::{CV_8U, Mat, Rect, Scalar};
use opencv::prelude::*;
use proptest::prelude::*;

use super::naive::{sweep_by_definition, sweep_opencv_loop};
use super::*;
use crate::{Cancel, VisionError};

/// A plane from literal hues; `None` marks an achromatic pixel.
fn plane(rows: usize, hues: &[Option<u8>]) -> HuePlane {
    let columns = hues.len() / rows;
    let hue: Vec<u8> = hues.iter().map(|value| value.unwrap_or(0)).collect();
    let chromatic: Vec<u8> = hues
        .iter()
        .map(|value| if value.is_some() { 255 } else { 0 })
        .collect();
    let to_mat = |bytes: &[u8]| {
        Mat::from_slice(bytes)
            .unwrap()
            .reshape(1, rows as i32)
            .unwrap()
            .try_clone()
            .unwrap()
    };
    HuePlane {
        hue: to_mat(&hue),
        chromatic: to_mat(&chromatic),
        roi: Rect::new(0, 0, columns as i32, rows as i32),
    }
}

fn fast_counts(plane: &HuePlane, max_width: u8, width: u8) -> Vec<(u32, u32)> {
    let statistics = HueStatistics::from_plane(plane, max_width).unwrap();
    statistics
        .curve(width)
        .unwrap()
        .points
        .iter()
        .map(|point| (point.segmented, point.interior))
        .collect()
}

#[test]
fn a_uniform_patch_has_interior_only_inside_the_roi_border() {
    let patch = plane(5, &[Some(100); 25]);
    let counts = fast_counts(&patch, 20, 20);
    for increment in 0..180u8 {
        let expected = if (80..=100).contains(&increment) {
            (25, 9)
        } else {
            (0, 0)
        };
        assert_eq!(
            counts[usize::from(increment)],
            expected,
            "increment {increment}"
        );
    }
    let curve = HueStatistics::from_plane(&patch, 20)
        .unwrap()
        .curve(20)
        .unwrap();
    let uncertainty = curve.points[90].uncertainty.unwrap();
    assert!((uncertainty - (25.0f64 / 9.0).log2()).abs() < 1e-12);
    assert_eq!(
        curve.points[101].uncertainty, None,
        "no pixels: no object, not I = 0"
    );
}

#[test]
fn the_interval_includes_both_ends_and_wraps_past_179() {
    // One pixel exactly at i + w, one just past it.
    let pair = plane(1, &[Some(120), Some(121)]);
    let counts = fast_counts(&pair, 20, 20);
    assert_eq!(counts[100].0, 1, "hue 120 is in [100, 120]");
    assert_eq!(counts[101].0, 2);
    // 175 and 5 are both inside [170, 190 mod 180 = 10].
    let wrapped = plane(
        3,
        &[
            Some(175),
            Some(5),
            Some(178),
            Some(2),
            Some(179),
            Some(0),
            Some(176),
            Some(4),
            Some(177),
        ],
    );
    let counts = fast_counts(&wrapped, 20, 20);
    assert_eq!(
        counts[175],
        (9, 1),
        "the centre pixel is interior across the wrap"
    );
    assert_eq!(counts[176], (8, 0), "175 falls out of [176, 16]");
    assert_eq!(counts, sweep_by_definition(&wrapped, 20).unwrap());
}

#[test]
fn achromatic_neighbours_and_degenerate_images_give_no_object() {
    let mut hues = [Some(60u8); 9];
    hues[0] = None;
    let holed = plane(3, &hues);
    let counts = fast_counts(&holed, 20, 20);
    assert_eq!(
        counts[50],
        (8, 0),
        "an achromatic neighbour stops the centre from being interior"
    );
    for degenerate in [plane(1, &[Some(30)]), plane(4, &[None; 16])] {
        let statistics = HueStatistics::from_plane(&degenerate, 20).unwrap();
        let curve = statistics.curve(20).unwrap();
        assert!(curve.points.iter().all(|point| point.uncertainty.is_none()));
        assert!(find_minima(&curve, &MinimaParams::default()).is_empty());
    }
}

#[test]
fn widths_outside_1_to_179_are_refused() {
    let patch = plane(2, &[Some(1); 4]);
    assert!(HueStatistics::from_plane(&patch, 0).is_err());
    assert!(HueStatistics::from_plane(&patch, 180).is_err());
    let statistics = HueStatistics::from_plane(&patch, 30).unwrap();
    assert!(
        statistics.curve(31).is_err(),
        "wider than the statistics were built for"
    );
    assert!(statistics.curve(30).is_ok());
}

/// Hues clustered around a few centres (so that interiors happen), some achromatic.
fn clustered_plane() -> impl Strategy<Value = (usize, Vec<Option<u8>>)> {
    (
        1usize..10,
        // Past 16 columns, so that the sweep's blocks of pixels and their remainder both run.
        1usize..40,
        proptest::collection::vec(0u8..180, 1..4),
    )
        .prop_flat_map(|(rows, columns, centres)| {
            let pixel =
                (0..centres.len(), -8i32..=8, 0u8..10).prop_map(move |(which, offset, chroma)| {
                    (chroma > 0).then(|| (i32::from(centres[which]) + offset).rem_euclid(180) as u8)
                });
            (Just(rows), proptest::collection::vec(pixel, rows * columns))
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn the_fast_sweep_equals_the_definition((rows, hues) in clustered_plane(), width in 1u8..=179, extra in 0u8..40) {
        let plane = plane(rows, &hues);
        let max_width = width.saturating_add(extra).min(MAX_WIDTH);
        prop_assert_eq!(fast_counts(&plane, max_width, width), sweep_by_definition(&plane, width).unwrap());
    }

    #[test]
    fn uniformly_random_hues_agree_too((rows, columns) in (1usize..8, 1usize..8), seed in any::<u64>(), width in 1u8..=179) {
        let mut state = seed | 1;
        let hues: Vec<Option<u8>> = (0..rows * columns)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state % 7 != 0).then_some((state % 180) as u8)
            })
            .collect();
        let plane = plane(rows, &hues);
        prop_assert_eq!(fast_counts(&plane, width, width), sweep_by_definition(&plane, width).unwrap());
    }
}

/// A BGR image of a few colours with noise (so that interiors happen), random thresholds and
/// a random ROI inside it.
fn clustered_image() -> impl Strategy<Value = (Mat, Rect, ChromaThresholds)> {
    (
        1i32..12,
        1i32..40,
        proptest::collection::vec(any::<[u8; 3]>(), 1..4),
        any::<u64>(),
        (0u8..120, 0u8..60),
    )
        .prop_flat_map(|(rows, columns, palette, seed, (s_min, v_min))| {
            let roi = (0..columns, 0..rows).prop_flat_map(move |(x, y)| {
                (1..=columns - x, 1..=rows - y)
                    .prop_map(move |(width, height)| Rect::new(x, y, width, height))
            });
            let mut state = seed | 1;
            let mut next = move || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state
            };
            let bytes: Vec<u8> = (0..rows * columns)
                .flat_map(|_| {
                    let colour = palette[(next() % palette.len() as u64) as usize];
                    let noise = next();
                    (0..3).map(move |channel| {
                        let offset = ((noise >> (8 * channel)) % 9) as i32 - 4;
                        (i32::from(colour[channel]) + offset).clamp(0, 255) as u8
                    })
                })
                .collect();
            let image = Mat::from_slice(&bytes)
                .unwrap()
                .reshape(3, rows)
                .unwrap()
                .try_clone()
                .unwrap();
            (Just(image), roi, Just(ChromaThresholds { s_min, v_min }))
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// `from_image` converts in bands and tells chromatic pixels itself, on a second code path
    /// (with AVX2 where the CPU has it), and may cut the ROI's rows among threads (down to
    /// bands of one row): it must count what the definition counts.
    #[test]
    fn statistics_straight_from_an_image_equal_the_definition((image, roi, thresholds) in clustered_image(), width in 1u8..=89, extra in 0u8..40, bands in 1usize..6) {
        let max_width = width.saturating_add(extra).min(89);
        let statistics = HueStatistics::from_image_in_bands(&image, roi, thresholds, max_width, bands, &Cancel::never()).unwrap();
        let counts: Vec<(u32, u32)> = statistics
            .curve(width)
            .unwrap()
            .points
            .iter()
            .map(|point| (point.segmented, point.interior))
            .collect();
        let plane = hue_plane(&image, roi, thresholds).unwrap();
        prop_assert_eq!(counts, sweep_by_definition(&plane, width).unwrap());
    }
}

#[test]
fn the_opencv_loop_and_the_fast_sweep_agree_on_a_photo() {
    // OpenCV's fruits photo: nearly every pixel chromatic, hues of every kind.
    let frame = crate::test_support::opencv_sample("fruits.jpg", opencv::imgcodecs::IMREAD_COLOR);
    let plane = hue_plane(
        &frame,
        Rect::new(0, 0, frame.cols(), frame.rows()),
        ChromaThresholds::default(),
    )
    .unwrap();
    let opencv = sweep_opencv_loop(&plane, 20).unwrap();
    assert_eq!(fast_counts(&plane, 20, 20), opencv);
    let from_image = HueStatistics::from_image(
        &frame,
        plane.roi,
        ChromaThresholds::default(),
        40,
        &Cancel::never(),
    )
    .unwrap();
    let counts: Vec<(u32, u32)> = from_image
        .curve(20)
        .unwrap()
        .points
        .iter()
        .map(|point| (point.segmented, point.interior))
        .collect();
    assert_eq!(counts, opencv, "straight from the image");
    assert_eq!(fast_counts(&plane, 120, 20), opencv, "the general path too");
    assert!(
        opencv
            .iter()
            .any(|(segmented, interior)| *segmented > 1000 && *interior > 900)
    );
}

#[test]
fn hue_plane_refuses_rois_outside_the_image_and_non_bgr_images() {
    let image =
        Mat::new_rows_cols_with_default(10, 20, opencv::core::CV_8UC3, Scalar::all(0.0)).unwrap();
    for roi in [
        Rect::new(0, 0, 0, 5),
        Rect::new(15, 0, 6, 5),
        Rect::new(-1, 0, 3, 3),
        Rect::new(0, 8, 4, 3),
    ] {
        let error = hue_plane(&image, roi, ChromaThresholds::default()).unwrap_err();
        assert!(
            error.to_string().contains("20x10"),
            "names the image size: {error}"
        );
    }
    let grey = Mat::new_rows_cols_with_default(10, 20, CV_8U, Scalar::all(0.0)).unwrap();
    assert!(matches!(
        hue_plane(&grey, Rect::new(0, 0, 5, 5), ChromaThresholds::default()),
        Err(VisionError::UnsupportedImage { .. })
    ));
}

#[test]
fn minima_are_found_separated_and_ordered() {
    // Two clean blobs of different hue in one plane.
    let mut hues = vec![None; 12 * 24];
    for row in 1..11 {
        for column in 1..11 {
            hues[row * 24 + column] = Some(30);
        }
        for column in 13..23 {
            hues[row * 24 + column] = Some(120);
        }
    }
    let two = plane(12, &hues);
    let curve = HueStatistics::from_plane(&two, 20)
        .unwrap()
        .curve(20)
        .unwrap();
    let minima = find_minima(
        &curve,
        &MinimaParams {
            min_area_px: 50,
            ..MinimaParams::default()
        },
    );
    assert_eq!(minima.len(), 2, "{minima:?}");
    for minimum in &minima {
        assert!(
            interval_contains(minimum.increment, 20, 30)
                ^ interval_contains(minimum.increment, 20, 120),
            "{minimum:?}"
        );
    }
    assert_eq!(hue_distance(175, 5), 10);
}

#[test]
fn detect_blob_shapes_come_out_as_separate_objects_with_their_boxes() {
    let image =
        crate::test_support::opencv_sample("detect_blob.png", opencv::imgcodecs::IMREAD_COLOR);
    let roi = Rect::new(0, 0, image.cols(), image.rows());
    let segmentation = segment(&image, roi, &SegmentParams::default()).unwrap();
    let boxes: Vec<Rect> = segmentation
        .candidates
        .iter()
        .map(|candidate| candidate.object.bbox)
        .collect();
    // Read off the picture: the dark blue ellipse at left, about x 83..141, y 265..462.
    let ellipse = boxes
        .iter()
        .find(|bbox| {
            (bbox.x - 83).abs() <= 4
                && (bbox.y - 265).abs() <= 4
                && (bbox.width - 58).abs() <= 6
                && (bbox.height - 197).abs() <= 6
        })
        .unwrap_or_else(|| panic!("no ellipse among {boxes:?}"));
    // The long green ellipse in the middle (x 166..375, y 272..302) and the green bar below it
    // (x 238..443, y 381..420) are objects of their own, not merged with neighbours.
    for (x, y, width, height) in [(166, 272, 209, 30), (238, 381, 205, 39)] {
        assert!(
            boxes.iter().any(|bbox| (bbox.x - x).abs() <= 4
                && (bbox.y - y).abs() <= 4
                && (bbox.width - width).abs() <= 6
                && (bbox.height - height).abs() <= 6),
            "no box near ({x}, {y}, {width}, {height}) among {boxes:?}"
        );
    }
    let green = segmentation
        .candidates
        .iter()
        .filter(|candidate| interval_contains(candidate.object.start, candidate.object.width, 60))
        .count();
    assert!(
        green >= 10,
        "the green shapes are separate objects: {green}"
    );
    assert!(!interval_contains(
        segmentation
            .candidates
            .iter()
            .find(|c| c.object.bbox == *ellipse)
            .unwrap()
            .object
            .start,
        20,
        60
    ));
}

mod components;
mod shapes;
mod tracking;

#[test]
fn a_cancelled_segmentation_stops_with_cancelled_and_an_uncancelled_one_is_unchanged() {
    let image =
        crate::test_support::opencv_sample("detect_blob.png", opencv::imgcodecs::IMREAD_COLOR);
    let roi = Rect::new(0, 0, image.cols(), image.rows());
    let cancel = Cancel::new();
    let kept = segment_with_cancel(&image, roi, &SegmentParams::default(), &cancel).unwrap();
    let plain = segment(&image, roi, &SegmentParams::default()).unwrap();
    assert_eq!(kept.candidates.len(), plain.candidates.len());
    cancel.cancel();
    let stopped = segment_with_cancel(&image, roi, &SegmentParams::default(), &cancel);
    assert!(
        matches!(stopped, Err(VisionError::Cancelled)),
        "{stopped:?}"
    );
}
