//! The local search, width refinement and the tracker.

use opencv::core::{CV_8UC3, Mat, Rect, Scalar, Vec3b};
use opencv::imgproc;
use opencv::prelude::*;

use crate::Cancel;
use crate::segment::*;

/// A grey image with a saturated patch whose hue runs from `hue_left` to `hue_right` across
/// its columns.
fn hue_ramp(patch: Rect, hue_left: f64, hue_right: f64) -> Mat {
    let mut hsv =
        Mat::new_rows_cols_with_default(120, 160, CV_8UC3, Scalar::new(0.0, 0.0, 128.0, 0.0))
            .unwrap();
    for column in 0..patch.width {
        let fraction = f64::from(column) / f64::from((patch.width - 1).max(1));
        let hue = (hue_left + fraction * (hue_right - hue_left)).round() as u8;
        for row in 0..patch.height {
            *hsv.at_2d_mut::<Vec3b>(patch.y + row, patch.x + column)
                .unwrap() = Vec3b::from([hue, 200, 200]);
        }
    }
    let mut bgr = Mat::default();
    imgproc::cvt_color(&hsv, &mut bgr, imgproc::COLOR_HSV2BGR, 0).unwrap();
    bgr
}

fn full(image: &Mat) -> Rect {
    Rect::new(0, 0, image.cols(), image.rows())
}

#[test]
fn the_local_search_walks_onto_the_object_and_reports_an_empty_start() {
    let patch = Rect::new(40, 30, 60, 50);
    let image = hue_ramp(patch, 58.0, 62.0);
    let statistics = HueStatistics::from_image(
        &image,
        full(&image),
        ChromaThresholds::default(),
        20,
        &Cancel::never(),
    )
    .unwrap();
    let limits = DescentLimits {
        widths: 20..=20,
        min_area_px: 50,
        max_iterations: 100,
    };
    // [61, 81] holds only the patch's highest hues: a ragged part of it.
    let optimum = descend(&statistics, 61, 20, &limits).unwrap();
    assert!(optimum.iterations > 0, "{optimum:?}");
    assert_eq!(optimum.width, 20);
    let curve = statistics.curve(20).unwrap();
    let best = curve
        .points
        .iter()
        .filter_map(|point| point.uncertainty)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(optimum.uncertainty, best, "{optimum:?}");
    assert!(interval_contains(optimum.start, 20, 58) && interval_contains(optimum.start, 20, 62));
    // An interval on the far side of the hue circle holds nothing: the lock is lost.
    assert_eq!(descend(&statistics, 140, 20, &limits), None);
}

#[test]
fn width_refinement_segments_an_object_whose_hues_spread_wider_than_the_width() {
    let patch = Rect::new(30, 30, 100, 60);
    let image = hue_ramp(patch, 40.0, 58.0);
    let largest = |refine_width: bool| {
        let params = SegmentParams {
            width: 10,
            refine_width,
            ..SegmentParams::default()
        };
        segment(&image, full(&image), &params)
            .unwrap()
            .candidates
            .iter()
            .map(|candidate| candidate.object.area_px)
            .max()
            .unwrap_or(0)
    };
    let area = patch.area() as f64;
    let fixed = f64::from(largest(false));
    let refined = f64::from(largest(true));
    assert!(fixed < 0.8 * area, "fixed width found {fixed} of {area}");
    assert!(
        refined > 0.95 * area,
        "refined width found {refined} of {area}"
    );
}
