//! A region of interest from an HMI click ("I want this drink"): grow a window around the click
//! until the uniformly coloured region under it fits inside, then bound it with a margin.

use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use super::pipeline::refinement_widths;
use super::{
    HueStatistics, SegmentParams, expand_within, find_minima, hue_plane, objects_in_interval,
};
use crate::{Cancel, VisionError};

/// Margin around the clicked object, so that the ROI holds the whole object and some background.
pub const DEFAULT_ROI_MARGIN_PX: i32 = 25;
/// First search window around the click (pixels per side); doubled until the object fits.
const FIRST_WINDOW_PX: i32 = 96;
/// How far (pixels) the click may miss the region: a thin neck or handle is easy to miss.
const CLICK_SLACK_PX: i32 = 3;

/// The ROI for a click and what was found under it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClickRoi {
    pub roi: Rect,
    /// The clicked object's bounding box.
    pub object_bbox: Rect,
    /// The hue interval [start, start + width] that segments it.
    pub start: u8,
    pub width: u8,
}

/// The ROI around the object under (u, v), or `None` when nothing object-like is there (an
/// achromatic pixel, or a region that runs off the image: background).
pub fn roi_from_click(
    image: &Mat,
    u: f64,
    v: f64,
    params: &SegmentParams,
    margin: i32,
    cancel: &Cancel,
) -> Result<Option<ClickRoi>, VisionError> {
    let (image_width, image_height) = (image.cols(), image.rows());
    let inside = u.is_finite()
        && v.is_finite()
        && u >= -0.5
        && v >= -0.5
        && u < f64::from(image_width) - 0.5
        && v < f64::from(image_height) - 0.5;
    if !inside {
        return Err(VisionError::ClickOutside {
            u,
            v,
            image_width,
            image_height,
        });
    }
    let (column, row) = (u.round() as i32, v.round() as i32);
    let mut side = FIRST_WINDOW_PX;
    loop {
        let window = expand_within(
            Rect::new(column, row, 1, 1),
            side / 2,
            image_width,
            image_height,
        );
        let whole_image = window.width == image_width && window.height == image_height;
        match object_at(image, window, column, row, params, cancel)? {
            Some((bbox, start, width)) => {
                let touches = bbox.x <= window.x
                    || bbox.y <= window.y
                    || bbox.x + bbox.width >= window.x + window.width
                    || bbox.y + bbox.height >= window.y + window.height;
                if !touches {
                    return Ok(Some(ClickRoi {
                        roi: expand_within(bbox, margin, image_width, image_height),
                        object_bbox: bbox,
                        start,
                        width,
                    }));
                }
                if whole_image {
                    return Ok(None);
                }
            }
            None if whole_image => return Ok(None),
            None => {}
        }
        side *= 2;
    }
}

/// The region under (column, row) in `window`: the first interval, most certain first, whose
/// component covers the click (within a few pixels).
fn object_at(
    image: &Mat,
    window: Rect,
    column: i32,
    row: i32,
    params: &SegmentParams,
    cancel: &Cancel,
) -> Result<Option<(Rect, u8, u8)>, VisionError> {
    let statistics = HueStatistics::from_image(image, window, params.chroma, params.width, cancel)?;
    let plane = hue_plane(image, window, params.chroma)?;
    for width in refinement_widths(params.width) {
        cancel.check()?;
        for minimum in find_minima(&statistics.curve(width)?, &params.minima) {
            for object in objects_in_interval(
                &plane,
                minimum.increment,
                minimum.width,
                params.min_object_area_px,
            )? {
                if covers(&object.mask, object.bbox, column, row)? {
                    return Ok(Some((object.bbox, minimum.increment, minimum.width)));
                }
            }
        }
    }
    Ok(None)
}

fn covers(mask: &Mat, bbox: Rect, column: i32, row: i32) -> Result<bool, VisionError> {
    for dy in -CLICK_SLACK_PX..=CLICK_SLACK_PX {
        for dx in -CLICK_SLACK_PX..=CLICK_SLACK_PX {
            let (x, y) = (column + dx - bbox.x, row + dy - bbox.y);
            if x >= 0
                && y >= 0
                && x < bbox.width
                && y < bbox.height
                && *mask.at_2d::<u8>(y, x)? != 0
            {
                return Ok(true);
            }
        }
    }
    Ok(false)
}
