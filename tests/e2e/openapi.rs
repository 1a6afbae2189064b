//! `GET /v1/openapi.json` against the server that serves it: every documented operation is
//! routed (answers something other than "no route"), with a path parameter per `{…}`.

use rovis_e2e::{TestServer, config_with, synthetic_camera};
use serde_json::Value;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_openapi_description_lists_exactly_the_routes_the_server_answers() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let document = server.get_json("/v1/openapi.json").await;
    assert_eq!(document["openapi"], "3.1.0");
    let paths = document["paths"].as_object().unwrap();
    let http = reqwest::Client::new();
    let mut operations = 0;
    for (path, methods) in paths {
        for (method, operation) in methods.as_object().unwrap() {
            operations += 1;
            let names: Vec<&str> = operation["parameters"]
                .as_array()
                .unwrap()
                .iter()
                .map(|parameter| parameter["name"].as_str().unwrap())
                .collect();
            let braces = path.matches('{').count();
            assert_eq!(names.len(), braces, "{method} {path}");
            // Any value: the point is that the route exists, not that the call succeeds.
            let mut concrete = path.clone();
            for name in &names {
                concrete = concrete.replace(&format!("{{{name}}}"), "nothing-here");
            }
            let request = match method.as_str() {
                "get" => http.get(server.http(&concrete)),
                "post" => http.post(server.http(&concrete)).body("{}"),
                "put" => http.put(server.http(&concrete)).body("{}"),
                "delete" => http.delete(server.http(&concrete)),
                other => panic!("unexpected method {other} for {path}"),
            };
            let response = request.send().await.unwrap();
            let status = response.status();
            // Streams that run until the client leaves (a live view, a scene watch): the
            // status says the route exists; their body never ends.
            let endless = concrete.ends_with(".mjpg")
                || response
                    .headers()
                    .get(reqwest::header::CONTENT_TYPE)
                    .is_some_and(|value| value.as_bytes().starts_with(b"text/event-stream"));
            let body = if endless {
                String::new()
            } else {
                response.text().await.unwrap_or_default()
            };
            assert_ne!(status, 405, "{method} {path}");
            assert!(
                !body.contains("no route"),
                "{method} {path}: {status} {body}"
            );
            // Every answer and body message has a schema.
            for reference in [
                &operation["responses"]["200"]["content"]["application/json"]["schema"]["$ref"],
                &operation["requestBody"]["content"]["application/json"]["schema"]["$ref"],
            ] {
                if let Value::String(reference) = reference {
                    let name = reference.trim_start_matches("#/components/schemas/");
                    assert!(
                        document["components"]["schemas"][name].is_object(),
                        "{reference}"
                    );
                }
            }
        }
    }
    // The gateway's main routes are there, the debug ones too (debug endpoints are on here).
    for (path, method) in [
        ("/v1/segment", "post"),
        ("/v1/roi", "post"),
        ("/v1/reconstruct", "post"),
        ("/v1/inspect/{task}", "post"),
        ("/v1/tasks/{name}", "put"),
        ("/v1/templates", "get"),
        ("/v1/cameras/{id}/stream.mjpg", "get"),
        ("/v1/debug/cameras/{id}/illumination", "put"),
    ] {
        assert!(paths[path][method].is_object(), "{method} {path} missing");
    }
    assert!(operations >= 40, "{operations}");

    // Every JSON body is read the same way: not JSON, an unknown field and a wrong type are
    // INVALID_ARGUMENT with the field's path, before anything is looked up or changed.
    let mut bodies = 0;
    for (path, methods) in paths {
        for (method, operation) in methods.as_object().unwrap() {
            if !operation["requestBody"]["content"]["application/json"].is_object() {
                continue;
            }
            bodies += 1;
            let concrete = path
                .split('/')
                .map(|segment| {
                    if segment.starts_with('{') {
                        "bumblebee"
                    } else {
                        segment
                    }
                })
                .collect::<Vec<_>>()
                .join("/");
            for (body, field) in [
                ("this is not JSON", "body"),
                (r#"{"surelyNoSuchField": 1}"#, "surelyNoSuchField"),
                (
                    r#"{"label": 5, "roi": 5, "source": 5, "panDeg": "left", "illuminanceLux": "dim", "name": 7, "objectClass": 7}"#,
                    "",
                ),
            ] {
                let request = if method == "put" {
                    http.put(server.http(&concrete))
                } else {
                    http.post(server.http(&concrete))
                };
                let response = request
                    .header("content-type", "application/json")
                    .body(body)
                    .send()
                    .await
                    .unwrap();
                assert_eq!(response.status(), 400, "{method} {path} with {body}");
                let error: Value = response.json().await.unwrap();
                assert_eq!(
                    error["code"], "INVALID_ARGUMENT",
                    "{method} {path}: {error}"
                );
                let named = error["violations"][0]["field"].as_str().unwrap_or_default();
                if field.is_empty() {
                    assert!(!named.is_empty(), "{method} {path}: {error}");
                } else {
                    assert_eq!(named, field, "{method} {path}: {error}");
                }
            }
        }
    }
    assert!(bodies >= 11, "{bodies}");
    // What is not described is not served.
    let unknown = http.get(server.http("/v1/nothing")).send().await.unwrap();
    assert_eq!(unknown.status(), 404);
    assert!(unknown.text().await.unwrap().contains("no route"));
    server.stop().await;
}

/// Where `value` breaks `schema` (a subset of JSON Schema: $ref, object with properties and no
/// others, array items, the primitive types and enums), as messages naming the JSON path.
fn violations(
    document: &Value,
    schema: &Value,
    value: &Value,
    path: &str,
    found: &mut Vec<String>,
) {
    if let Some(reference) = schema["$ref"].as_str() {
        let name = reference.trim_start_matches("#/components/schemas/");
        let target = &document["components"]["schemas"][name];
        assert!(target.is_object(), "dangling {reference}");
        return violations(document, target, value, path, found);
    }
    let types: Vec<&str> = match &schema["type"] {
        Value::String(one) => vec![one.as_str()],
        Value::Array(many) => many.iter().filter_map(Value::as_str).collect(),
        _ => return,
    };
    let fits = types.iter().any(|kind| match *kind {
        "object" => value.is_object(),
        "array" => value.is_array(),
        "string" => value.is_string(),
        "integer" => value.is_u64() || value.is_i64(),
        "number" => value.is_number(),
        "boolean" => value.is_boolean(),
        _ => false,
    });
    if !fits {
        found.push(format!("{path}: {value} is not {types:?}"));
        return;
    }
    if let (Some(allowed), Value::String(text)) = (schema["enum"].as_array(), value)
        && !allowed.contains(&Value::String(text.clone()))
    {
        found.push(format!("{path}: {text} is not one of the enum's values"));
    }
    if let Value::Object(fields) = value {
        for (name, field) in fields {
            match schema["properties"].get(name) {
                Some(property) => {
                    violations(document, property, field, &format!("{path}.{name}"), found)
                }
                None if schema["additionalProperties"] == false => {
                    found.push(format!("{path}.{name}: not in the schema"))
                }
                None => {}
            }
        }
    }
    if let (Value::Array(items), Some(item_schema)) = (value, schema.get("items")) {
        for (index, item) in items.iter().enumerate() {
            violations(
                document,
                item_schema,
                item,
                &format!("{path}[{index}]"),
                found,
            );
        }
    }
}

/// The schemas in the description are those of the answers: real answers of the main routes,
/// field by field, have exactly the names and types the document gives.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_answers_match_the_described_schemas() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    server.wait_ready().await;
    let document = server.get_json("/v1/openapi.json").await;
    let http = reqwest::Client::new();
    let source = serde_json::json!({"camera": {"cameraId": "bumblebee"}});
    let roi = serde_json::json!({"x": 351, "y": 92, "width": 112, "height": 271});
    let calls = [
        ("get", "/v1/cameras", Value::Null),
        ("get", "/v1/cameras/{id}/calibration", Value::Null),
        ("get", "/v1/object-examples", Value::Null),
        ("get", "/v1/containers", Value::Null),
        ("get", "/v1/scene", Value::Null),
        ("get", "/v1/debug/cameras/{id}/ground-truth", Value::Null),
        (
            "post",
            "/v1/roi",
            serde_json::json!({"source": source, "click": {"x": 405, "y": 260}}),
        ),
        (
            "post",
            "/v1/segment",
            serde_json::json!({"source": source, "roi": roi, "returnCurve": true, "returnMasks": true}),
        ),
        (
            "post",
            "/v1/reconstruct",
            serde_json::json!({"cameraId": "bumblebee", "roi": roi}),
        ),
    ];
    for (method, path, body) in calls {
        let concrete = path.replace("{id}", "bumblebee");
        let request = if method == "get" {
            http.get(server.http(&concrete))
        } else {
            http.post(server.http(&concrete)).json(&body)
        };
        let response = request.send().await.unwrap();
        assert_eq!(response.status(), 200, "{method} {path}");
        let answer: Value = response.json().await.unwrap();
        let schema = &document["paths"][path][method]["responses"]["200"]["content"]["application/json"]
            ["schema"];
        assert!(schema.is_object(), "{method} {path} has no answer schema");
        let mut found = Vec::new();
        violations(&document, schema, &answer, "answer", &mut found);
        assert!(found.is_empty(), "{method} {path}: {found:#?}");
        if let Some(reference) =
            document["paths"][path][method]["requestBody"]["content"]["application/json"]["schema"]
                .get("$ref")
        {
            let mut found = Vec::new();
            violations(
                &document,
                &serde_json::json!({"$ref": reference}),
                &body,
                "body",
                &mut found,
            );
            assert!(found.is_empty(), "{method} {path} body: {found:#?}");
        }
    }
    // The checker itself tells a wrong answer from a right one.
    let mut found = Vec::new();
    let rect = serde_json::json!({"$ref": "#/components/schemas/Rect"});
    violations(
        &document,
        &rect,
        &serde_json::json!({"x": "left", "depth": 1}),
        "rect",
        &mut found,
    );
    assert_eq!(found.len(), 2, "{found:?}");
    server.stop().await;
}
