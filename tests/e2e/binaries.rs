//! The real `rovisd` and `rovis` binaries, as a user runs them.

use std::process::Command;
use std::time::Duration;

use opencv::prelude::*;
use rovis_e2e::{PATIENCE, binary, decode};

#[test]
fn rovisd_help_explains_and_bad_config_names_the_key() {
    let help = Command::new(binary("rovisd"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(help.status.success());
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("bumblebee")
            && text.contains("ROVIS_SERVER__GRPC_ADDR")
            && text.contains("--config"),
        "{text}"
    );

    let folder = tempfile::tempdir().unwrap();
    let config = folder.path().join("rovis.toml");
    std::fs::write(&config, "[server]\ngrpc_port = 5\n").unwrap();
    let failed = Command::new(binary("rovisd"))
        .arg("--config")
        .arg(&config)
        .output()
        .unwrap();
    assert_eq!(failed.status.code(), Some(2));
    let error = String::from_utf8_lossy(&failed.stderr);
    assert!(error.contains("grpc_port"), "{error}");
}

#[test]
fn rovisd_and_the_cli_work_together_and_shut_down_on_sigterm() {
    let data = tempfile::tempdir().unwrap();
    let data_dir = data.path().to_str().unwrap();
    let (mut server, grpc, http) = rovis_e2e::spawn_rovisd(
        &[
            "--data-dir",
            data_dir,
            "--grpc-addr",
            "127.0.0.1:0",
            "--http-addr",
            "127.0.0.1:0",
            "--log-format",
            "json",
        ],
        std::process::Stdio::piped(),
    );
    assert!(
        grpc.starts_with("http://127.0.0.1:") && !grpc.ends_with(":0"),
        "{grpc}"
    );

    let rovis = |arguments: &[&str]| {
        Command::new(binary("rovis"))
            .arg("--server")
            .arg(&grpc)
            .args(arguments)
            .output()
            .unwrap()
    };
    let health = rovis(&["health"]);
    assert!(health.status.success(), "{health:?}");
    assert_eq!(String::from_utf8_lossy(&health.stdout).trim(), "SERVING");

    let cameras = rovis(&["--json", "cameras"]);
    let json: serde_json::Value = serde_json::from_slice(&cameras.stdout).unwrap();
    assert_eq!(json["cameras"][0]["id"], "bumblebee");
    let table = String::from_utf8_lossy(&rovis(&["cameras"]).stdout).into_owned();
    assert!(
        table.contains("bumblebee") && table.contains("1024x768") && table.contains("stereo"),
        "{table}"
    );

    let folder = tempfile::tempdir().unwrap();
    let output = folder.path().join("pair.png");
    let frame = rovis(&[
        "frame",
        "bumblebee",
        "--eye",
        "both",
        "-o",
        output.to_str().unwrap(),
    ]);
    assert!(frame.status.success(), "{frame:?}");
    for eye in ["left", "right"] {
        let image = decode(&std::fs::read(folder.path().join(format!("pair-{eye}.png"))).unwrap());
        assert_eq!((image.cols(), image.rows()), (1024, 768));
    }
    let jpeg = folder.path().join("right.jpg");
    assert!(
        rovis(&[
            "frame",
            "bumblebee",
            "--eye",
            "right",
            "-o",
            jpeg.to_str().unwrap()
        ])
        .status
        .success()
    );
    assert_eq!(&std::fs::read(&jpeg).unwrap()[..2], &[0xFF, 0xD8]);

    let turned = rovis(&["--json", "pan-tilt", "bumblebee", "--pan", "-5"]);
    let turned: serde_json::Value = serde_json::from_slice(&turned.stdout).unwrap();
    assert_eq!(turned["pose"]["panDeg"], -5.0);
    assert_eq!(turned["pose"]["tiltDeg"], 15.0, "tilt kept");

    let streamed = rovis(&[
        "stream",
        "bumblebee",
        "--count",
        "3",
        "--rate",
        "5",
        "-o",
        folder.path().join("stream").to_str().unwrap(),
    ]);
    assert!(streamed.status.success(), "{streamed:?}");
    assert_eq!(
        std::fs::read_dir(folder.path().join("stream"))
            .unwrap()
            .count(),
        3
    );

    let unknown = rovis(&["frame", "fridge", "-o", output.to_str().unwrap()]);
    assert_eq!(unknown.status.code(), Some(1));
    let message = String::from_utf8_lossy(&unknown.stderr);
    assert_eq!(
        message.trim().lines().count(),
        1,
        "one clear line: {message}"
    );
    assert!(
        message.contains("NOT_FOUND") && message.contains("bumblebee"),
        "{message}"
    );

    let readyz = reqwest::blocking_free_get(&format!("{http}/readyz"));
    assert!(readyz.contains("\"ready\":true"), "{readyz}");

    Command::new("kill")
        .args(["-TERM", &server.id().to_string()])
        .status()
        .unwrap();
    let deadline = std::time::Instant::now() + PATIENCE;
    let status = loop {
        if let Some(status) = server.try_wait().unwrap() {
            break status;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "rovisd did not stop on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "graceful shutdown exits 0: {status:?}");
    let mut logs = String::new();
    std::io::Read::read_to_string(&mut server.stderr.take().unwrap(), &mut logs).unwrap();
    let first_log: serde_json::Value = serde_json::from_str(logs.lines().next().unwrap()).unwrap();
    assert!(
        first_log["level"].is_string(),
        "--log-format json writes JSON lines: {logs}"
    );
}

/// A GET without an async runtime, for this synchronous test.
mod reqwest {
    pub fn blocking_free_get(url: &str) -> String {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        runtime.block_on(async { ::reqwest::get(url).await.unwrap().text().await.unwrap() })
    }
}
