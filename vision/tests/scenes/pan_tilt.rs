//! The pan-tilt head's chain calibrated from simulated views of a board, against the truth of
//! a head whose axes miss the optical centre by centimetres.

use rovis_sim::pan_tilt::PanTiltRig;
use rovis_vision::VisionError;
use rovis_vision::pan_tilt::PanTilt;
use rovis_vision::pan_tilt::calibrate::{PanTiltSample, calibrate};
use rovis_vision::pan_tilt::chain::PanTiltChain;

/// The ideal head (both axes through the optical centre) is centimetres wrong over the range;
/// the calibrated chain is within a millimetre and a few hundredths of a degree everywhere,
/// though its views span only ±16° of pan and ±12° of tilt.
#[test]
fn the_calibrated_chain_places_the_camera_over_the_heads_whole_range() {
    let rig = PanTiltRig::standard();
    let (ideal_mm, _) = rig.error_of(&PanTiltChain::ideal());
    assert!(ideal_mm > 50.0, "the ideal head is {ideal_mm} mm off");
    let views = rig.views(15, 7).unwrap();
    let samples: Vec<PanTiltSample> = views.iter().map(|view| view.sample.clone()).collect();
    let calibration = calibrate(&rig.setup(), &samples).unwrap();
    let (mm, deg) = rig.error_of(&calibration.chain);
    assert!(mm < 1.0 && deg < 0.05, "{mm} mm, {deg}°");
    assert_eq!(calibration.sample_rms_px.len(), 15);
    assert!(calibration.rms_px < 0.5, "{}", calibration.rms_px);
}

#[test]
fn sets_that_cannot_show_an_axis_are_refused_saying_which() {
    let rig = PanTiltRig::standard();
    let views = rig.views(15, 9).unwrap();
    let samples: Vec<PanTiltSample> = views.iter().map(|view| view.sample.clone()).collect();
    let reason = |result: Result<_, VisionError>| match result {
        Err(VisionError::DegenerateSamples { reason }) => reason,
        other => panic!("{other:?}"),
    };
    let few = reason(calibrate(&rig.setup(), &samples[..4]));
    assert!(few.contains("at least 6"), "{few}");
    // Every view at one tilt: the tilt axis cannot show.
    let flat: Vec<PanTiltSample> = samples
        .iter()
        .map(|sample| PanTiltSample {
            pose: PanTilt {
                tilt_deg: 0.0,
                ..sample.pose
            },
            ..sample.clone()
        })
        .collect();
    let flat = reason(calibrate(&rig.setup(), &flat));
    assert!(flat.contains("the tilt turns over 0.0°"), "{flat}");
    let mut lost = samples.clone();
    lost[3].corners = None;
    match calibrate(&rig.setup(), &lost) {
        Err(VisionError::InvalidSample { index: 3, reason }) => {
            assert!(reason.contains("not found"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    let mut nan = samples;
    nan[2].pose.pan_deg = f64::NAN;
    assert!(matches!(
        calibrate(&rig.setup(), &nan),
        Err(VisionError::InvalidSample { index: 2, .. })
    ));
}

/// From rendered views through OpenCV's corner finder, as a real calibration runs.
#[test]
fn rendered_views_calibrate_the_chain_through_the_corner_finder() {
    let rig = PanTiltRig::standard();
    let views = rig.views(12, 11).unwrap();
    let samples: Vec<PanTiltSample> = views
        .iter()
        .enumerate()
        .map(|(index, view)| {
            let image = rig.render(view, 2.0, 100 + index as u64).unwrap();
            PanTiltSample {
                pose: view.sample.pose,
                corners: rovis_vision::hand_eye::board_corners(&image, &rig.pattern).unwrap(),
            }
        })
        .collect();
    let calibration = calibrate(&rig.setup(), &samples).unwrap();
    let (mm, deg) = rig.error_of(&calibration.chain);
    assert!(mm < 2.0 && deg < 0.1, "{mm} mm, {deg}°");
}
