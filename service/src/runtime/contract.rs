//! What the wire contract says about a request: which gRPC paths exist (only they get a metric
//! label of their own, read once from the descriptor sets rovisd registers), and which bodies
//! may be large (the gRPC codec's rule, `rovis_proto::guard::size_limit`, used for HTTP too).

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

/// The body limit of a request of this message, as the gRPC codec applies it.
pub use rovis_proto::guard::size_limit as request_limit;

/// The rovis.v1 methods served, for tests that call every one.
#[cfg(test)]
pub fn contract_methods() -> impl Iterator<Item = &'static str> {
    methods()
        .iter()
        .map(String::as_str)
        .filter(|path| path.starts_with("/rovis.v1."))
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
