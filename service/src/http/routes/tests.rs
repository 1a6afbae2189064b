use serde_json::json;

use super::openapi::openapi;
use super::*;

#[test]
fn the_bearer_scheme_is_required_only_with_a_token_and_never_on_open_routes() {
    let open = openapi(false, false);
    assert_eq!(open["security"], json!([]));
    let guarded = openapi(false, true);
    assert_eq!(guarded["security"], json!([{"bearer": []}]));
    assert_eq!(guarded["paths"]["/healthz"]["get"]["security"], json!([]));
    assert_eq!(guarded["paths"]["/"]["get"]["security"], json!([]));
    assert!(
        guarded["paths"]["/v1/segment"]["post"]
            .get("security")
            .is_none()
    );
    assert!(guarded["paths"].get("/v1/debug/segment.svg").is_none());
}

/// A misspelt message name in the table would leave a dangling schema reference.
#[test]
fn every_message_of_the_table_is_a_message_of_the_contract() {
    let document = openapi(true, true);
    let schemas = document["components"]["schemas"].as_object().unwrap();
    for operation in operations() {
        for payload in [Some(operation.answer), operation.body]
            .into_iter()
            .flatten()
        {
            if let Message(name) = payload {
                assert_eq!(
                    schemas[name]["type"],
                    "object",
                    "{} {}: {name}",
                    operation.method.name(),
                    operation.path
                );
            }
        }
    }
    // Every reference anywhere in the document resolves.
    let text = document.to_string();
    for reference in text.split("\"#/components/schemas/").skip(1) {
        let name = &reference[..reference.find('"').unwrap()];
        assert!(schemas.contains_key(name), "dangling reference to {name}");
    }
}
