//! SegmentAndRecognize, shared by the gRPC and HTTP handlers: validate, resolve the image, run
//! the ROVIS pipeline on the CPU pool, answer in protobuf terms.

use std::sync::Arc;

use opencv::prelude::MatTraitConst;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::ImageFormat;
use rovis_vision::overlay::{OverlayItem, draw_overlay};
use rovis_vision::segment::{
    Candidate, ChromaThresholds, DEFAULT_WIDTH, MAX_WIDTH, SegmentParams, ShapeClassifier,
    ShapeFeatures, ThresholdMode, feature_points, segment_with_cancel,
};

use crate::cameras::sources::{self, SourceImage};
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

/// Checks the request's parameters (before any image work) and turns them into pipeline terms.
fn params(request: &pb::SegmentAndRecognizeRequest) -> Result<SegmentParams, ServiceError> {
    let mut params = mode_params(
        request.width,
        request.s_min,
        request.v_min,
        request.open_loop.as_ref(),
    )?;
    params.refine_width = request.refine_width;
    Ok(params)
}

/// Width, chroma thresholds and the closed or open loop of a request.
pub(crate) fn mode_params(
    width: u32,
    s_min: Option<u32>,
    v_min: Option<u32>,
    open_loop: Option<&pb::HueInterval>,
) -> Result<SegmentParams, ServiceError> {
    let mut params = search_params(width, s_min, v_min)?;
    params.mode = match open_loop {
        None => ThresholdMode::ClosedLoop,
        Some(interval) => {
            if interval.lo > 179 || interval.hi > 179 {
                return Err(ServiceError::invalid(
                    "open_loop",
                    "lo and hi are hues in 0..179",
                ));
            }
            let span = (interval.hi + 180 - interval.lo) % 180;
            if span == 0 {
                return Err(ServiceError::invalid(
                    "open_loop",
                    "hi must differ from lo (the interval is [lo, hi], wrapping past 179)",
                ));
            }
            ThresholdMode::OpenLoop {
                start: interval.lo as u8,
                width: span as u8,
            }
        }
    };
    Ok(params)
}

/// Width and chroma thresholds, shared by every vision request.
pub(crate) fn search_params(
    width: u32,
    s_min: Option<u32>,
    v_min: Option<u32>,
) -> Result<SegmentParams, ServiceError> {
    let width = match width {
        0 => DEFAULT_WIDTH,
        width if width <= u32::from(MAX_WIDTH) => width as u8,
        width => {
            return Err(ServiceError::invalid(
                "width",
                format!("{width} is not in 1..{MAX_WIDTH} (0 means {DEFAULT_WIDTH})"),
            ));
        }
    };
    let threshold = |value: Option<u32>, field: &str, default: u8| match value {
        None => Ok(default),
        Some(value) if value <= 255 => Ok(value as u8),
        Some(value) => Err(ServiceError::invalid(
            field,
            format!("{value} is not in 0..255"),
        )),
    };
    let defaults = ChromaThresholds::default();
    let chroma = ChromaThresholds {
        s_min: threshold(s_min, "s_min", defaults.s_min)?,
        v_min: threshold(v_min, "v_min", defaults.v_min)?,
    };
    Ok(SegmentParams {
        width,
        chroma,
        ..SegmentParams::default()
    })
}

pub async fn segment_and_recognize(
    state: &AppState,
    request: &pb::SegmentAndRecognizeRequest,
) -> Result<pb::SegmentAndRecognizeResponse, ServiceError> {
    let params = params(request)?;
    let roi = request.roi.ok_or_else(|| {
        ServiceError::invalid("roi", "is required: {x, y, width, height} in image pixels")
    })?;
    let source = sources::resolve(state, request.source.as_ref()).await?;
    let classifier = state.classes.classifier();
    let returns = Returns {
        curve: request.return_curve,
        overlay: request.return_overlay,
        masks: request.return_masks,
    };
    let source = Arc::new(source);
    let job_source = source.clone();
    let mut response = state
        .cpu
        .run_cancellable(move |cancel| {
            run(
                &job_source,
                convert::rect_from(roi),
                &params,
                &classifier,
                returns,
                cancel,
            )
        })
        .await??;
    if let Some(frame) = source.frame() {
        response.frame_sequence = frame.sequence;
        response.capture_time = Some(convert::timestamp(frame.captured_at));
    }
    Ok(response)
}

/// What a response carries besides the objects.
#[derive(Debug, Clone, Copy)]
struct Returns {
    curve: bool,
    overlay: bool,
    masks: bool,
}

/// One candidate classified, with its feature points, as the contract's object and as what the
/// overlay draws.
pub(crate) fn recognize(
    candidate: &Candidate,
    classifier: &ShapeClassifier,
    with_mask: bool,
) -> Result<(pb::RecognizedObject, OverlayItem), ServiceError> {
    let verdict = classifier.classify(&ShapeFeatures::of(&candidate.object));
    let points = match verdict.class {
        Some(class) => feature_points(&candidate.object, class)
            .map_err(|error| ServiceError::vision_failure(error, "finding feature points"))?,
        None => Vec::new(),
    };
    let (name, class) = convert::class_name(verdict.class);
    let overlay_item = OverlayItem {
        bbox: candidate.object.bbox,
        label: format!("{name} {:.0}%", verdict.confidence * 100.0),
        points: points.iter().map(|point| point.position).collect(),
        recognised: verdict.class.is_some(),
    };
    let mut object =
        convert::recognized_object(candidate, name, class, verdict.confidence, &points);
    if with_mask {
        object.mask = Some(convert::image(&candidate.object.mask, ImageFormat::Png)?);
    }
    Ok((object, overlay_item))
}

/// Recognised first, most confident first; noise after.
fn recognised_first(a: &pb::RecognizedObject, b: &pb::RecognizedObject) -> std::cmp::Ordering {
    let noise =
        |object: &pb::RecognizedObject| object.object_class == pb::ObjectClass::Noise as i32;
    noise(a)
        .cmp(&noise(b))
        .then(b.confidence.total_cmp(&a.confidence))
}

fn run(
    source: &SourceImage,
    roi: opencv::core::Rect,
    params: &SegmentParams,
    classifier: &ShapeClassifier,
    returns: Returns,
    cancel: &rovis_vision::Cancel,
) -> Result<pb::SegmentAndRecognizeResponse, ServiceError> {
    let image = source.mat()?;
    let segmentation = segment_with_cancel(image, roi, params, cancel)
        .map_err(|error| ServiceError::from_vision_params(error, "source"))?;
    let mut objects = Vec::new();
    let mut overlay_items = Vec::new();
    for candidate in &segmentation.candidates {
        let (object, item) = recognize(candidate, classifier, returns.masks)?;
        objects.push(object);
        overlay_items.push(item);
    }
    objects.sort_by(recognised_first);
    let overlay = if returns.overlay {
        let picture = draw_overlay(image, roi, &overlay_items)
            .map_err(|error| ServiceError::vision_failure(error, "drawing the overlay"))?;
        Some(convert::image(&picture, ImageFormat::Png)?)
    } else {
        None
    };
    let size = (image.cols() as u32, image.rows() as u32);
    Ok(convert::segmentation(
        &segmentation,
        objects,
        returns.curve,
        (roi, size),
        overlay,
    ))
}

/// The uncertainty curve with its minima as an SVG (the paper's Fig. 5), for the same request.
pub async fn uncertainty_plot(
    state: &AppState,
    request: &pb::SegmentAndRecognizeRequest,
) -> Result<String, ServiceError> {
    let params = params(request)?;
    let roi = request
        .roi
        .ok_or_else(|| ServiceError::invalid("roi", "is required: x,y,w,h in image pixels"))?;
    let source = sources::resolve(state, request.source.as_ref()).await?;
    let title = match source.frame() {
        Some(frame) => format!(
            "I(i) over ROI {},{} {}x{}, frame {}",
            roi.x, roi.y, roi.width, roi.height, frame.sequence
        ),
        None => format!(
            "I(i) over ROI {},{} {}x{}",
            roi.x, roi.y, roi.width, roi.height
        ),
    };
    state
        .cpu
        .run_cancellable(move |cancel| {
            let image = source.mat()?;
            // The closed loop's curve at the request's width, as the objects are found on it:
            // in candle light, the dim-light attempt's.
            let closed_loop = SegmentParams {
                mode: ThresholdMode::ClosedLoop,
                ..params
            };
            let segmentation = rovis_vision::segment::segment_with_cancel(
                image,
                convert::rect_from(roi),
                &closed_loop,
                cancel,
            )
            .map_err(|error| ServiceError::from_vision_params(error, "camera"))?;
            let found = &segmentation.params;
            let minima = rovis_vision::segment::find_minima(&segmentation.curve, &found.minima);
            let title = if found.smooth {
                format!(
                    "{title}, dim light: 5x5 mean at s_min {}",
                    found.chroma.s_min
                )
            } else {
                title
            };
            Ok(rovis_vision::plot::uncertainty_svg(
                &segmentation.curve,
                &minima,
                &title,
            ))
        })
        .await?
}
