//! The one shape of a wrapper: every call of a proto service is a method of [`RovisClient`]
//! that sends its message with the connection's token and deadline and answers the message,
//! or, for a server stream, the stream without an overall deadline (a stream runs as long as
//! its work does; the server and the request's own limits bound it).
//!
//! ```text
//! rpcs! {
//!     vision: VisionServiceClient;
//!     /// ROVIS segmentation and recognition in a region of interest.
//!     unary segment_and_recognize(request: pb::SegmentAndRecognizeRequest) -> pb::SegmentAndRecognizeResponse;
//!     unary forget_object_example(id: u64) -> pb::ForgetObjectExampleResponse
//!         = pb::ForgetObjectExampleRequest { id };
//!     stream track_segmentation(request: pb::TrackSegmentationRequest) -> pb::TrackSegmentationResponse;
//! }
//! ```
//!
//! A call with one argument and no `= message` sends that argument; otherwise the message is
//! built from the arguments by the expression after `=`. The service's name (`vision`) becomes
//! a private method giving its generated client with the message limits set.
//!
//! [`RovisClient`]: crate::RovisClient

macro_rules! rpcs {
    (
        $service:ident: $client:ident;
        $(
            $(#[$doc:meta])*
            $kind:ident $name:ident($($argument:ident: $type:ty),*) -> $answer:ty $(= $message:expr)?;
        )*
    ) => {
        impl $crate::RovisClient {
            fn $service(&self) -> $client<tonic::transport::Channel> {
                $client::new(self.channel.clone())
                    .max_decoding_message_size($crate::MAX_MESSAGE_BYTES)
                    .max_encoding_message_size($crate::MAX_MESSAGE_BYTES)
            }

            $(
                $(#[$doc])*
                pub async fn $name(
                    &self,
                    $($argument: $type),*
                ) -> Result<rpcs!(@answer $kind $answer), $crate::ClientError> {
                    let message = rpcs!(@message [$($argument)*] $($message)?);
                    rpcs!(@call $kind self, $service, $name, message)
                }
            )*
        }
    };

    (@message [$request:ident]) => { $request };
    (@message [$($argument:ident)*] $message:expr) => { $message };

    (@answer unary $answer:ty) => { $answer };
    (@answer stream $answer:ty) => { tonic::Streaming<$answer> };

    (@call unary $self:ident, $service:ident, $name:ident, $message:ident) => {
        Ok($self.$service().$name($self.request($message)).await?.into_inner())
    };
    (@call stream $self:ident, $service:ident, $name:ident, $message:ident) => {{
        let mut request = $self.request($message);
        request.metadata_mut().remove("grpc-timeout");
        Ok($self.$service().$name(request).await?.into_inner())
    }};
}
