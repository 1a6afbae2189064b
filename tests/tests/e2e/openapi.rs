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
            let body = if concrete.ends_with(".mjpg") {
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
