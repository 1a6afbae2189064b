//! The board views a calibration is uploaded with (CalibrateHandEye's robot poses,
//! CalibratePanTilt's head poses): each checked from its pose and its image's header before
//! anything is decoded (the camera's size, the request's pixel budget), then the board found in
//! each on the CPU pool in order, a verdict streamed per view.

use opencv::core::Mat;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::hand_eye;
use rovis_vision::stereo::calibration::ChessboardPattern;

use crate::cameras::sources::{PixelBudget, claimed_size, decode_image};
use crate::error::ServiceError;
use crate::runtime::streams::StreamSender;
use crate::state::AppState;

/// One uploaded view, checked, not yet decoded.
#[derive(Debug)]
pub struct BoardView<P> {
    pub name: String,
    pub pose: P,
    image: pb::Image,
}

/// A view's parts as its request carries them: its name, its pose (converted and checked by
/// the caller) and its image.
pub type ViewParts<P> = (String, P, Option<pb::Image>);

/// Checks every sample: at least one, at most `max`, each with an image of the camera's `size`
/// within the request's pixel budget; `parts` converts each sample's pose (naming
/// `samples[k]` in its refusals). `needs` says what each sample must carry, for the refusal of
/// an empty request.
pub fn checked<S, P>(
    samples: Vec<S>,
    size: (u32, u32),
    max: usize,
    needs: &str,
    mut parts: impl FnMut(usize, S) -> Result<ViewParts<P>, ServiceError>,
) -> Result<Vec<BoardView<P>>, ServiceError> {
    if samples.is_empty() {
        return Err(ServiceError::invalid(
            "samples",
            format!("is empty: upload the board's views, each with {needs}"),
        ));
    }
    if samples.len() > max {
        return Err(ServiceError::invalid(
            "samples",
            format!("{} samples is more than {max}", samples.len()),
        ));
    }
    let mut budget = PixelBudget::default();
    samples
        .into_iter()
        .enumerate()
        .map(|(index, sample)| {
            let field = format!("samples[{index}].image");
            let (name, pose, image) = parts(index, sample)?;
            let image = image.ok_or_else(|| ServiceError::invalid(&field, "is required"))?;
            let claimed = claimed_size(&image, &field)?;
            if claimed != size {
                return Err(ServiceError::invalid(
                    &field,
                    format!(
                        "is {}x{} but the camera's calibration is for {}x{}: the views must be the camera's own",
                        claimed.0, claimed.1, size.0, size.1
                    ),
                ));
            }
            budget.spend(u64::from(claimed.0) * u64::from(claimed.1), "samples", index)?;
            let name = if name.is_empty() {
                format!("{:02}", index + 1)
            } else {
                name
            };
            Ok(BoardView { name, pose, image })
        })
        .collect()
}

/// Finds the board in every view in order (decoded only now, on the CPU pool; only the
/// corners are kept), sending `verdict(index, total, name, why not found)` for each. A view
/// whose board is not found stops the calibration, naming it; `None` when the caller left.
pub async fn find_boards<P, T>(
    state: &AppState,
    pattern: ChessboardPattern,
    views: Vec<BoardView<P>>,
    sender: &StreamSender<T>,
    verdict: impl Fn(usize, usize, String, Option<String>) -> T,
) -> Result<Option<Vec<(P, Vec<nalgebra::Point2<f64>>)>>, ServiceError> {
    let total = views.len();
    let mut found = Vec::with_capacity(total);
    for (index, view) in views.into_iter().enumerate() {
        let BoardView { name, pose, image } = view;
        let corners = state
            .cpu
            .run(move || {
                let decoded: Mat = decode_image(&image, &format!("samples[{index}].image"))?;
                hand_eye::board_corners(&decoded, &pattern)
                    .map_err(|error| ServiceError::from_vision(error, "pattern"))
            })
            .await??;
        let missing = corners.is_none().then(|| {
            format!(
                "no {}x{} chessboard found (the whole board must be in view, sharp and lit)",
                pattern.columns, pattern.rows
            )
        });
        if sender
            .send(Ok(verdict(index, total, name, missing.clone())))
            .await
            .is_err()
        {
            return Ok(None);
        }
        match (corners, missing) {
            (Some(corners), _) => found.push((pose, corners)),
            (None, reason) => {
                return Err(ServiceError::invalid(
                    format!("samples[{index}].image"),
                    reason.unwrap_or_default(),
                ));
            }
        }
    }
    Ok(Some(found))
}

/// The board found in every view ([`find_boards`], a verdict each), then `fit` run on the CPU
/// pool over each view's pose and corners: what every board calibration does. `None` when the
/// caller left before the fit.
pub async fn find_and_fit<P, T, R>(
    state: &AppState,
    pattern: ChessboardPattern,
    views: Vec<BoardView<P>>,
    sender: &StreamSender<T>,
    verdict: impl Fn(usize, usize, String, Option<String>) -> T,
    fit: impl FnOnce(Vec<(P, Vec<nalgebra::Point2<f64>>)>) -> Result<R, rovis_vision::VisionError>
    + Send
    + 'static,
) -> Result<Option<R>, ServiceError>
where
    P: Send + 'static,
    R: Send + 'static,
{
    let Some(found) = find_boards(state, pattern, views, sender, verdict).await? else {
        return Ok(None);
    };
    let fitted = state
        .cpu
        .run(move || fit(found).map_err(|error| ServiceError::from_vision(error, "")))
        .await??;
    Ok(Some(fitted))
}
