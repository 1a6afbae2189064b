//! Peaks of a correlation score map, for `locate`: the best position anywhere, the best near a
//! guess (the finer pyramid levels), and the peak's offset to subpixel.

use opencv::core::{CV_8U, Mat, Point, Rect, no_array};
use opencv::imgproc;
use opencv::prelude::*;

use super::correlate::direct_scores;
use super::locate::MatchMethod;
use crate::VisionError;
use crate::subpixel::parabola_vertex;

/// How far (pixels of that level) a finer level looks around the coarser peak.
const REFINE_PX: i32 = 2;

/// The best position of `template` anywhere in `image`, with all the scores.
pub(crate) fn peak(
    image: &(impl MatTraitConst + opencv::core::ToInputArray),
    template: &Mat,
    method: MatchMethod,
) -> Result<(Point, f32, Mat), VisionError> {
    let mut scores = Mat::default();
    imgproc::match_template(image, template, &mut scores, method.opencv(), &no_array())?;
    let (at, best) = best_score(&scores)?;
    Ok((at, best, scores))
}

/// Where a score map is highest, and its score there.
fn best_score(scores: &Mat) -> Result<(Point, f32), VisionError> {
    let (mut best, mut at) = (0.0, Point::default());
    opencv::core::min_max_loc(
        scores,
        None,
        Some(&mut best),
        None,
        Some(&mut at),
        &no_array(),
    )?;
    Ok((at, best as f32))
}

/// The best position within ±REFINE_PX of `guess` (clamped to the image).
pub(super) struct Refined {
    /// The template's top-left in `image`.
    pub at: Point,
    pub score: f32,
    /// The scores searched, and where their first one is in `image`.
    pub scores: Mat,
    pub origin: Point,
}

pub(super) fn refine(
    image: &Mat,
    template: &Mat,
    guess: Point,
    method: MatchMethod,
) -> Result<Refined, VisionError> {
    let (max_x, max_y) = (
        image.cols() - template.cols(),
        image.rows() - template.rows(),
    );
    let left = (guess.x - REFINE_PX).clamp(0, max_x);
    let top = (guess.y - REFINE_PX).clamp(0, max_y);
    let right = (guess.x + REFINE_PX).clamp(0, max_x);
    let bottom = (guess.y + REFINE_PX).clamp(0, max_y);
    let scores = if image.typ() == CV_8U && template.typ() == CV_8U {
        direct_scores(
            image,
            template,
            Rect::new(left, top, right - left + 1, bottom - top + 1),
            method,
        )?
    } else {
        let area = Rect::new(
            left,
            top,
            right - left + template.cols(),
            bottom - top + template.rows(),
        );
        peak(&Mat::roi(image, area)?, template, method)?.2
    };
    let (at, score) = best_score(&scores)?;
    Ok(Refined {
        at: Point::new(left + at.x, top + at.y),
        score,
        scores,
        origin: Point::new(left, top),
    })
}

/// The offset of the true peak from `at` by parabolas through its neighbours (0 where a
/// neighbour is missing).
pub(super) fn subpixel(scores: &Mat, at: Point) -> (f64, f64) {
    let score = |x: i32, y: i32| -> Option<f64> {
        if x < 0 || y < 0 || x >= scores.cols() || y >= scores.rows() {
            return None;
        }
        scores
            .at_2d::<f32>(y, x)
            .ok()
            .map(|value| f64::from(*value))
            .filter(|value| value.is_finite())
    };
    let Some(centre) = score(at.x, at.y) else {
        return (0.0, 0.0);
    };
    let axis = |before: Option<f64>, after: Option<f64>| match (before, after) {
        (Some(before), Some(after)) => parabola_vertex(before, centre, after),
        _ => 0.0,
    };
    (
        axis(score(at.x - 1, at.y), score(at.x + 1, at.y)),
        axis(score(at.x, at.y - 1), score(at.x, at.y + 1)),
    )
}
