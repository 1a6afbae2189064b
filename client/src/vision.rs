//! VisionService: segmentation, the ROI, reconstruction, tracking, teaching.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::vision_service_client::VisionServiceClient;
use tonic::transport::Channel;

use crate::{ClientError, MAX_MESSAGE_BYTES, RovisClient};

impl RovisClient {
    fn vision(&self) -> VisionServiceClient<Channel> {
        VisionServiceClient::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    /// ROVIS segmentation and recognition in a region of interest.
    pub async fn segment_and_recognize(
        &self,
        request: pb::SegmentAndRecognizeRequest,
    ) -> Result<pb::SegmentAndRecognizeResponse, ClientError> {
        Ok(self
            .vision()
            .segment_and_recognize(self.request(request))
            .await?
            .into_inner())
    }

    /// 3D objects from a stereo pair.
    pub async fn reconstruct(
        &self,
        request: pb::ReconstructRequest,
    ) -> Result<pb::ReconstructResponse, ClientError> {
        Ok(self
            .vision()
            .reconstruct(self.request(request))
            .await?
            .into_inner())
    }

    /// A region of interest from a click on the image.
    pub async fn define_roi(
        &self,
        request: pb::DefineRoiRequest,
    ) -> Result<pb::DefineRoiResponse, ClientError> {
        Ok(self
            .vision()
            .define_roi(self.request(request))
            .await?
            .into_inner())
    }

    /// The closed loop over a camera stream: one message per processed frame; no overall
    /// deadline.
    pub async fn track_segmentation(
        &self,
        request: pb::TrackSegmentationRequest,
    ) -> Result<tonic::Streaming<pb::TrackSegmentationResponse>, ClientError> {
        let mut request = self.request(request);
        request.metadata_mut().remove("grpc-timeout");
        Ok(self
            .vision()
            .track_segmentation(request)
            .await?
            .into_inner())
    }

    /// Adds (and persists) a reference example of an object class.
    pub async fn teach_object_class(
        &self,
        request: pb::TeachObjectClassRequest,
    ) -> Result<pb::TeachObjectClassResponse, ClientError> {
        Ok(self
            .vision()
            .teach_object_class(self.request(request))
            .await?
            .into_inner())
    }

    pub async fn list_object_examples(
        &self,
    ) -> Result<pb::ListObjectExamplesResponse, ClientError> {
        Ok(self
            .vision()
            .list_object_examples(self.request(pb::ListObjectExamplesRequest {}))
            .await?
            .into_inner())
    }

    pub async fn forget_object_example(
        &self,
        id: u64,
    ) -> Result<pb::ForgetObjectExampleResponse, ClientError> {
        Ok(self
            .vision()
            .forget_object_example(self.request(pb::ForgetObjectExampleRequest { id }))
            .await?
            .into_inner())
    }
}
