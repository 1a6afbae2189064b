//! The one place where protobuf messages and domain types meet, one file per proto file
//! (camera.proto's hand-eye messages in `hand_eye.rs`).
//! Inbound conversions validate and name the offending field; outbound ones never fail. Every
//! conversion is reachable as `convert::name`, whichever file holds it.

mod audit;
mod camera;
mod common;
mod container;
mod hand_eye;
mod inspection;
mod scene;
#[cfg(feature = "sim")]
mod simulation;
mod vision;

pub use audit::*;
pub use camera::*;
pub use common::*;
pub use container::*;
pub use hand_eye::*;
pub use inspection::*;
pub use scene::*;
#[cfg(feature = "sim")]
pub use simulation::*;
pub use vision::*;

#[cfg(test)]
mod tests {
    use super::*;
    use rovis_vision::encoding::ImageFormat;
    use rovis_vision::stereo::camera_model::PinholeIntrinsics;

    use crate::error::ServiceError;

    #[test]
    fn matrices_go_out_row_major() {
        let eye = PinholeIntrinsics {
            width: 10,
            height: 8,
            fx: 5.0,
            fy: 6.0,
            cx: 4.5,
            cy: 3.5,
            distortion: vec![],
        };
        assert_eq!(
            intrinsics(&eye).camera_matrix,
            vec![5.0, 0.0, 4.5, 0.0, 6.0, 3.5, 0.0, 0.0, 1.0]
        );
    }

    #[test]
    fn bad_enum_values_and_qualities_name_the_field() {
        let ServiceError::InvalidArgument { violations } = eye_selection(7, "eye").unwrap_err()
        else {
            panic!()
        };
        assert_eq!(violations[0].field, "eye");
        let ServiceError::InvalidArgument { violations } = image_format(1, 101).unwrap_err() else {
            panic!()
        };
        assert_eq!(violations[0].field, "jpeg_quality");
        assert_eq!(image_format(0, 0).unwrap(), ImageFormat::Png);
        assert_eq!(
            image_format(2, 0).unwrap(),
            ImageFormat::Jpeg { quality: 90 }
        );
    }
}
