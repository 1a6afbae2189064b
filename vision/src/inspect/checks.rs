//! The inspection checks: each takes the image (or a located region of it) and its
//! parameters, measures one value and says whether it passes, and why not.
//!
//! Regions downstream of a fixture follow it: a [`Fixture`] (a template located in the frame)
//! maps places of the reference image (where the templates were cut) to the frame, so a part
//! that is fine but whose housing moved on the fixture still passes. Comparisons against a
//! template first scale the region's brightness to the template's, since the light varies.

use nalgebra::{Point2, Vector2};
use opencv::core::{CV_8U, Mat, Point, Rect, Scalar, Vec3f, Vector, no_array};
use opencv::imgproc;
use opencv::prelude::*;

use super::locate::{LocateParams, Location, locate};
use crate::VisionError;
use crate::corners::grey;

/// What a check measured.
#[derive(Debug)]
pub struct CheckOutcome {
    pub passed: bool,
    /// The measured value (its meaning is the check's), `None` when nothing could be measured.
    pub value: Option<f64>,
    /// Why it failed, or what it saw when it passed.
    pub reason: String,
    /// Where a located part was found, for overlays.
    pub found: Option<Location>,
    /// The pixels the check flagged (color_diff's difference mask), for overlays.
    pub mask: Option<Mat>,
}

impl CheckOutcome {
    fn new(passed: bool, value: Option<f64>, reason: String) -> Self {
        Self {
            passed,
            value,
            reason,
            found: None,
            mask: None,
        }
    }
}

/// A located reference template: maps places of the reference image into the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixture {
    /// The template's centre in the reference image and in the frame.
    pub reference: Point2<f64>,
    pub found: Point2<f64>,
    /// Counter-clockwise on screen, degrees.
    pub angle_deg: f64,
}

impl Fixture {
    /// No fixture: reference places are frame places.
    pub const IDENTITY: Self = Self {
        reference: Point2::new(0.0, 0.0),
        found: Point2::new(0.0, 0.0),
        angle_deg: 0.0,
    };

    /// The fixture a template cut at `reference_rect` of the reference image gives, found at
    /// `location`.
    pub fn from_location(reference_rect: Rect, location: &Location) -> Self {
        Self {
            reference: rect_center(reference_rect),
            found: location.center,
            angle_deg: location.angle_deg,
        }
    }

    /// Where a point of the reference image is in the frame.
    pub fn map(&self, point: Point2<f64>) -> Point2<f64> {
        let (sin, cos) = self.angle_deg.to_radians().sin_cos();
        let relative = point - self.reference;
        // OpenCV's sense (y down): counter-clockwise on screen.
        self.found
            + Vector2::new(
                cos * relative.x + sin * relative.y,
                -sin * relative.x + cos * relative.y,
            )
    }

    /// The frame's content at a rectangle of the reference image, moved and turned with the
    /// fixture and resampled (bilinear) to the rectangle's size: what to compare with a template
    /// cut there, without the play's misalignment.
    pub fn warp(&self, image: &Mat, rect: Rect) -> Result<Mat, VisionError> {
        let (sin, cos) = self.angle_deg.to_radians().sin_cos();
        let origin = self.map(Point2::new(f64::from(rect.x), f64::from(rect.y)));
        // Template pixel (u, v) comes from frame point R (u, v) + origin.
        let transform = Mat::from_slice_2d(&[[cos, sin, origin.x], [-sin, cos, origin.y]])?;
        let mut warped = Mat::default();
        imgproc::warp_affine(
            image,
            &mut warped,
            &transform,
            opencv::core::Size::new(rect.width, rect.height),
            imgproc::INTER_LINEAR | imgproc::WARP_INVERSE_MAP,
            opencv::core::BORDER_REPLICATE,
            Scalar::default(),
        )?;
        Ok(warped)
    }

    /// A rectangle of the reference image moved (not turned: the play is a fraction of a
    /// degree) to where the fixture puts its centre.
    pub fn map_rect(&self, rect: Rect) -> Rect {
        let center = self.map(rect_center(rect));
        Rect::new(
            (center.x - f64::from(rect.width - 1) / 2.0).round() as i32,
            (center.y - f64::from(rect.height - 1) / 2.0).round() as i32,
            rect.width,
            rect.height,
        )
    }
}

fn rect_center(rect: Rect) -> Point2<f64> {
    Point2::new(
        f64::from(rect.x) + f64::from(rect.width - 1) / 2.0,
        f64::from(rect.y) + f64::from(rect.height - 1) / 2.0,
    )
}

/// The part of `image` under `rect`, refused when it reaches outside.
pub fn region(image: &Mat, rect: Rect) -> Result<Mat, VisionError> {
    crate::segment::check_roi(rect, image.cols(), image.rows())?;
    Ok(Mat::roi(image, rect)?.try_clone()?)
}

/// `region` with each channel scaled so its mean matches `template`'s.
fn gain_matched(region: &Mat, template: &Mat) -> Result<Mat, VisionError> {
    let (wanted, have) = (
        opencv::core::mean(template, &no_array())?,
        opencv::core::mean(region, &no_array())?,
    );
    let scale = |channel: usize| {
        if have[channel] > 1.0 {
            wanted[channel] / have[channel]
        } else {
            1.0
        }
    };
    let mut matched = Mat::default();
    opencv::core::multiply(
        region,
        &Scalar::new(scale(0), scale(1), scale(2), 0.0),
        &mut matched,
        1.0,
        -1,
    )?;
    Ok(matched)
}

// --- position ---------------------------------------------------------------------------

/// How a located part is compared with its template beyond its place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Comparison {
    /// Mean absolute grey difference after matching the brightness, 0..255.
    MeanAbsDiff { max: f64 },
    /// 1 - the location's correlation score, 0..1.
    OneMinusCorrelation { max: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionParams {
    pub locate: LocateParams,
    /// Below this score the part is missing.
    pub min_score: f64,
    /// Farther than this from its nominal place (fixtured) it is displaced, pixels.
    pub tolerance_px: f64,
    /// Turned more than this against the fixture it is rotated, degrees.
    pub tolerance_deg: f64,
    pub compare: Option<Comparison>,
    /// The image's scale at the part: with it the displacement is measured and reported in mm.
    pub mm_per_px: Option<f64>,
}

/// The LWR drive and bulb-holder check: the part's template is located near its nominal place
/// (`nominal`, where it was cut from the reference image, moved by the fixture); it fails as
/// missing, displaced, rotated, or different from the template. The value is the displacement
/// in pixels (in mm with `mm_per_px`).
pub fn position(
    image: &Mat,
    template: &Mat,
    nominal: Rect,
    fixture: &Fixture,
    params: &PositionParams,
) -> Result<CheckOutcome, VisionError> {
    let expected = fixture.map_rect(nominal);
    let found = locate(
        image,
        template,
        Point::new(expected.x, expected.y),
        &params.locate,
    )?;
    let nominal_center = fixture.map(rect_center(nominal));
    let (scale, unit) = params.mm_per_px.map_or((1.0, "px"), |scale| (scale, "mm"));
    let displacement = (found.center - nominal_center).norm() * scale;
    let tolerance = params.tolerance_px * scale;
    let turn = found.angle_deg - fixture.angle_deg;
    let mut outcome = if found.score < params.min_score {
        CheckOutcome::new(
            false,
            None,
            format!(
                "missing: best match {:.2} is under the minimum {:.2}",
                found.score, params.min_score
            ),
        )
    } else if displacement > tolerance {
        CheckOutcome::new(
            false,
            Some(displacement),
            format!(
                "displaced: {displacement:.1} {unit} from its place (tolerance {tolerance:.1} {unit})"
            ),
        )
    } else if turn.abs() > params.tolerance_deg {
        CheckOutcome::new(
            false,
            Some(displacement),
            format!(
                "rotated: turned {turn:.1}° (tolerance {:.1}°)",
                params.tolerance_deg
            ),
        )
    } else {
        match params.compare {
            Some(comparison) => compare(image, template, &found, comparison, displacement, unit)?,
            None => CheckOutcome::new(
                true,
                Some(displacement),
                format!(
                    "in place: {displacement:.1} {unit} off, turned {turn:.1}°, match {:.2}",
                    found.score
                ),
            ),
        }
    };
    outcome.found = Some(found);
    Ok(outcome)
}

fn compare(
    image: &Mat,
    template: &Mat,
    found: &Location,
    comparison: Comparison,
    displacement: f64,
    unit: &str,
) -> Result<CheckOutcome, VisionError> {
    let (difference, max, what) = match comparison {
        Comparison::OneMinusCorrelation { max } => (1.0 - found.score, max, "1 - correlation"),
        Comparison::MeanAbsDiff { max } => {
            let placed = Rect::new(
                found.top_left.x.round() as i32,
                found.top_left.y.round() as i32,
                template.cols(),
                template.rows(),
            );
            if placed & Rect::new(0, 0, image.cols(), image.rows()) != placed {
                return Ok(CheckOutcome::new(
                    false,
                    Some(displacement),
                    "the part reaches out of the image: cannot compare it".into(),
                ));
            }
            // The part as found, turned back and resampled at its subpixel place: a part turned
            // within tolerance compares like an upright one.
            let own = Rect::new(0, 0, template.cols(), template.rows());
            let part = Fixture {
                reference: rect_center(own),
                found: found.center,
                angle_deg: found.angle_deg,
            }
            .warp(image, own)?;
            let part = grey(&gain_matched(&part, template)?)?;
            let mut difference = Mat::default();
            opencv::core::absdiff(&part, &grey(template)?, &mut difference)?;
            (
                opencv::core::mean(&difference, &no_array())?[0],
                max,
                "mean difference",
            )
        }
    };
    let passed = difference <= max;
    Ok(CheckOutcome::new(
        passed,
        Some(displacement),
        if passed {
            format!("in place: {displacement:.1} {unit} off, {what} {difference:.3}")
        } else {
            format!("differs from the template: {what} {difference:.3} over {max:.3}")
        },
    ))
}

// --- circle ---------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleParams {
    pub min_radius_px: i32,
    pub max_radius_px: i32,
    /// Canny's upper threshold inside HoughCircles.
    pub edge_threshold: f64,
    /// Accumulator votes a circle needs.
    pub votes: f64,
    /// Damaged when the centres or radii differ by this much, pixels.
    pub tolerance_px: f64,
    /// Damaged when the share of the circle's outline with an edge under it drops below this
    /// fraction of the template's (a chunk missing leaves the fit circle in place but breaks
    /// its outline); 0 turns it off.
    pub min_outline_share: f64,
}

impl Default for CircleParams {
    fn default() -> Self {
        Self {
            min_radius_px: 10,
            max_radius_px: 1000,
            edge_threshold: 100.0,
            votes: 40.0,
            tolerance_px: 6.0,
            min_outline_share: 0.9,
        }
    }
}

/// One morphological operation with a `side` x `side` kernel of `shape`, zeros outside.
fn morphology(
    source: &Mat,
    target: &mut Mat,
    operation: i32,
    shape: i32,
    side: i32,
) -> Result<(), VisionError> {
    let kernel = imgproc::get_structuring_element(
        shape,
        opencv::core::Size::new(side, side),
        Point::new(-1, -1),
    )?;
    imgproc::morphology_ex(
        source,
        target,
        operation,
        &kernel,
        Point::new(-1, -1),
        1,
        opencv::core::BORDER_CONSTANT,
        Scalar::default(),
    )?;
    Ok(())
}

/// The strongest circle of a grey image: centre, radius.
fn strongest_circle(grey: &Mat, params: &CircleParams) -> Result<Option<Vec3f>, VisionError> {
    let mut smooth = Mat::default();
    imgproc::median_blur(grey, &mut smooth, 5)?;
    let mut circles = Vector::<Vec3f>::new();
    imgproc::hough_circles(
        &smooth,
        &mut circles,
        imgproc::HOUGH_GRADIENT,
        1.0,
        f64::from(params.min_radius_px.max(1)),
        params.edge_threshold,
        params.votes,
        params.min_radius_px,
        params.max_radius_px,
    )?;
    Ok(circles.iter().next())
}

/// How far off Hough's radius an outline may run, pixels: Hough's accumulator is coarse (its
/// centre and radius are whole pixels and land between a ring's two edges), so a ring whose
/// drawn circle misses its edge by 3 px is still whole. A chunk broken out takes the edge away
/// over a whole sector, far beyond this band.
const OUTLINE_BAND_PX: i32 = 4;

/// The share of 360 directions from the circle's centre with an edge within 2 px of the
/// circle, give or take [`OUTLINE_BAND_PX`] along the direction.
fn outline_share(grey: &Mat, circle: Vec3f, edge_threshold: f64) -> Result<f64, VisionError> {
    let mut edges = Mat::default();
    imgproc::canny(
        grey,
        &mut edges,
        edge_threshold / 2.0,
        edge_threshold,
        3,
        false,
    )?;
    let mut near = Mat::default();
    morphology(
        &edges,
        &mut near,
        imgproc::MORPH_DILATE,
        imgproc::MORPH_ELLIPSE,
        5,
    )?;
    let mut hits = 0;
    for step in 0..360 {
        let (sin, cos) = f64::from(step).to_radians().sin_cos();
        for offset in -OUTLINE_BAND_PX..=OUTLINE_BAND_PX {
            let radius = f64::from(circle[2]) + f64::from(offset);
            let x = (f64::from(circle[0]) + radius * cos).round() as i32;
            let y = (f64::from(circle[1]) + radius * sin).round() as i32;
            let inside = x >= 0 && y >= 0 && x < near.cols() && y < near.rows();
            if inside && *near.at_2d::<u8>(y, x)? != 0 {
                hits += 1;
                break;
            }
        }
    }
    Ok(f64::from(hits) / 360.0)
}

/// The housing check: Hough circles in the template and in the located region (the same size);
/// damaged when their centres or radii differ by `tolerance_px` or more, when the region has no
/// circle, or when its outline is broken. The value is the larger of the centre distance and
/// the radius difference.
pub fn circle(
    region: &Mat,
    template: &Mat,
    params: &CircleParams,
) -> Result<CheckOutcome, VisionError> {
    let (region_grey, template_grey) = (grey(region)?, grey(template)?);
    let Some(reference) = strongest_circle(&template_grey, params)? else {
        return Err(VisionError::UnsupportedImage {
            reason: "the template shows no circle with these parameters: pick another template or lower `votes`".into(),
        });
    };
    let Some(seen) = strongest_circle(&region_grey, params)? else {
        return Ok(CheckOutcome::new(
            false,
            None,
            "damaged: no circle found in the region".into(),
        ));
    };
    let centre_distance =
        f64::from(seen[0] - reference[0]).hypot(f64::from(seen[1] - reference[1]));
    let radius_difference = f64::from((seen[2] - reference[2]).abs());
    let value = centre_distance.max(radius_difference);
    if value >= params.tolerance_px {
        return Ok(CheckOutcome::new(
            false,
            Some(value),
            format!(
                "damaged: circle {centre_distance:.1} px off centre, radius {radius_difference:.1} px off (tolerance {:.1} px)",
                params.tolerance_px
            ),
        ));
    }
    if params.min_outline_share > 0.0 {
        let expected = outline_share(&template_grey, reference, params.edge_threshold)?;
        let share = outline_share(&region_grey, seen, params.edge_threshold)?;
        if share < params.min_outline_share * expected {
            return Ok(CheckOutcome::new(
                false,
                Some(value),
                format!(
                    "damaged: only {:.0}% of the circle's outline is there (template {:.0}%)",
                    share * 100.0,
                    expected * 100.0
                ),
            ));
        }
    }
    Ok(CheckOutcome::new(
        true,
        Some(value),
        format!(
            "intact: circle r {:.1} px, {centre_distance:.1} px off centre",
            seen[2]
        ),
    ))
}

// --- color_diff -------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorDiffParams {
    /// A pixel differs when any HSV channel differs by more than this (hue on its circle).
    pub threshold: u8,
    /// The check fails above this many differing pixels.
    pub max_pixels: u64,
}

/// HSV absolute difference against the template after matching brightness: the count of
/// differing pixels (after removing specks) is the value; the mask is returned.
pub fn color_diff(
    region: &Mat,
    template: &Mat,
    params: &ColorDiffParams,
) -> Result<CheckOutcome, VisionError> {
    if region.size()? != template.size()? || region.channels() != 3 || template.channels() != 3 {
        return Err(VisionError::UnsupportedImage {
            reason: "color_diff needs a colour region of the template's size".into(),
        });
    }
    let to_hsv = |image: &Mat| -> Result<Mat, VisionError> {
        let mut hsv = Mat::default();
        imgproc::cvt_color(image, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
        Ok(hsv)
    };
    let (seen, wanted) = (to_hsv(&gain_matched(region, template)?)?, to_hsv(template)?);
    let mut mask =
        Mat::new_rows_cols_with_default(region.rows(), region.cols(), CV_8U, Scalar::all(0.0))?;
    let (seen_bytes, wanted_bytes) = (seen.data_bytes()?, wanted.data_bytes()?);
    let threshold = i32::from(params.threshold);
    for (index, value) in mask.data_bytes_mut()?.iter_mut().enumerate() {
        let (a, b) = (
            &seen_bytes[index * 3..index * 3 + 3],
            &wanted_bytes[index * 3..index * 3 + 3],
        );
        let hue = (i32::from(a[0]) - i32::from(b[0])).abs();
        let hue = hue.min(180 - hue);
        // Hue means little where the colour is grey or dark, saturation little where dark.
        let lit = a[2].min(b[2]) > 50;
        let chromatic = lit && a[1].min(b[1]) > 40;
        let differs = (chromatic && hue > threshold)
            || (lit && (i32::from(a[1]) - i32::from(b[1])).abs() > threshold)
            || (i32::from(a[2]) - i32::from(b[2])).abs() > threshold;
        if differs {
            *value = 255;
        }
    }
    let mut opened = Mat::default();
    morphology(
        &mask,
        &mut opened,
        imgproc::MORPH_OPEN,
        imgproc::MORPH_RECT,
        3,
    )?;
    let count = opencv::core::count_non_zero(&opened)? as u64;
    let passed = count <= params.max_pixels;
    let mut outcome = CheckOutcome::new(
        passed,
        Some(count as f64),
        if passed {
            format!("{count} pixels differ (at most {})", params.max_pixels)
        } else {
            format!(
                "differs: {count} pixels over the threshold, at most {} allowed",
                params.max_pixels
            )
        },
    );
    outcome.mask = Some(opened);
    Ok(outcome)
}

// --- height_range -----------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightParams {
    pub min: f64,
    pub max: f64,
    /// Report millimetres at this scale instead of pixels.
    pub mm_per_px: Option<f64>,
}

/// The screw check: in `region` (the part of the frame above the screw's base, fixtured by
/// it), Otsu separates the dark screw from the housing; the two largest connected components
/// (head and shaft) give the screw's total height, which must lie in [min, max].
pub fn height_range(region: &Mat, params: &HeightParams) -> Result<CheckOutcome, VisionError> {
    let grey = grey(region)?;
    let mut dark = Mat::default();
    imgproc::threshold(
        &grey,
        &mut dark,
        0.0,
        255.0,
        imgproc::THRESH_BINARY_INV | imgproc::THRESH_OTSU,
    )?;
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let count = imgproc::connected_components_with_stats(
        &dark,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        opencv::core::CV_32S,
    )?;
    let mut components: Vec<(i32, i32)> = (1..count)
        .map(|label| {
            Ok((
                *stats.at_2d::<i32>(label, imgproc::CC_STAT_AREA)?,
                *stats.at_2d::<i32>(label, imgproc::CC_STAT_HEIGHT)?,
            ))
        })
        .collect::<Result<_, VisionError>>()?;
    components.sort_by_key(|(area, _)| std::cmp::Reverse(*area));
    if components.is_empty() {
        return Ok(CheckOutcome::new(
            false,
            None,
            "no screw: nothing dark above the base".into(),
        ));
    }
    let pixels: i32 = components.iter().take(2).map(|(_, height)| height).sum();
    let (value, unit) = match params.mm_per_px {
        Some(scale) => (f64::from(pixels) * scale, "mm"),
        None => (f64::from(pixels), "px"),
    };
    let passed = (params.min..=params.max).contains(&value);
    Ok(CheckOutcome::new(
        passed,
        Some(value),
        if passed {
            format!(
                "height {value:.1} {unit} within {}..{}",
                params.min, params.max
            )
        } else {
            format!(
                "height {value:.1} {unit} outside {}..{}",
                params.min, params.max
            )
        },
    ))
}

// --- blob_count -------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlobParams {
    /// Count dark blobs on a light ground (else light on dark); Otsu picks the threshold.
    pub dark: bool,
    pub min_area_px: i32,
    pub min_count: u32,
    pub max_count: u32,
}

/// Counts blobs of at least `min_area_px` in the region; passes inside [min_count, max_count].
pub fn blob_count(region: &Mat, params: &BlobParams) -> Result<CheckOutcome, VisionError> {
    let grey = grey(region)?;
    let mut binary = Mat::default();
    let mode = if params.dark {
        imgproc::THRESH_BINARY_INV
    } else {
        imgproc::THRESH_BINARY
    };
    imgproc::threshold(&grey, &mut binary, 0.0, 255.0, mode | imgproc::THRESH_OTSU)?;
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let count = imgproc::connected_components_with_stats(
        &binary,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        opencv::core::CV_32S,
    )?;
    let mut blobs = 0u32;
    for label in 1..count {
        if *stats.at_2d::<i32>(label, imgproc::CC_STAT_AREA)? >= params.min_area_px {
            blobs += 1;
        }
    }
    let passed = (params.min_count..=params.max_count).contains(&blobs);
    Ok(CheckOutcome::new(
        passed,
        Some(f64::from(blobs)),
        format!(
            "{blobs} blobs (expected {}..{})",
            params.min_count, params.max_count
        ),
    ))
}

// --- hue_segment ------------------------------------------------------------------------

/// What `hue_segment` counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HueSegmentParams {
    /// Smallest object, pixels.
    pub min_area_px: u32,
    /// Count only objects whose hue interval's centre lies within `tolerance` of `hue`
    /// (OpenCV's 0..180 scale); `None`: every uniformly coloured object.
    pub hue: Option<(u8, u8)>,
    pub min_count: u32,
    pub max_count: u32,
}

/// ROVIS's closed-loop segmentation in a region, no colour given: the uncertainty minima pick
/// the hue intervals, the objects inside them (not touching the region's border) are counted;
/// passes inside [min_count, max_count]. The general "is the coloured part there" tool: grey
/// and dark pixels are never objects, whatever the light.
pub fn hue_segment(region: &Mat, params: &HueSegmentParams) -> Result<CheckOutcome, VisionError> {
    let segment_params = crate::segment::SegmentParams {
        min_object_area_px: params.min_area_px,
        ..crate::segment::SegmentParams::default()
    };
    let whole = Rect::new(0, 0, region.cols(), region.rows());
    let segmentation = crate::segment::segment(region, whole, &segment_params)?;
    let plane = crate::segment::hue_plane(region, whole, segment_params.chroma)?;
    let mut objects: Vec<(u8, u32)> = Vec::new();
    for candidate in &segmentation.candidates {
        let object = &candidate.object;
        let hue = dominant_hue(&plane, object)?;
        let wanted = params.hue.is_none_or(|(wanted, tolerance)| {
            crate::segment::hue_distance(hue, wanted) <= tolerance
        });
        if wanted {
            objects.push((hue, object.area_px));
        }
    }
    let count = objects.len() as u32;
    let passed = (params.min_count..=params.max_count).contains(&count);
    let listed = objects
        .iter()
        .map(|(hue, area)| format!("hue {hue} ({area} px)"))
        .collect::<Vec<_>>()
        .join(", ");
    let colour = params.hue.map_or(String::new(), |(hue, tolerance)| {
        format!(" of hue {hue}±{tolerance}")
    });
    Ok(CheckOutcome::new(
        passed,
        Some(f64::from(count)),
        format!(
            "{count} objects{colour} (expected {}..{}){}{listed}",
            params.min_count,
            params.max_count,
            if listed.is_empty() { "" } else { ": " }
        ),
    ))
}

/// The most frequent hue of an object's chromatic pixels (its interval only bounds it, and a
/// mean would break across red's wrap from 179 to 0).
fn dominant_hue(
    plane: &crate::segment::HuePlane,
    object: &crate::segment::SegmentedObject,
) -> Result<u8, VisionError> {
    let mut histogram = [0u32; 180];
    let bbox = object.bbox;
    for row in 0..bbox.height {
        for col in 0..bbox.width {
            let (y, x) = (bbox.y + row, bbox.x + col);
            if *object.mask.at_2d::<u8>(row, col)? > 0 && *plane.chromatic.at_2d::<u8>(y, x)? > 0 {
                let hue = usize::from(*plane.hue.at_2d::<u8>(y, x)?);
                histogram[hue.min(179)] += 1;
            }
        }
    }
    Ok((0..180u8)
        .max_by_key(|hue| histogram[usize::from(*hue)])
        .unwrap_or(0))
}
