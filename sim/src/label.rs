//! The printed label on the synthetic fridge's back wall: the model image of the `fridge`
//! container, and its geometry.
//!
//! The label is drawn, not loaded, so the crate carries no binary assets: a fixed seed places
//! coloured shapes of several sizes (corners and blobs at every scale, which SIFT needs when the
//! label is seen small and at an angle) and some text on a light card with a dark border.

use nalgebra::Vector3;
use opencv::core::{CV_8UC3, CV_32FC3, Mat, Point, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use super::texture::draw_random_shapes;
use rovis_vision::VisionError;
use rovis_vision::container::ContainerGeometry;
use rovis_vision::container::box_roi::BoxPose;

/// The label image's size in pixels and its printed size in metres (about 1.4 px per mm).
pub const LABEL_WIDTH_PX: i32 = 600;
pub const LABEL_HEIGHT_PX: i32 = 400;
pub const LABEL_WIDTH_M: f64 = 0.42;
pub const LABEL_HEIGHT_M: f64 = 0.28;
const SEED: u64 = 0x4652_4945_4e44;
const SHAPES: usize = 90;

/// The label as the model image a user would register (8-bit BGR).
pub fn fridge_label() -> Result<Mat, VisionError> {
    let mut label = Mat::new_rows_cols_with_default(
        LABEL_HEIGHT_PX,
        LABEL_WIDTH_PX,
        CV_8UC3,
        Scalar::new(222.0, 230.0, 236.0, 0.0),
    )?;
    draw_random_shapes(&mut label, SHAPES, 10..70, SEED)?;
    for (text, origin, scale) in [
        ("FRIEND", Point::new(40, 120), 3.2),
        ("ROVIS 7", Point::new(300, 330), 2.0),
        ("drinks", Point::new(60, 300), 1.4),
    ] {
        imgproc::put_text(
            &mut label,
            text,
            origin,
            imgproc::FONT_HERSHEY_DUPLEX,
            scale,
            Scalar::new(30.0, 20.0, 10.0, 0.0),
            5,
            imgproc::LINE_AA,
            false,
        )?;
    }
    imgproc::rectangle_points(
        &mut label,
        Point::new(0, 0),
        Point::new(LABEL_WIDTH_PX - 1, LABEL_HEIGHT_PX - 1),
        Scalar::new(20.0, 20.0, 20.0, 0.0),
        12,
        imgproc::LINE_8,
        0,
    )?;
    Ok(label)
}

/// The `fridge` container: the label's size, and the fridge's cavity (where the drinks are)
/// relative to the label on its back wall. Must agree with [`super::scene::friend_fridge`].
pub fn fridge_geometry() -> ContainerGeometry {
    let cavity_center = Vector3::new(
        0.0,
        (super::scene::CEILING_Y + super::scene::FLOOR_Y) / 2.0,
        (super::scene::FRONT_Z + super::scene::BACK_Z) / 2.0,
    );
    ContainerGeometry {
        marker_width_m: LABEL_WIDTH_M,
        marker_height_m: LABEL_HEIGHT_M,
        box_in_marker: BoxPose {
            // The label's axes are the head frame's, so the offset is a plain difference.
            center_m: cavity_center - super::scene::LABEL_CENTER,
            rotation: Vector3::zeros(),
            size_m: Vector3::new(
                2.0 * super::scene::HALF_WIDTH,
                super::scene::FLOOR_Y - super::scene::CEILING_Y,
                super::scene::BACK_Z - super::scene::FRONT_Z,
            ),
        },
    }
}

/// The label as linear reflectance for the renderer (the inverse of the sensor's gamma),
/// kept between 4% and 85% like printed matter.
pub(crate) fn reflectance_texture(label: &Mat) -> Result<Mat, VisionError> {
    let mut normalised = Mat::default();
    label.convert_to(&mut normalised, CV_32FC3, 1.0 / 255.0, 0.0)?;
    let mut linear = Mat::default();
    opencv::core::pow(&normalised, 2.2, &mut linear)?;
    let mut printed = Mat::default();
    linear.convert_to(&mut printed, CV_32FC3, 0.81, 0.04)?;
    Ok(printed)
}
