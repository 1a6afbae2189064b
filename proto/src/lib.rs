//! The ROVIS wire contract.
//!
//! `rovis::v1` mirrors the protobuf package `rovis.v1`: prost message types, tonic client stubs
//! (and server stubs with the `server` feature), and serde implementations that follow the
//! proto3 canonical JSON mapping (camelCase names, enums as strings, 64-bit integers as strings,
//! timestamps as RFC 3339), so gRPC and HTTP/JSON users see the same names.

/// Generated code, one module per protobuf package.
pub mod rovis {
    /// Package `rovis.v1`: stable; fields are only ever added.
    #[allow(
        clippy::all,
        clippy::pedantic,
        missing_debug_implementations,
        unused_qualifications,
        rustdoc::invalid_html_tags
    )]
    pub mod v1 {
        include!(concat!(env!("OUT_DIR"), "/rovis.v1.rs"));
        include!(concat!(env!("OUT_DIR"), "/rovis.v1.serde.rs"));
    }
}

/// The encoded `FileDescriptorSet` of every rovis.v1 file and its imports, for gRPC reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/rovis_descriptor.bin"));

pub use pbjson_types::Timestamp;

pub mod guard;
pub mod shape;

#[cfg(test)]
mod tests {
    use super::rovis::v1::{Eye, EyeImage, Frame, Image, ImageEncoding};

    #[test]
    fn json_mapping_is_proto3_canonical() {
        let frame = Frame {
            camera_id: "bumblebee".into(),
            sequence: 7,
            images: vec![EyeImage {
                eye: Eye::Left as i32,
                image: Some(Image {
                    encoding: ImageEncoding::Png as i32,
                    width: 2,
                    height: 1,
                    data: vec![1, 2, 3],
                }),
            }],
            ..Default::default()
        };
        let json = serde_json::to_value(&frame).unwrap();
        assert_eq!(json["cameraId"], "bumblebee");
        // 64-bit integers are strings, enums are names, bytes are base64.
        assert_eq!(json["sequence"], "7");
        assert_eq!(json["images"][0]["eye"], "EYE_LEFT");
        assert_eq!(json["images"][0]["image"]["encoding"], "IMAGE_ENCODING_PNG");
        assert_eq!(json["images"][0]["image"]["data"], "AQID");
        let back: Frame = serde_json::from_value(json).unwrap();
        assert_eq!(back, frame);
    }

    #[test]
    fn json_rejects_unknown_fields() {
        let error = serde_json::from_str::<Image>(r#"{"width": 3, "colour": "red"}"#).unwrap_err();
        assert!(error.to_string().contains("colour"), "{error}");
    }
}
