//! The shape of every contract message, read once from the descriptor set: which fields are
//! messages, bytes or packed scalars. It answers two questions about a request before prost
//! builds it: can this message carry images (and so deserve a large size limit), and how many
//! values does this encoded message hold (so a few bytes on the wire cannot become gigabytes
//! of structs).

use std::collections::{HashMap, HashSet};
use std::sync::OnceLock;

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FileDescriptorSet};

/// How one field is laid out on the wire, as far as counting values needs.
#[derive(Debug, Clone)]
enum Field {
    /// A nested message, by fully qualified name (`rovis.v1.Image`).
    Message(String),
    Bytes,
    /// A repeated number, packed: at most this many values per byte of its length.
    Packed {
        values_per_byte: f64,
    },
    Other,
}

#[derive(Debug, Default)]
struct Shapes {
    /// Fully qualified message name to its fields by number.
    messages: HashMap<String, HashMap<u32, Field>>,
}

fn shapes() -> &'static Shapes {
    static SHAPES: OnceLock<Shapes> = OnceLock::new();
    SHAPES.get_or_init(|| {
        let mut shapes = Shapes::default();
        if let Ok(set) = FileDescriptorSet::decode(crate::FILE_DESCRIPTOR_SET) {
            for file in set.file {
                for message in &file.message_type {
                    shapes.add(file.package(), message);
                }
            }
        }
        shapes
    })
}

impl Shapes {
    fn add(&mut self, scope: &str, message: &DescriptorProto) {
        let name = format!("{scope}.{}", message.name());
        let fields = message
            .field
            .iter()
            .map(|field| {
                let repeated = field.label() == Label::Repeated;
                let kind = match field.r#type() {
                    Type::Message => {
                        Field::Message(field.type_name().trim_start_matches('.').to_owned())
                    }
                    Type::Bytes => Field::Bytes,
                    Type::Double | Type::Fixed64 | Type::Sfixed64 if repeated => Field::Packed {
                        values_per_byte: 1.0 / 8.0,
                    },
                    Type::Float | Type::Fixed32 | Type::Sfixed32 if repeated => Field::Packed {
                        values_per_byte: 1.0 / 4.0,
                    },
                    Type::String => Field::Other,
                    _ if repeated => Field::Packed {
                        values_per_byte: 1.0,
                    },
                    _ => Field::Other,
                };
                (field.number() as u32, kind)
            })
            .collect();
        for nested in &message.nested_type {
            self.add(&name, nested);
        }
        self.messages.insert(name, fields);
    }
}

/// Whether a message of this type (fully qualified, e.g. `rovis.v1.InspectRequest`) can carry
/// bytes: a bytes field in it or in any message it contains.
pub fn carries_bytes(message: &str) -> bool {
    let shapes = shapes();
    let mut seen = HashSet::new();
    let mut pending = vec![message.to_owned()];
    while let Some(name) = pending.pop() {
        if !seen.insert(name.clone()) {
            continue;
        }
        for field in shapes
            .messages
            .get(&name)
            .into_iter()
            .flat_map(HashMap::values)
        {
            match field {
                Field::Bytes => return true,
                Field::Message(inner) => pending.push(inner.clone()),
                Field::Packed { .. } | Field::Other => {}
            }
        }
    }
    false
}

/// Deepest nesting walked; prost's own recursion limit is 100.
const MAX_DEPTH: u32 = 100;

/// An upper bound of the values prost would build from `encoded`, a message of type
/// `message`: every field occurrence at every depth, and every number of a packed field. The
/// walk stops once `budget` is passed (returning more than it) or where the encoding is
/// malformed (prost then says why).
pub fn count_values(message: &str, encoded: &[u8], budget: usize) -> usize {
    let mut count = 0;
    walk(shapes(), message, encoded, budget, &mut count, 0);
    count
}

fn walk(
    shapes: &Shapes,
    message: &str,
    mut bytes: &[u8],
    budget: usize,
    count: &mut usize,
    depth: u32,
) {
    let fields = shapes.messages.get(message);
    while !bytes.is_empty() && *count <= budget && depth <= MAX_DEPTH {
        let Some(key) = varint(&mut bytes) else {
            return;
        };
        *count += 1;
        let number = (key >> 3) as u32;
        match key & 7 {
            0 => {
                if varint(&mut bytes).is_none() {
                    return;
                }
            }
            1 => bytes = bytes.get(8..).unwrap_or_default(),
            5 => bytes = bytes.get(4..).unwrap_or_default(),
            2 => {
                let Some(length) = varint(&mut bytes) else {
                    return;
                };
                let Some(inner) = usize::try_from(length)
                    .ok()
                    .and_then(|length| bytes.get(..length))
                else {
                    return;
                };
                bytes = &bytes[inner.len()..];
                match fields.and_then(|fields| fields.get(&number)) {
                    Some(Field::Message(name)) => {
                        walk(shapes, name, inner, budget, count, depth + 1)
                    }
                    Some(Field::Packed { values_per_byte }) => {
                        *count += (inner.len() as f64 * values_per_byte).ceil() as usize;
                    }
                    _ => {}
                }
            }
            _ => return,
        }
    }
}

/// Reads a base-128 varint, advancing `bytes`; `None` when it is cut off or too long.
fn varint(bytes: &mut &[u8]) -> Option<u64> {
    let mut value = 0u64;
    for (index, byte) in bytes.iter().enumerate().take(10) {
        value |= u64::from(byte & 0x7F) << (7 * index);
        if byte & 0x80 == 0 {
            *bytes = &bytes[index + 1..];
            return Some(value);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use prost::Message as _;

    use super::*;
    use crate::rovis::v1 as pb;

    /// The codec guards what is named `…Request` (what a server decodes); a method taking
    /// another message would go unguarded, so the contract keeps the naming rule.
    #[test]
    fn every_method_takes_a_message_named_request_and_answers_none() {
        let set = FileDescriptorSet::decode(crate::FILE_DESCRIPTOR_SET).unwrap();
        let methods: Vec<_> = set
            .file
            .iter()
            .flat_map(|file| &file.service)
            .flat_map(|service| &service.method)
            .collect();
        assert!(methods.len() > 30, "{} methods", methods.len());
        for method in methods {
            assert!(method.input_type().ends_with("Request"), "{method:?}");
            assert!(!method.output_type().ends_with("Request"), "{method:?}");
        }
    }

    #[test]
    fn image_carrying_messages_are_told_from_the_others() {
        for carries in [
            "rovis.v1.CalibrateRequest",
            "rovis.v1.InspectRequest",
            "rovis.v1.Frame",
        ] {
            assert!(carries_bytes(carries), "{carries}");
        }
        for small in [
            "rovis.v1.PanTiltPose",
            "rovis.v1.TriggerRequest",
            "rovis.v1.NoSuch",
        ] {
            assert!(!carries_bytes(small), "{small}");
        }
    }

    #[test]
    fn values_are_counted_at_every_depth_and_in_packed_fields() {
        let request = pb::CalibrateRequest {
            pairs: vec![pb::StereoImagePair::default(); 1000],
            ..Default::default()
        };
        let encoded = request.encode_to_vec();
        assert_eq!(encoded.len(), 2000, "two bytes an empty pair");
        assert_eq!(
            count_values("rovis.v1.CalibrateRequest", &encoded, usize::MAX),
            1000
        );
        let nested = pb::CalibrateRequest {
            pairs: vec![pb::StereoImagePair {
                name: "01".into(),
                left: Some(pb::Image::default()),
                right: None,
            }],
            ..Default::default()
        };
        // The pair, its name, its left image (empty: no fields of its own).
        assert_eq!(
            count_values(
                "rovis.v1.CalibrateRequest",
                &nested.encode_to_vec(),
                usize::MAX
            ),
            3
        );
        // The budget stops the walk early.
        assert!(count_values("rovis.v1.CalibrateRequest", &encoded, 10) <= 12);
        // Malformed input is left to prost.
        assert_eq!(
            count_values("rovis.v1.CalibrateRequest", &[0x0A, 0xFF], usize::MAX),
            1
        );
    }
}
