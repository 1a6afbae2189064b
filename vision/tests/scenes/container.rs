//! Containers on the synthetic fridge: its marker's pose and box against the ground truth, and a
//! box around a bottle projected into a ROI the closed loop finds the bottle in.

use nalgebra::{Rotation3, Vector3};
use opencv::core::Rect;
use opencv::prelude::*;
use rovis_sim::{Illumination, StereoRig, SyntheticStereoCamera, fridge_geometry};
use rovis_vision::Cancel;
use rovis_vision::container::MarkerModel;
use rovis_vision::container::box_roi::{BoxPose, project_box};
use rovis_vision::pan_tilt::PanTilt;
use rovis_vision::segment::{SegmentParams, segment};

#[test]
fn a_box_around_a_bottle_of_the_synthetic_scene_bounds_it_and_segments_it() {
    let mut camera = SyntheticStereoCamera::new(
        StereoRig::default(),
        Illumination::OFFICE,
        PanTilt {
            pan_deg: 10.0,
            tilt_deg: 20.0,
        },
        2,
    )
    .unwrap();
    let frame = camera.render(1).unwrap().left;
    let truth = camera.ground_truth().unwrap();
    let bottle = truth
        .iter()
        .find(|object| object.name == "green_bottle")
        .unwrap();
    let point = |name: &str| {
        bottle
            .points
            .iter()
            .find(|point| point.name == name)
            .unwrap()
            .position_m
    };
    let (top, bottom) = (point("top_neck"), point("bottom"));
    let axis = (bottom - top).normalize();
    // The rotation taking the box's y axis onto the bottle's axis, as a Rodrigues vector.
    let rotation = Rotation3::rotation_between(&Vector3::y(), &axis).unwrap();
    let pose = BoxPose {
        center_m: (top + bottom) / 2.0,
        rotation: rotation.scaled_axis(),
        size_m: Vector3::new(bottle.width_m, bottle.height_m, bottle.width_m),
    };
    let roi = project_box(&camera.calibration().left, &pose)
        .unwrap()
        .roi
        .unwrap();
    let bbox = bottle.left_bbox.unwrap();
    assert_eq!(roi & bbox, bbox, "{roi:?} must hold {bbox:?}");
    assert!(
        roi.area() < 2 * bbox.area(),
        "{roi:?} is loose around {bbox:?}"
    );
    // Grown by a margin, it is the ROI the closed loop finds the bottle in.
    let roi = rovis_vision::segment::expand_within(roi, 15, frame.cols(), frame.rows());
    let found = segment(&frame, roi, &SegmentParams::default()).unwrap();
    assert!(
        found
            .candidates
            .iter()
            .any(|candidate| (candidate.object.bbox & bbox).area() * 10 > bbox.area() * 9),
        "{:?}",
        found
            .candidates
            .iter()
            .map(|candidate| candidate.object.bbox)
            .collect::<Vec<_>>()
    );
}

/// The label on the synthetic fridge is found, posed and its container's box projected where the
/// simulation's ground truth says, from several head poses and in dim, warm light.
#[test]
fn the_fridge_label_pose_and_box_match_the_ground_truth() {
    let model = MarkerModel::new(&rovis_sim::fridge_label().unwrap()).unwrap();
    let geometry = fridge_geometry();
    let cases = [
        (0.0, 0.0, Illumination::OFFICE),
        (18.0, -10.0, Illumination::OFFICE),
        (-15.0, 12.0, Illumination::OFFICE),
        (
            8.0,
            5.0,
            Illumination {
                illuminance_lux: 40.0,
                color_temperature_k: 2800.0,
            },
        ),
    ];
    for (pan_deg, tilt_deg, illumination) in cases {
        let pose = PanTilt { pan_deg, tilt_deg };
        let mut camera =
            SyntheticStereoCamera::new(StereoRig::default(), illumination, pose, 3).unwrap();
        let frame = camera.render(1).unwrap();
        let truth = camera.container_truth().remove(0);
        let eye = &camera.calibration().left;
        let context = format!("pan {pan_deg}, tilt {tilt_deg}, {illumination:?}");

        let found = model
            .detect(&frame.left, None, &Cancel::never())
            .unwrap()
            .unwrap();
        for (corner, true_corner) in found.corners.iter().zip(truth.marker_corners_px) {
            let off = (corner - true_corner.unwrap()).norm();
            assert!(off < 1.0, "{context}: marker corner {off:.2} px off");
        }
        let measured = geometry.marker_pose(&model, &found, eye).unwrap();
        let position_error = (measured.translation - truth.marker.translation).norm();
        let angle_error = measured
            .rotation
            .angle_to(&truth.marker.rotation)
            .to_degrees();
        assert!(
            position_error < 0.006,
            "{context}: marker {position_error:.4} m off"
        );
        assert!(
            angle_error < 0.5,
            "{context}: marker turned {angle_error:.2}°"
        );
        assert!(measured.reprojection_rms_px < 0.5, "{context}");

        // The box's back face hangs on the marker's wall; its front face is 0.85 m nearer the
        // camera, where the marker's angular error (measured 0.05-0.2°) moves it most.
        let estimated = project_box(eye, &geometry.box_in_eye(&measured)).unwrap();
        let expected = project_box(eye, &truth.box_pose).unwrap();
        for (index, (corner, true_corner)) in
            estimated.corners.iter().zip(&expected.corners).enumerate()
        {
            let off = (corner.unwrap() - true_corner.unwrap()).norm();
            let allowed = if index < 4 { 12.0 } else { 1.0 };
            assert!(
                off < allowed,
                "{context}: box corner {index} {off:.1} px off"
            );
        }
        let (roi, true_roi) = (estimated.roi.unwrap(), expected.roi.unwrap());
        let sides = |rect: Rect| [rect.x, rect.y, rect.x + rect.width, rect.y + rect.height];
        for (side, true_side) in sides(roi).into_iter().zip(sides(true_roi)) {
            assert!(
                (side - true_side).abs() <= 4,
                "{context}: roi {roi:?}, truth {true_roi:?}"
            );
        }
    }
}
