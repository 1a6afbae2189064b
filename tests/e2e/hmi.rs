//! The web HMI's files over plain HTTP: the page and every file it loads are served without a
//! token (the page must load to ask for one) while the API behind them still needs it. That the
//! page loads every module it imports, and what it does, is tested in a browser
//! (tests/browser).

use rovis_e2e::{TestServer, config_with, synthetic_camera};

#[tokio::test]
async fn the_page_and_its_modules_are_served_without_a_token_and_the_api_is_not() {
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.auth.token = Some("s3cret-token".into());
    let server = TestServer::start(config).await;
    let http = reqwest::Client::new();

    let page = http.get(server.http("/")).send().await.unwrap();
    assert_eq!(page.status(), 200);
    assert_eq!(page.headers()["content-type"], "text/html; charset=utf-8");
    let html = page.text().await.unwrap();
    assert!(html.contains(r#"<script type="module" src="/hmi/main.js">"#));

    // The page's entry module and stylesheet, with their media types.
    for (path, media) in [
        ("/hmi/main.js", "text/javascript; charset=utf-8"),
        ("/hmi/hmi.css", "text/css; charset=utf-8"),
    ] {
        let response = http.get(server.http(path)).send().await.unwrap();
        assert_eq!(response.status(), 200, "{path}");
        assert_eq!(response.headers()["content-type"], media, "{path}");
    }

    let unknown = http
        .get(server.http("/hmi/nothing.js"))
        .send()
        .await
        .unwrap();
    assert_eq!(unknown.status(), 404);
    let body: serde_json::Value = unknown.json().await.unwrap();
    assert_eq!(body["code"], "NOT_FOUND");
    assert!(
        body["message"]
            .as_str()
            .unwrap()
            .contains("no file 'nothing.js'"),
        "{body}"
    );

    let api = http.get(server.http("/v1/cameras")).send().await.unwrap();
    assert_eq!(
        api.status(),
        401,
        "the API behind the page still needs the token"
    );
    let api = http
        .get(server.http("/v1/cameras"))
        .bearer_auth("s3cret-token")
        .send()
        .await
        .unwrap();
    assert_eq!(api.status(), 200);
}
