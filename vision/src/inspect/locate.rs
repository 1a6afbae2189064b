//! Finding a template near where it is expected: normalised correlation (OpenCV's
//! matchTemplate), coarse to fine over an image pyramid, inside a neighbourhood of the expected
//! place only.
//!
//! The cost follows the neighbourhood, not the frame: only the window the template can lie in
//! (expected place ± radius, plus the template) is cut out and reduced; the top level of its
//! pyramid is searched exhaustively, and each finer level only ±2 px around the coarser peak.
//! So a 14 MP frame costs what a few hundred pixels around the part cost. The peak is refined to
//! subpixel by a parabola through its neighbours, and an optional small rotation range is
//! searched with rotated copies of the template (its central part, which stays inside the
//! template at every angle of the range).

use nalgebra::Point2;
use opencv::core::{Mat, Point, Point2f, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use super::peak::{peak, refine, subpixel};
use super::task::{Template, pixel_count};
use crate::corners::grey;
use crate::subpixel::parabola_vertex;
use crate::{Cancel, VisionError};

/// How template and image are compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MatchMethod {
    /// Correlation of mean-free patches: invariant to gain and offset of the light.
    #[default]
    CcoeffNormed,
    /// Correlation of raw patches: invariant to gain only, but steadier on flat templates.
    CcorrNormed,
}

impl MatchMethod {
    pub(super) fn opencv(self) -> i32 {
        match self {
            MatchMethod::CcoeffNormed => imgproc::TM_CCOEFF_NORMED,
            MatchMethod::CcorrNormed => imgproc::TM_CCORR_NORMED,
        }
    }
}

/// A symmetric range of angles searched in steps: -max, -max + step, ..., max.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationSearch {
    pub max_deg: f64,
    pub step_deg: f64,
}

/// Largest rotation searched: beyond it the template's central part gets too small.
pub const MAX_ROTATION_DEG: f64 = 30.0;
/// Finest rotation step: finer ones only multiply the work.
pub const MIN_ROTATION_STEP_DEG: f64 = 0.1;
/// Largest neighbourhood radius, pixels.
pub const MAX_RADIUS_PX: u32 = 2000;
/// The pyramid stops when the template's shorter side would drop below this.
const MIN_TEMPLATE_SIDE_AT_TOP: i32 = 24;
const MAX_LEVELS: usize = 5;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocateParams {
    pub method: MatchMethod,
    /// How far the template's top-left corner may be from the expected one, pixels.
    pub radius_px: u32,
    pub rotation: Option<RotationSearch>,
}

impl Default for LocateParams {
    fn default() -> Self {
        Self {
            method: MatchMethod::default(),
            radius_px: super::steps::defaults::locate_radius_px(),
            rotation: None,
        }
    }
}

/// Where the template was found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Location {
    /// Where the (unrotated) template's top-left corner is, subpixel. With a rotation, the
    /// corner of the template turned back about its centre.
    pub top_left: Point2<f64>,
    /// The template's centre in the image.
    pub center: Point2<f64>,
    /// Counter-clockwise as seen on screen (OpenCV's sense), degrees.
    pub angle_deg: f64,
    /// Normalised correlation at the peak, 0..1 (negative correlation counts as 0).
    pub score: f64,
    /// Pyramid levels above the full resolution that were used.
    pub levels: usize,
}

impl LocateParams {
    fn checked(&self) -> Result<(), VisionError> {
        if self.radius_px > MAX_RADIUS_PX {
            return Err(VisionError::out_of_range(
                "radius_px",
                f64::from(self.radius_px),
                format!("0 to {MAX_RADIUS_PX} pixels"),
            ));
        }
        if let Some(rotation) = self.rotation {
            if !(rotation.max_deg >= 0.0 && rotation.max_deg <= MAX_ROTATION_DEG) {
                return Err(VisionError::out_of_range(
                    "rotation.max_deg",
                    rotation.max_deg,
                    format!("0 to {MAX_ROTATION_DEG} degrees"),
                ));
            }
            if !(rotation.step_deg >= MIN_ROTATION_STEP_DEG
                && rotation.step_deg <= MAX_ROTATION_DEG)
            {
                return Err(VisionError::out_of_range(
                    "rotation.step_deg",
                    rotation.step_deg,
                    format!("{MIN_ROTATION_STEP_DEG} to {MAX_ROTATION_DEG} degrees"),
                ));
            }
        }
        Ok(())
    }

    pub(super) fn angles(&self) -> Vec<f64> {
        match self.rotation {
            Some(rotation) if rotation.max_deg > 0.0 => {
                let steps = (rotation.max_deg / rotation.step_deg).floor() as i32;
                (-steps..=steps)
                    .map(|index| f64::from(index) * rotation.step_deg)
                    .collect()
            }
            _ => vec![0.0],
        }
    }
}

/// Finds `template` in `image` with its top-left corner within `params.radius_px` of
/// `expected_top_left`. Both images are compared in grey. Refused: an empty or larger
/// template, and a neighbourhood that lies wholly outside the image.
pub fn locate(
    image: &Mat,
    template: &Mat,
    expected_top_left: Point,
    params: &LocateParams,
) -> Result<Location, VisionError> {
    params.checked()?;
    check_fits(image, template)?;
    let prepared = Prepared::new(template, params, &Cancel::never())?;
    search(
        image,
        &prepared,
        expected_top_left,
        params,
        &Cancel::never(),
    )
}

/// [`locate`] for a stored template, whose prepared forms (turned and reduced) are kept with
/// it for the next search with the same range: turning and reducing a large template at 13
/// angles costs more than the search itself. `cancel` is checked between angles and levels.
pub fn locate_template(
    image: &Mat,
    template: &Template,
    expected_top_left: Point,
    params: &LocateParams,
    cancel: &Cancel,
) -> Result<Location, VisionError> {
    params.checked()?;
    check_fits(image, &template.image)?;
    let prepared = template
        .derived
        .prepared
        .get_or_make(Prepared::key(params), || {
            Prepared::new(&template.image, params, cancel)
        })?;
    search(image, &prepared, expected_top_left, params, cancel)
}

fn check_fits(image: &Mat, template: &Mat) -> Result<(), VisionError> {
    let (template_width, template_height) = (template.cols(), template.rows());
    if template.empty() || template_width > image.cols() || template_height > image.rows() {
        return Err(VisionError::TemplateTooLarge {
            template_width,
            template_height,
            image_width: image.cols(),
            image_height: image.rows(),
        });
    }
    Ok(())
}

/// A template made ready for a search range: the central part that stays inside it at every
/// angle searched, turned to each angle and reduced to each pyramid level, in grey.
#[derive(Debug)]
pub(crate) struct Prepared {
    width: i32,
    height: i32,
    core: Rect,
    angles: Vec<f64>,
    levels: usize,
    /// Per angle, the pyramid of the turned core (full resolution first).
    pyramids: Vec<Vec<Mat>>,
}

impl Prepared {
    pub(crate) fn new(
        template: &Mat,
        params: &LocateParams,
        cancel: &Cancel,
    ) -> Result<Self, VisionError> {
        let (width, height) = (template.cols(), template.rows());
        let angles = params.angles();
        let margin = rotation_margin(opencv::core::Size::new(width, height), params);
        let core = Rect::new(margin, margin, width - 2 * margin, height - 2 * margin);
        if core.width < 8 || core.height < 8 {
            return Err(VisionError::out_of_range(
                "rotation.max_deg",
                params.rotation.map_or(0.0, |rotation| rotation.max_deg),
                "a smaller range: the template's part that stays inside it when turned is under 8 px",
            ));
        }
        let levels = pyramid_levels(core.width.min(core.height), params.radius_px as i32);
        let template_grey = grey(template)?;
        let pyramids = angles
            .iter()
            .map(|angle| {
                cancel.check()?;
                pyramid(&turned_core(&template_grey, *angle, core)?, levels)
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            width,
            height,
            core,
            angles,
            levels,
            pyramids,
        })
    }
}

impl Prepared {
    /// Pixels of every turned and reduced copy.
    pub(crate) fn pixels(&self) -> u64 {
        self.pyramids.iter().flatten().map(pixel_count).sum()
    }
}

/// How far in from each side the part of a template lies that stays inside it at every angle
/// of the search range.
pub(super) fn rotation_margin(template: opencv::core::Size, params: &LocateParams) -> i32 {
    let max_angle = params
        .angles()
        .iter()
        .fold(0.0f64, |most, angle| most.max(angle.abs()));
    (f64::from(template.width.max(template.height)) / 2.0 * max_angle.to_radians().sin()).ceil()
        as i32
}

/// A search range's identity: what [`Prepared`] depends on besides the template.
pub(crate) type PreparedKey = (u32, Option<(u64, u64)>);

impl Prepared {
    pub(crate) fn key(params: &LocateParams) -> PreparedKey {
        (
            params.radius_px,
            params
                .rotation
                .map(|rotation| (rotation.max_deg.to_bits(), rotation.step_deg.to_bits())),
        )
    }
}

/// The search itself: the window around the expected place reduced like the template, the
/// top level searched everywhere, each finer level around the coarser peak.
fn search(
    image: &Mat,
    prepared: &Prepared,
    expected_top_left: Point,
    params: &LocateParams,
    cancel: &Cancel,
) -> Result<Location, VisionError> {
    let Prepared {
        width: template_width,
        height: template_height,
        core,
        ref angles,
        levels,
        pyramids: ref templates,
    } = *prepared;
    let radius = params.radius_px as i32;
    let wanted = Rect::new(
        expected_top_left.x - radius,
        expected_top_left.y - radius,
        template_width + 2 * radius,
        template_height + 2 * radius,
    );
    let window = wanted & Rect::new(0, 0, image.cols(), image.rows());
    if window.width < template_width || window.height < template_height {
        return Err(VisionError::SearchOutsideImage {
            x: wanted.x,
            y: wanted.y,
            width: wanted.width,
            height: wanted.height,
            image_width: image.cols(),
            image_height: image.rows(),
        });
    }
    let window_grey = grey(&Mat::roi(image, window)?.try_clone()?)?;
    let windows = pyramid(&window_grey, levels)?;

    // Top level: every position of the window, every angle.
    let mut best = (0usize, Point::default(), f32::MIN);
    for (index, pyramid) in templates.iter().enumerate() {
        cancel.check()?;
        let (at, score, _) = peak(&windows[levels], &pyramid[levels], params.method)?;
        if score > best.2 {
            best = (index, at, score);
        }
    }
    let (mut angle_index, mut at, _) = best;
    // Finer levels: ±REFINE_PX around twice the coarser peak, and the neighbouring angles, which
    // the finer detail may prefer (a nearly symmetric template tells its angle only there).
    for level in (0..levels).rev() {
        cancel.check()?;
        let guess = Point::new(at.x * 2, at.y * 2);
        let mut best_here: Option<(usize, Point, f32)> = None;
        let first = angle_index.saturating_sub(1);
        let last = (angle_index + 1).min(angles.len() - 1);
        for (index, pyramid) in templates.iter().enumerate().take(last + 1).skip(first) {
            let refined = refine(&windows[level], &pyramid[level], guess, params.method)?;
            if best_here.is_none_or(|(_, _, score)| refined.score > score) {
                best_here = Some((index, refined.at, refined.score));
            }
        }
        if let Some((index, refined_at, _)) = best_here {
            angle_index = index;
            at = refined_at;
        }
    }
    // Full resolution: the neighbouring angles too, for the angle's parabola.
    let at_angle = |index: usize| refine(&windows[0], &templates[index][0], at, params.method);
    let found = at_angle(angle_index)?;
    let mut angle = angles[angle_index];
    if angle_index > 0 && angle_index + 1 < angles.len() {
        let before = at_angle(angle_index - 1)?.score;
        let after = at_angle(angle_index + 1)?.score;
        let step = angles[1] - angles[0];
        angle +=
            step * parabola_vertex(f64::from(before), f64::from(found.score), f64::from(after));
    }
    let (dx, dy) = subpixel(
        &found.scores,
        Point::new(found.at.x - found.origin.x, found.at.y - found.origin.y),
    );
    // The core's top-left in the frame.
    let core_left = f64::from(window.x) + f64::from(found.at.x) + dx;
    let core_top = f64::from(window.y) + f64::from(found.at.y) + dy;
    let center = Point2::new(
        core_left + f64::from(core.width - 1) / 2.0,
        core_top + f64::from(core.height - 1) / 2.0,
    );
    let top_left = Point2::new(
        center.x - f64::from(template_width - 1) / 2.0,
        center.y - f64::from(template_height - 1) / 2.0,
    );
    Ok(Location {
        top_left,
        center,
        angle_deg: angle,
        score: f64::from(found.score).clamp(0.0, 1.0),
        levels,
    })
}

/// Levels above full resolution: as many as keep the template's shorter side at least
/// MIN_TEMPLATE_SIDE_AT_TOP and the radius at least one pixel.
pub(super) fn pyramid_levels(shorter_side: i32, radius: i32) -> usize {
    let mut levels = 0;
    while levels < MAX_LEVELS
        && shorter_side >> (levels + 1) >= MIN_TEMPLATE_SIDE_AT_TOP
        && radius >> (levels + 1) >= 1
    {
        levels += 1;
    }
    levels
}

fn pyramid(image: &Mat, levels: usize) -> Result<Vec<Mat>, VisionError> {
    let mut pyramid = vec![image.try_clone()?];
    for _ in 0..levels {
        let mut smaller = Mat::default();
        imgproc::pyr_down_def(pyramid.last().unwrap_or(image), &mut smaller)?;
        pyramid.push(smaller);
    }
    Ok(pyramid)
}

/// The template turned by `angle_deg` about its centre, cut to `core`.
fn turned_core(template: &Mat, angle_deg: f64, core: Rect) -> Result<Mat, VisionError> {
    if angle_deg == 0.0 {
        return Ok(Mat::roi(template, core)?.try_clone()?);
    }
    let centre = Point2f::new(
        (template.cols() - 1) as f32 / 2.0,
        (template.rows() - 1) as f32 / 2.0,
    );
    let rotation = imgproc::get_rotation_matrix_2d(centre, angle_deg, 1.0)?;
    let mut turned = Mat::default();
    imgproc::warp_affine(
        template,
        &mut turned,
        &rotation,
        template.size()?,
        imgproc::INTER_LINEAR,
        opencv::core::BORDER_REPLICATE,
        Scalar::default(),
    )?;
    Ok(Mat::roi(&turned, core)?.try_clone()?)
}
