//! Garbage at every gRPC method of the contract, through the real gate and tonic router: random
//! bytes and random protobuf-shaped messages (any field number, wire type and payload). Whatever
//! a client sends, the answer is one of the documented refusals (or a result), never INTERNAL
//! or UNKNOWN, and the server still answers a normal call afterwards. Seeded, so a failure
//! names an input that reproduces it; bounded to a few hundred calls.

use std::time::Duration;

use prost::Message as _;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::config::CameraConfig;
use crate::service_tests::TestState;

/// Inputs per method.
const CASES: usize = 12;
/// A call that has not answered after this hangs: a failure. (A server stream answers with
/// its headers at once; a wait a request asks for is bounded far below this.)
const PATIENCE: Duration = Duration::from_secs(20);
/// A body still open this long after its headers is a stream that started: fine.
const STREAM_STARTED: Duration = Duration::from_millis(500);

/// A random message on the protobuf wire: fields 1..12 with any wire type and short payloads.
fn random_message(random: &mut Xoshiro256PlusPlus) -> Vec<u8> {
    let mut bytes = Vec::new();
    for _ in 0..random.random_range(0..6) {
        let number: u64 = random.random_range(1..12);
        match random.random_range(0..4) {
            0 => {
                bytes.push((number << 3) as u8);
                let value: u64 = random.random();
                prost::encoding::encode_varint(value >> random.random_range(0..64), &mut bytes);
            }
            1 => {
                bytes.push((number << 3 | 1) as u8);
                bytes.extend_from_slice(&random.random::<f64>().to_le_bytes());
            }
            2 => {
                bytes.push((number << 3 | 2) as u8);
                let inner = if random.random_bool(0.5) {
                    random_message(random)
                } else {
                    (0..random.random_range(0..24))
                        .map(|_| random.random())
                        .collect()
                };
                prost::encoding::encode_varint(inner.len() as u64, &mut bytes);
                bytes.extend_from_slice(&inner);
            }
            _ => {
                bytes.push((number << 3 | 5) as u8);
                bytes.extend_from_slice(&random.random::<f32>().to_le_bytes());
            }
        }
    }
    bytes
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn garbage_at_every_grpc_method_is_refused_never_internal() {
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    let mut random = Xoshiro256PlusPlus::seed_from_u64(19);
    let mut methods: Vec<&str> = crate::runtime::contract::contract_methods().collect();
    assert!(methods.len() > 30, "{methods:?}");
    // And the standard services beside the contract (tonic's own codec).
    methods.extend([
        "/grpc.health.v1.Health/Check",
        "/grpc.health.v1.Health/Watch",
        "/grpc.reflection.v1.ServerReflection/ServerReflectionInfo",
        "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
    ]);
    let mut failures = Vec::new();
    for method in &methods {
        let inputs: Vec<Vec<u8>> = (0..CASES)
            .map(|case| {
                if case % 3 == 0 {
                    (0..random.random_range(0..40))
                        .map(|_| random.random())
                        .collect()
                } else {
                    random_message(&mut random)
                }
            })
            .collect();
        let calls = inputs.iter().map(|input| {
            let test = &test;
            async move {
                let call = test.grpc_until(method, input.clone(), Some(STREAM_STARTED));
                (input, tokio::time::timeout(PATIENCE, call).await)
            }
        });
        for (input, answer) in futures::future::join_all(calls).await {
            match answer {
                Err(_) => {
                    failures.push(format!("{method} {input:02x?}: no answer in {PATIENCE:?}"))
                }
                Ok((code, message))
                    if matches!(code, tonic::Code::Internal | tonic::Code::Unknown) =>
                {
                    failures.push(format!("{method} {input:02x?}: {code:?} {message}"));
                }
                Ok(_) => {}
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    let (code, message) = test
        .grpc(
            "/rovis.v1.CameraService/ListCameras",
            rovis_proto::rovis::v1::ListCamerasRequest {}.encode_to_vec(),
        )
        .await;
    assert_eq!(code, tonic::Code::Ok, "{message}");
}

/// Field names the generator draws from: real ones of the contract, so that mutated bodies
/// reach past the first unknown-field refusal, and a few that exist nowhere.
const NAMES: &[&str] = &[
    "camera",
    "cameraId",
    "eye",
    "roi",
    "x",
    "y",
    "width",
    "height",
    "source",
    "image",
    "encoding",
    "data",
    "pairs",
    "left",
    "right",
    "pattern",
    "columns",
    "rows",
    "squareM",
    "maxRateHz",
    "maxFrames",
    "label",
    "panDeg",
    "tiltDeg",
    "task",
    "version",
    "overrides",
    "name",
    "rect",
    "click",
    "u",
    "v",
    "tolerancePx",
    "maxSteps",
    "illuminanceLux",
    "nope",
];

fn random_json(random: &mut Xoshiro256PlusPlus, depth: u32) -> serde_json::Value {
    use serde_json::Value;
    match random.random_range(0..if depth == 0 { 5 } else { 7 }) {
        0 => Value::Null,
        1 => Value::Bool(random.random()),
        2 => serde_json::json!(
            random.random_range(-1e12..1e12) * if random.random_bool(0.5) { 1e-9 } else { 1.0 }
        ),
        3 => Value::from(random.random_range(-5i64..5000)),
        4 => Value::String(
            [
                "",
                "bumblebee",
                "fridge",
                "screw",
                "left",
                "IMAGE_ENCODING_PNG",
                "AAAA",
                "-1",
                "1e400",
            ][random.random_range(0..9)]
            .to_owned(),
        ),
        5 => Value::Array(
            (0..random.random_range(0..4))
                .map(|_| random_json(random, depth - 1))
                .collect(),
        ),
        _ => Value::Object(
            (0..random.random_range(0..5))
                .map(|_| {
                    let name = NAMES[random.random_range(0..NAMES.len())].to_owned();
                    (name, random_json(random, depth - 1))
                })
                .collect(),
        ),
    }
}

/// Mutated JSON at every HTTP operation with a JSON body (read from the served OpenAPI
/// document, so a new route is covered without editing this): never a 500 or INTERNAL.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mutated_json_at_every_route_is_refused_never_internal() {
    use axum::body::Body;
    use http::{Method, Request, StatusCode};
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    let (status, document) = test.http(Method::GET, "/v1/openapi.json", None).await;
    assert_eq!(status, StatusCode::OK);
    let mut random = Xoshiro256PlusPlus::seed_from_u64(9);
    let mut operations = Vec::new();
    for (path, item) in document["paths"].as_object().expect("paths") {
        for (method, operation) in item.as_object().expect("an operation") {
            if operation["requestBody"]["content"]["application/json"].is_object() {
                let concrete = path
                    .replace("{id}", "bumblebee")
                    .replace("{name}", "fridge")
                    .replace("{task}", "screw");
                operations.push((method.to_uppercase(), concrete));
            }
        }
    }
    assert!(operations.len() >= 10, "{operations:?}");
    let mut failures = Vec::new();
    for (method, path) in &operations {
        let bodies: Vec<String> = (0..CASES)
            .map(|case| match case % 4 {
                0 => (0..random.random_range(0..30))
                    .map(|_| char::from(random.random_range(32u8..127)))
                    .collect(),
                _ => random_json(&mut random, 3).to_string(),
            })
            .collect();
        let calls = bodies.iter().map(|body| {
            let test = &test;
            async move {
                let request = Request::builder()
                    .method(Method::from_bytes(method.as_bytes()).expect("a method"))
                    .uri(path.as_str())
                    .header("content-type", "application/json")
                    .body(Body::from(body.clone()))
                    .expect("a request");
                let call = test.send_until(request, Some(STREAM_STARTED));
                (body, tokio::time::timeout(PATIENCE, call).await)
            }
        });
        for (body, answer) in futures::future::join_all(calls).await {
            match answer {
                Err(_) => {
                    failures.push(format!("{method} {path} {body}: no answer in {PATIENCE:?}"))
                }
                Ok((status, answer))
                    if status == StatusCode::INTERNAL_SERVER_ERROR
                        || answer["code"] == "INTERNAL" =>
                {
                    failures.push(format!("{method} {path} {body}: {status} {answer}"));
                }
                Ok(_) => {}
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
