//! VisionService: segmentation, the ROI, reconstruction, tracking, teaching.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::vision_service_client::VisionServiceClient;

rpcs! {
    vision: VisionServiceClient;

    /// ROVIS segmentation and recognition in a region of interest.
    unary segment_and_recognize(request: pb::SegmentAndRecognizeRequest)
        -> pb::SegmentAndRecognizeResponse;
    /// 3D objects from a stereo pair.
    unary reconstruct(request: pb::ReconstructRequest) -> pb::ReconstructResponse;
    /// A region of interest from a click on the image.
    unary define_roi(request: pb::DefineRoiRequest) -> pb::DefineRoiResponse;
    /// The closed loop over a camera stream: one message per processed frame.
    stream track_segmentation(request: pb::TrackSegmentationRequest)
        -> pb::TrackSegmentationResponse;
    /// Adds (and persists) a reference example of an object class.
    unary teach_object_class(request: pb::TeachObjectClassRequest)
        -> pb::TeachObjectClassResponse;
    unary list_object_examples() -> pb::ListObjectExamplesResponse
        = pb::ListObjectExamplesRequest {};
    unary forget_object_example(id: u64) -> pb::ForgetObjectExampleResponse
        = pb::ForgetObjectExampleRequest { id };
}
