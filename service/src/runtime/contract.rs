//! What the wire contract says about a request, read once from the descriptor sets rovisd
//! registers: which gRPC paths exist (only they get a metric label of their own), and which
//! messages can carry image bytes (only their requests get the large body limit).

use std::collections::{HashMap, HashSet};
use std::sync::OnceLock;

use prost::Message as _;
use prost_types::field_descriptor_proto::Type;
use prost_types::{DescriptorProto, FileDescriptorSet};

/// The body limit of a request that carries no image (a pose, a task name, a document): far
/// above any real one, far below what a parser can be made to inflate into gigabytes.
pub const SMALL_REQUEST_BYTES: usize = 256 * 1024;

/// The contract as the descriptor sets describe it.
#[derive(Debug, Default)]
pub struct Contract {
    /// `/package.Service/Method` of every method served.
    methods: HashSet<String>,
    /// Fully qualified message name (`rovis.v1.Frame`) to its fields' types: a bytes field, or
    /// the message type of a message field.
    messages: HashMap<String, Vec<FieldKind>>,
}

#[derive(Debug, Clone)]
enum FieldKind {
    Bytes,
    Message(String),
    Other,
}

/// The one contract of this build (the rovis.v1 files, health and both reflection versions).
pub fn contract() -> &'static Contract {
    static CONTRACT: OnceLock<Contract> = OnceLock::new();
    CONTRACT.get_or_init(|| {
        Contract::from_sets(&[
            rovis_proto::FILE_DESCRIPTOR_SET,
            tonic_health::pb::FILE_DESCRIPTOR_SET,
            tonic_reflection::pb::v1::FILE_DESCRIPTOR_SET,
            tonic_reflection::pb::v1alpha::FILE_DESCRIPTOR_SET,
        ])
    })
}

impl Contract {
    fn from_sets(encoded: &[&[u8]]) -> Self {
        let mut contract = Contract::default();
        for set in encoded
            .iter()
            .filter_map(|bytes| FileDescriptorSet::decode(*bytes).ok())
        {
            for file in set.file {
                let package = file.package().to_owned();
                for service in &file.service {
                    for method in &service.method {
                        contract.methods.insert(format!(
                            "/{package}.{}/{}",
                            service.name(),
                            method.name()
                        ));
                    }
                }
                for message in &file.message_type {
                    contract.add_message(&package, message);
                }
            }
        }
        contract
    }

    fn add_message(&mut self, scope: &str, message: &DescriptorProto) {
        let name = format!("{scope}.{}", message.name());
        let fields = message
            .field
            .iter()
            .map(|field| match field.r#type() {
                Type::Bytes => FieldKind::Bytes,
                Type::Message => {
                    FieldKind::Message(field.type_name().trim_start_matches('.').to_owned())
                }
                _ => FieldKind::Other,
            })
            .collect();
        for nested in &message.nested_type {
            self.add_message(&name, nested);
        }
        self.messages.insert(name, fields);
    }

    /// Whether rovisd serves this gRPC path.
    pub fn is_method(&self, path: &str) -> bool {
        self.methods.contains(path)
    }

    /// Whether a message of this type (fully qualified, e.g. `rovis.v1.InspectRequest`) can
    /// carry bytes: a bytes field in it or in any message it contains.
    pub fn carries_bytes(&self, message: &str) -> bool {
        let mut seen = HashSet::new();
        let mut pending = vec![message.to_owned()];
        while let Some(name) = pending.pop() {
            if !seen.insert(name.clone()) {
                continue;
            }
            for field in self.messages.get(&name).into_iter().flatten() {
                match field {
                    FieldKind::Bytes => return true,
                    FieldKind::Message(inner) => pending.push(inner.clone()),
                    FieldKind::Other => {}
                }
            }
        }
        false
    }

    /// The body limit of a request of this message: the configured message limit when it can
    /// carry images, [`SMALL_REQUEST_BYTES`] otherwise.
    pub fn request_limit(&self, message: &str, max_message_bytes: usize) -> usize {
        if self.carries_bytes(message) {
            max_message_bytes
        } else {
            SMALL_REQUEST_BYTES.min(max_message_bytes)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_carrying_requests_are_told_from_the_others() {
        let contract = contract();
        for carries in [
            "rovis.v1.SegmentAndRecognizeRequest",
            "rovis.v1.CalibrateRequest",
            "rovis.v1.InspectRequest",
            "rovis.v1.CreateTemplateRequest",
            "rovis.v1.Frame",
        ] {
            assert!(contract.carries_bytes(carries), "{carries}");
        }
        for small in [
            "rovis.v1.PanTiltPose",
            "rovis.v1.TriggerRequest",
            "rovis.v1.ListCamerasRequest",
            "rovis.v1.CenterContainerRequest",
        ] {
            assert!(!contract.carries_bytes(small), "{small}");
            assert_eq!(contract.request_limit(small, 64 << 20), SMALL_REQUEST_BYTES);
        }
        assert!(!contract.carries_bytes("rovis.v1.NoSuchMessage"));
        assert!(contract.is_method("/rovis.v1.CameraService/GetFrame"));
        assert!(!contract.is_method("/rovis.v1.CameraService/GetFrames"));
    }
}
