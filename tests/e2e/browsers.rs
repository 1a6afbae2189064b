//! What a page of another site can make the operator's browser send to rovisd, against the real
//! server: the headers of a cross-site `<img>` (no Origin) and of a cross-site `fetch` start
//! no monitor (which would store and publish results), no 14 MP debug render and no live view,
//! and no page may frame the HMI.

use rovis_e2e::{TestServer, config_with, metric};
use rovis_service::config::CameraConfig;

/// What Chromium sends for `<img src="http://127.0.0.1:8080/...">` on another site's page.
const CROSS_SITE_IMAGE: [(&str, &str); 3] = [
    ("sec-fetch-site", "cross-site"),
    ("sec-fetch-mode", "no-cors"),
    ("sec-fetch-dest", "image"),
];
/// And for `fetch("http://127.0.0.1:8080/...")` from another site's script.
const CROSS_SITE_FETCH: [(&str, &str); 4] = [
    ("sec-fetch-site", "cross-site"),
    ("sec-fetch-mode", "cors"),
    ("sec-fetch-dest", "empty"),
    ("origin", "https://attacker.example"),
];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cross_site_gets_start_no_work_and_the_hmi_cannot_be_framed() {
    let mut camera = CameraConfig::workcell("workcell");
    camera.frame_rate_hz = Some(2.0);
    let mut config = config_with(vec![camera]);
    config.server.debug_endpoints = true;
    let server = TestServer::start(config).await;
    let http = reqwest::Client::new();
    let get = |path: &str, headers: &[(&str, &str)]| {
        let mut request = http.get(server.http(path));
        for (name, value) in headers {
            request = request.header(*name, *value);
        }
        request.send()
    };
    let paths = [
        "/v1/tasks/lwr_drive/monitor?camera=workcell",
        "/v1/debug/segment.png?camera=workcell&roi=0,0,4608,3288",
        "/v1/cameras/workcell/stream.mjpg",
    ];
    for headers in [&CROSS_SITE_IMAGE[..], &CROSS_SITE_FETCH[..]] {
        for path in paths {
            let response = get(path, headers).await.expect("an answer");
            assert_eq!(response.status(), 403, "{path} {headers:?}");
            let body: serde_json::Value = response.json().await.expect("a JSON refusal");
            assert_eq!(body["code"], "PERMISSION_DENIED", "{body}");
            assert!(
                body["message"]
                    .as_str()
                    .unwrap_or_default()
                    .contains("Sec-Fetch-Site"),
                "{body}"
            );
        }
    }
    // Nothing ran: no result kept, no stream open, no CPU job.
    let results = server.get_json("/v1/tasks/lwr_drive/results").await;
    // proto3 JSON leaves a zero count out.
    assert_eq!(results["kept"].as_u64().unwrap_or(0), 0, "{results}");
    let metrics = server.get_text("/metrics").await;
    assert_eq!(metric(&metrics, "rovis_streams_open"), Some(0.0));
    assert_eq!(metric(&metrics, "rovis_cpu_jobs_active"), Some(0.0));

    // rovisd's own page (same-origin) still gets its answers, and the page is unframeable.
    let own = get(
        "/v1/tasks",
        &[
            ("sec-fetch-site", "same-origin"),
            ("sec-fetch-mode", "cors"),
        ],
    )
    .await
    .expect("an answer");
    assert_eq!(own.status(), 200);
    let page = get(
        "/",
        &[("sec-fetch-site", "none"), ("sec-fetch-mode", "navigate")],
    )
    .await
    .expect("the HMI");
    assert_eq!(page.status(), 200);
    assert_eq!(page.headers()["x-frame-options"], "DENY");
    assert_eq!(
        page.headers()["content-security-policy"],
        "frame-ancestors 'none'"
    );
    server.stop().await;
}
