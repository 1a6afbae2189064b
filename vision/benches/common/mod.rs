//! What the benchmark files share: the synthetic camera they measure on, the median timer
//! behind their `summary:` lines, and a main that runs criterion and then the summary.

use std::time::{Duration, Instant};

/// Median wall time of `runs` calls.
#[allow(
    dead_code,
    reason = "a benchmark that times two things alternately needs no other"
)]
pub fn median(runs: usize, mut work: impl FnMut()) -> Duration {
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let started = Instant::now();
            work();
            started.elapsed()
        })
        .collect();
    times.sort();
    times[runs / 2]
}

/// Median wall times of `first` and `second`, called alternately `runs` times each, so that a
/// slow spell of a shared machine weighs on both alike and their ratio stays meaningful.
#[allow(
    dead_code,
    reason = "not every benchmark file compares two alternated costs"
)]
pub fn medians_alternated(
    runs: usize,
    mut first: impl FnMut(),
    mut second: impl FnMut(),
) -> (Duration, Duration) {
    let (mut firsts, mut seconds): (Vec<Duration>, Vec<Duration>) = (0..runs)
        .map(|_| {
            let started = Instant::now();
            first();
            let between = Instant::now();
            second();
            (between - started, between.elapsed())
        })
        .unzip();
    firsts.sort();
    seconds.sort();
    (firsts[runs / 2], seconds[runs / 2])
}

/// Runs the criterion groups, then — under `cargo bench` only, not the one-shot smoke run of
/// `cargo test --benches` — the file's summary of ratios.
pub fn run(benches: fn(), summary: fn()) {
    benches();
    criterion::Criterion::default()
        .configure_from_args()
        .final_summary();
    if std::env::args().any(|argument| argument == "--bench") {
        summary();
    }
}

/// The synthetic FRIEND camera under office light, head at rest, sensor noise seeded by `seed`.
#[allow(dead_code, reason = "not every benchmark file renders the scene")]
pub fn office_camera(seed: u64) -> rovis_sim::SyntheticStereoCamera {
    use rovis_sim::{Illumination, StereoRig, SyntheticStereoCamera};
    SyntheticStereoCamera::new(
        StereoRig::default(),
        Illumination::OFFICE,
        rovis_sim::FRIDGE_VIEW,
        seed,
    )
    .expect("camera")
}

/// The vision work of SegmentAndRecognize, what no service can avoid: the closed loop in `roi`,
/// each object's class and feature points. Answers how many objects and points it found.
#[allow(dead_code, reason = "not every benchmark file segments")]
pub fn segment_and_recognize_core(
    frame: &opencv::core::Mat,
    roi: opencv::core::Rect,
    classifier: &rovis_vision::segment::ShapeClassifier,
) -> usize {
    use rovis_vision::segment::{SegmentParams, ShapeFeatures, feature_points, segment};
    let segmentation = segment(frame, roi, &SegmentParams::default()).expect("segment");
    let mut points = 0;
    for candidate in &segmentation.candidates {
        let verdict = classifier.classify(&ShapeFeatures::of(&candidate.object));
        if let Some(class) = verdict.class {
            points += feature_points(&candidate.object, class)
                .expect("feature points")
                .len();
        }
    }
    segmentation.candidates.len() + points
}

/// The straightforward template location: matchTemplate (TM_CCOEFF_NORMED) of the template
/// at every position of `image`, and minMaxLoc's best position (both images grey).
#[allow(dead_code, reason = "not every benchmark file locates a template")]
pub fn match_template_peak(
    image: &opencv::core::Mat,
    template: &opencv::core::Mat,
) -> opencv::core::Point {
    use opencv::core::{Mat, Point, no_array};
    let mut scores = Mat::default();
    opencv::imgproc::match_template(
        image,
        template,
        &mut scores,
        opencv::imgproc::TM_CCOEFF_NORMED,
        &no_array(),
    )
    .expect("match");
    let mut at = Point::default();
    opencv::core::min_max_loc(&scores, None, None, None, Some(&mut at), &no_array()).expect("peak");
    at
}

/// A 14 MP frame (4608x3288, the workcell camera's size) full of random shapes: texture for
/// any position, the same every run.
#[allow(dead_code, reason = "not every benchmark file needs a 14 MP frame")]
pub fn textured_frame() -> opencv::core::Mat {
    use opencv::core::{CV_8UC3, Mat, Scalar};
    let mut frame =
        Mat::new_rows_cols_with_default(3288, 4608, CV_8UC3, Scalar::all(90.0)).expect("frame");
    rovis_sim::draw_random_shapes(&mut frame, 3800, 8..120, 21).expect("shapes");
    frame
}
