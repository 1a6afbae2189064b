//! What the wire contract says about a request: which gRPC paths exist (only they get a metric
//! label of their own, read once from the descriptor sets rovisd registers), and which bodies
//! may be large (only a message that can carry images gets the message limit; the shapes come
//! from `rovis_proto::shape`, which the gRPC codec uses for the same decision).

use std::collections::HashSet;
use std::sync::OnceLock;

use prost::Message as _;
use prost_types::FileDescriptorSet;

/// The body limit of a request that carries no image, over gRPC and HTTP alike.
pub use rovis_proto::guard::SMALL_REQUEST_BYTES;

/// `/package.Service/Method` of every method served: rovis.v1, health and both reflection
/// versions.
fn methods() -> &'static HashSet<String> {
    static METHODS: OnceLock<HashSet<String>> = OnceLock::new();
    METHODS.get_or_init(|| {
        [
            rovis_proto::FILE_DESCRIPTOR_SET,
            tonic_health::pb::FILE_DESCRIPTOR_SET,
            tonic_reflection::pb::v1::FILE_DESCRIPTOR_SET,
            tonic_reflection::pb::v1alpha::FILE_DESCRIPTOR_SET,
        ]
        .into_iter()
        .filter_map(|encoded| FileDescriptorSet::decode(encoded).ok())
        .flat_map(|set| set.file)
        .flat_map(|file| {
            let package = file.package().to_owned();
            file.service.into_iter().flat_map(move |service| {
                let prefix = format!("/{package}.{}/", service.name());
                service
                    .method
                    .into_iter()
                    .map(move |method| format!("{prefix}{}", method.name()))
            })
        })
        .collect()
    })
}

/// Whether rovisd serves this gRPC path.
pub fn is_method(path: &str) -> bool {
    methods().contains(path)
}

/// The body limit of a request of this message (fully qualified): the configured message
/// limit when it can carry images, [`SMALL_REQUEST_BYTES`] otherwise.
pub fn request_limit(message: &str, max_message_bytes: usize) -> usize {
    if rovis_proto::shape::carries_bytes(message) {
        max_message_bytes
    } else {
        SMALL_REQUEST_BYTES.min(max_message_bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn served_methods_are_known_and_small_requests_get_the_small_limit() {
        assert!(is_method("/rovis.v1.CameraService/GetFrame"));
        assert!(is_method("/grpc.health.v1.Health/Check"));
        assert!(!is_method("/rovis.v1.CameraService/GetFrames"));
        assert_eq!(
            request_limit("rovis.v1.PanTiltPose", 64 << 20),
            SMALL_REQUEST_BYTES
        );
        assert_eq!(request_limit("rovis.v1.InspectRequest", 64 << 20), 64 << 20);
    }
}
