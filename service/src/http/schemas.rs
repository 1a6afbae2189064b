//! JSON Schemas of the rovis.v1 messages for the OpenAPI description, written from the
//! contract's own descriptor set (the one gRPC reflection serves), so every field, type and
//! comment of the .proto files shows up in `/v1/openapi.json` without a second copy to keep.
//! The schemas follow the proto3 JSON mapping the HTTP routes speak: lowerCamelCase names,
//! enums as their value names, 64-bit integers as strings, bytes as base64, timestamps as
//! RFC 3339.

use std::collections::{BTreeMap, BTreeSet};

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, EnumDescriptorProto, FieldDescriptorProto, FileDescriptorSet};
use serde_json::{Map, Value, json};

/// The package whose types become named schemas; other packages' types are written inline.
const PACKAGE: &str = "rovis.v1";

/// Field numbers of `FileDescriptorProto.message_type`, `DescriptorProto.field`,
/// `DescriptorProto.nested_type` and `FileDescriptorProto.enum_type` / `DescriptorProto.enum_type`
/// in `SourceCodeInfo` paths.
const FILE_MESSAGES: i32 = 4;
const FILE_ENUMS: i32 = 5;
const MESSAGE_FIELDS: i32 = 2;
const MESSAGE_NESTED: i32 = 3;
const MESSAGE_ENUMS: i32 = 4;

/// A message or enum of the contract with its comment.
enum Definition<'a> {
    Message {
        descriptor: &'a DescriptorProto,
        comment: String,
        field_comments: Vec<String>,
    },
    Enum {
        descriptor: &'a EnumDescriptorProto,
        comment: String,
    },
}

/// Every message and enum of the descriptor set, by full name without the leading dot.
struct Contract<'a> {
    definitions: BTreeMap<String, Definition<'a>>,
}

/// A `map<K, V>` field's generated entry message, not a message of its own.
fn is_map_entry(descriptor: &DescriptorProto) -> bool {
    descriptor
        .options
        .as_ref()
        .is_some_and(|options| options.map_entry())
}

fn comment_at(comments: &BTreeMap<Vec<i32>, String>, path: &[i32]) -> String {
    comments.get(path).cloned().unwrap_or_default()
}

impl<'a> Contract<'a> {
    fn new(set: &'a FileDescriptorSet) -> Self {
        let mut definitions = BTreeMap::new();
        for file in &set.file {
            let comments: BTreeMap<Vec<i32>, String> = file
                .source_code_info
                .iter()
                .flat_map(|info| &info.location)
                .filter_map(|location| {
                    let text = location.leading_comments.as_deref()?.trim();
                    (!text.is_empty()).then(|| {
                        let joined: Vec<&str> = text.lines().map(str::trim).collect();
                        (location.path.clone(), joined.join(" "))
                    })
                })
                .collect();
            let package = file.package();
            for (index, message) in file.message_type.iter().enumerate() {
                add_message(
                    &mut definitions,
                    &comments,
                    package,
                    message,
                    vec![FILE_MESSAGES, index as i32],
                );
            }
            for (index, descriptor) in file.enum_type.iter().enumerate() {
                definitions.insert(
                    format!("{package}.{}", descriptor.name()),
                    Definition::Enum {
                        descriptor,
                        comment: comment_at(&comments, &[FILE_ENUMS, index as i32]),
                    },
                );
            }
        }
        Self { definitions }
    }

    /// The schema of one definition; `refer` collects the contract types it refers to.
    fn schema(&self, full_name: &str, refer: &mut BTreeSet<String>) -> Option<Value> {
        match self.definitions.get(full_name)? {
            Definition::Enum {
                descriptor,
                comment,
            } => {
                let values: Vec<&str> = descriptor.value.iter().map(|value| value.name()).collect();
                Some(json!({"type": "string", "enum": values, "description": comment}))
            }
            Definition::Message {
                descriptor,
                comment,
                field_comments,
            } => {
                if is_map_entry(descriptor) {
                    return None;
                }
                let mut properties = Map::new();
                for (field, field_comment) in descriptor.field.iter().zip(field_comments) {
                    let mut schema = self.field_schema(field, refer);
                    let mut description = field_comment.clone();
                    if let Some(oneof) = field
                        .oneof_index
                        .filter(|_| !field.proto3_optional())
                        .and_then(|index| descriptor.oneof_decl.get(index as usize))
                    {
                        let members: Vec<String> = descriptor
                            .field
                            .iter()
                            .filter(|other| other.oneof_index == field.oneof_index)
                            .map(|other| other.json_name().to_owned())
                            .collect();
                        description = format!(
                            "{description} (oneof {}: give at most one of {})",
                            oneof.name(),
                            members.join(", ")
                        )
                        .trim()
                        .to_owned();
                    }
                    if !description.is_empty() {
                        schema = describe(schema, description);
                    }
                    properties.insert(field.json_name().to_owned(), schema);
                }
                Some(json!({
                    "type": "object",
                    "description": comment,
                    "properties": properties,
                    "additionalProperties": false,
                }))
            }
        }
    }

    fn field_schema(&self, field: &FieldDescriptorProto, refer: &mut BTreeSet<String>) -> Value {
        let type_name = field.type_name().trim_start_matches('.');
        if let Some(Definition::Message { descriptor, .. }) = self.definitions.get(type_name)
            && is_map_entry(descriptor)
        {
            // map<K, V>: an object whose values are V (keys are always strings in JSON).
            let value = descriptor
                .field
                .iter()
                .find(|entry| entry.number() == 2)
                .map_or_else(|| json!({}), |entry| self.single(entry, refer));
            return json!({"type": "object", "additionalProperties": value});
        }
        let single = self.single(field, refer);
        if field.label() == Label::Repeated {
            json!({"type": "array", "items": single})
        } else {
            single
        }
    }

    fn single(&self, field: &FieldDescriptorProto, refer: &mut BTreeSet<String>) -> Value {
        match field.r#type() {
            Type::Double | Type::Float => json!({"type": "number"}),
            Type::Int32 | Type::Sint32 | Type::Sfixed32 => {
                json!({"type": "integer", "format": "int32"})
            }
            Type::Uint32 | Type::Fixed32 => {
                json!({"type": "integer", "format": "int32", "minimum": 0})
            }
            // proto3 JSON writes 64-bit integers as strings and reads either.
            Type::Int64 | Type::Sint64 | Type::Sfixed64 | Type::Uint64 | Type::Fixed64 => {
                json!({"type": ["string", "integer"], "format": "int64"})
            }
            Type::Bool => json!({"type": "boolean"}),
            Type::String => json!({"type": "string"}),
            Type::Bytes => json!({"type": "string", "contentEncoding": "base64"}),
            Type::Enum | Type::Message | Type::Group => {
                let name = field.type_name().trim_start_matches('.');
                match name
                    .strip_prefix(PACKAGE)
                    .and_then(|rest| rest.strip_prefix('.'))
                {
                    Some(short) => {
                        refer.insert(name.to_owned());
                        json!({"$ref": format!("#/components/schemas/{short}")})
                    }
                    None => well_known(name),
                }
            }
        }
    }
}

fn add_message<'a>(
    definitions: &mut BTreeMap<String, Definition<'a>>,
    comments: &BTreeMap<Vec<i32>, String>,
    scope: &str,
    message: &'a DescriptorProto,
    path: Vec<i32>,
) {
    let full_name = format!("{scope}.{}", message.name());
    let field_comments = (0..message.field.len())
        .map(|index| {
            let mut field_path = path.clone();
            field_path.extend([MESSAGE_FIELDS, index as i32]);
            comment_at(comments, &field_path)
        })
        .collect();
    for (index, nested) in message.nested_type.iter().enumerate() {
        let mut nested_path = path.clone();
        nested_path.extend([MESSAGE_NESTED, index as i32]);
        add_message(definitions, comments, &full_name, nested, nested_path);
    }
    for (index, descriptor) in message.enum_type.iter().enumerate() {
        let mut enum_path = path.clone();
        enum_path.extend([MESSAGE_ENUMS, index as i32]);
        definitions.insert(
            format!("{full_name}.{}", descriptor.name()),
            Definition::Enum {
                descriptor,
                comment: comment_at(comments, &enum_path),
            },
        );
    }
    definitions.insert(
        full_name,
        Definition::Message {
            descriptor: message,
            comment: comment_at(comments, &path),
            field_comments,
        },
    );
}

fn describe(schema: Value, description: String) -> Value {
    match schema {
        // A $ref's siblings are allowed in OpenAPI 3.1; keep the reference and say what it is.
        Value::Object(mut object) => {
            object.insert("description".into(), Value::String(description));
            Value::Object(object)
        }
        other => other,
    }
}

/// The JSON forms of the google.protobuf types the contract uses.
fn well_known(name: &str) -> Value {
    match name {
        "google.protobuf.Timestamp" => json!({"type": "string", "format": "date-time"}),
        "google.protobuf.Duration" => {
            json!({"type": "string", "pattern": "^-?[0-9]+(\\.[0-9]+)?s$"})
        }
        _ => json!({"description": name}),
    }
}

/// The schemas of the named rovis.v1 messages and of every contract type they refer to, by
/// short name; names the contract does not have are left out (a unit test keeps the route table
/// to real names).
pub fn message_schemas<'a>(names: impl IntoIterator<Item = &'a str>) -> Map<String, Value> {
    let Ok(set) = FileDescriptorSet::decode(rovis_proto::FILE_DESCRIPTOR_SET) else {
        return Map::new();
    };
    let contract = Contract::new(&set);
    let mut pending: Vec<String> = names
        .into_iter()
        .map(|name| format!("{PACKAGE}.{name}"))
        .collect();
    let mut done = BTreeSet::new();
    let mut schemas = Map::new();
    while let Some(full_name) = pending.pop() {
        if !done.insert(full_name.clone()) {
            continue;
        }
        let mut refer = BTreeSet::new();
        if let Some(schema) = contract.schema(&full_name, &mut refer) {
            let short = full_name
                .trim_start_matches(PACKAGE)
                .trim_start_matches('.');
            schemas.insert(short.to_owned(), schema);
        }
        pending.extend(refer.into_iter().filter(|name| !done.contains(name)));
    }
    schemas
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_schema_has_its_fields_in_the_json_mapping_with_their_comments() {
        let schemas = message_schemas(["SegmentAndRecognizeRequest"]);
        let request = &schemas["SegmentAndRecognizeRequest"];
        let properties = &request["properties"];
        assert_eq!(properties["roi"]["$ref"], "#/components/schemas/Rect");
        assert_eq!(properties["returnCurve"]["type"], "boolean");
        assert_eq!(
            properties["openLoop"]["$ref"],
            "#/components/schemas/HueInterval"
        );
        assert!(
            properties["roi"]["description"]
                .as_str()
                .unwrap()
                .contains("required"),
            "{request}"
        );
        assert_eq!(request["additionalProperties"], false);
        // What it refers to comes along, transitively.
        assert_eq!(schemas["Rect"]["properties"]["width"]["type"], "integer");
        let source = &schemas["FrameSource"]["properties"];
        assert_eq!(source["camera"]["$ref"], "#/components/schemas/CameraRef");
        assert!(
            source["image"]["description"]
                .as_str()
                .unwrap()
                .contains("oneof source")
        );
        assert_eq!(
            schemas["Image"]["properties"]["data"]["contentEncoding"],
            "base64"
        );
        let encodings = schemas["ImageEncoding"]["enum"].as_array().unwrap();
        assert!(encodings.contains(&json!("IMAGE_ENCODING_JPEG")));
    }

    #[test]
    fn timestamps_and_64_bit_integers_are_written_as_proto3_json_writes_them() {
        let schemas = message_schemas(["SegmentAndRecognizeResponse"]);
        let properties = &schemas["SegmentAndRecognizeResponse"]["properties"];
        assert_eq!(properties["captureTime"]["format"], "date-time");
        assert_eq!(properties["frameSequence"]["format"], "int64");
        assert_eq!(
            properties["objects"]["items"]["$ref"],
            "#/components/schemas/RecognizedObject"
        );
    }
}
