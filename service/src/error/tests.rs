//! The one mapping of errors to gRPC, HTTP and OPC UA statuses, and what clients read.

use super::*;

#[test]
fn invalid_arguments_carry_field_violations() {
    let status = ServiceError::invalid("pose.pan_deg", "must be within -60..60").to_status();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    let bad_request = status.get_details_bad_request().unwrap();
    assert_eq!(bad_request.field_violations[0].field, "pose.pan_deg");
}

/// The first violation's field of an INVALID_ARGUMENT error.
fn violated_field(error: ServiceError) -> String {
    let ServiceError::InvalidArgument { violations } = error else {
        panic!("not an invalid argument: {error:?}")
    };
    violations[0].field.clone()
}

#[test]
fn vision_refusals_name_the_request_field_they_came_from() {
    let out_of_range = || VisionError::ParameterOutOfRange {
        name: "illuminance_lux",
        value: 1e9,
        allowed: "1..100000".into(),
    };
    let unsupported = || VisionError::UnsupportedImage {
        reason: "16-bit images are not supported".into(),
    };
    // One field's value: parameters nest under it, and so does an image refusal.
    assert_eq!(
        violated_field(ServiceError::from_vision(out_of_range(), "illumination")),
        "illumination.illuminance_lux"
    );
    assert_eq!(
        violated_field(ServiceError::from_vision(unsupported(), "source")),
        "source"
    );
    // A pipeline's top-level parameters keep their names; its image is named apart.
    assert_eq!(
        violated_field(ServiceError::from_vision_params(out_of_range(), "source")),
        "illuminance_lux"
    );
    assert_eq!(
        violated_field(ServiceError::from_vision_params(unsupported(), "uploaded")),
        "uploaded"
    );
    // The server's own data failing is not the client's doing.
    let failure = ServiceError::vision_failure(unsupported(), "drawing the overlay");
    assert_eq!(failure.to_status().code(), tonic::Code::Internal);
}

#[test]
fn internal_errors_hide_their_cause() {
    let status = ServiceError::Internal("segfault in libfoo at 0xdead".into()).to_status();
    assert_eq!(status.code(), tonic::Code::Internal);
    assert!(!status.message().contains("libfoo"));
}

#[test]
fn both_protocols_agree_on_every_class() {
    let classes = [
        (ErrorCode::InvalidArgument, 400),
        (ErrorCode::NotFound, 404),
        (ErrorCode::AlreadyExists, 409),
        (ErrorCode::FailedPrecondition, 409),
        (ErrorCode::Unavailable, 503),
        (ErrorCode::ResourceExhausted, 503),
        (ErrorCode::DeadlineExceeded, 504),
        (ErrorCode::Unauthenticated, 401),
        (ErrorCode::PermissionDenied, 403),
        (ErrorCode::Internal, 500),
    ];
    for (class, http) in classes {
        assert_eq!(class.http_status().as_u16(), http, "{class:?}");
        assert_eq!(format!("{:?}", class), format!("{:?}", class.grpc_code()));
        assert_eq!(
            class.name().replace('_', "").to_lowercase(),
            format!("{class:?}").to_lowercase()
        );
    }
}
