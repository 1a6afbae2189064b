//! The HTTP operations of VisionService (`mod.rs` joins every table).

use super::*;
use crate::http::vision;

pub(super) fn operations() -> Vec<Operation> {
    vec![
        operation(
            Post,
            "/v1/segment",
            As("SegmentAndRecognize"),
            "SegmentAndRecognize",
            Some(Message("SegmentAndRecognizeRequest")),
            Message("SegmentAndRecognizeResponse"),
            post(vision::segment),
        ),
        operation(
            Post,
            "/v1/roi",
            As("DefineRoi"),
            "DefineRoi: from a click, a container of the World Model or a 3D box",
            Some(Message("DefineRoiRequest")),
            Message("DefineRoiResponse"),
            post(vision::define_roi),
        ),
        operation(
            Post,
            "/v1/reconstruct",
            As("Reconstruct"),
            "Reconstruct: 3D positions from a stereo camera or an uploaded pair",
            Some(Message("ReconstructRequest")),
            Message("ReconstructResponse"),
            post(vision::reconstruct),
        ),
        operation(
            Post,
            "/v1/track",
            As("TrackSegmentation"),
            "TrackSegmentation as Server-Sent Events: a `frame` event per processed frame (TrackSegmentationResponse), an `error` event on failure",
            Some(Message("TrackSegmentationRequest")),
            Media("text/event-stream"),
            post(vision::track),
        ),
        operation(
            Get,
            "/v1/object-examples",
            As("ListObjectExamples"),
            "ListObjectExamples",
            None,
            Message("ListObjectExamplesResponse"),
            get(vision::list_examples),
        ),
        operation(
            Post,
            "/v1/object-examples",
            As("TeachObjectClass"),
            "TeachObjectClass",
            Some(Message("TeachObjectClassRequest")),
            Message("TeachObjectClassResponse"),
            post(vision::teach),
        ),
        operation(
            Delete,
            "/v1/object-examples/{id}",
            As("ForgetObjectExample"),
            "ForgetObjectExample",
            None,
            Message("ForgetObjectExampleResponse"),
            delete(vision::forget_example),
        ),
    ]
}
