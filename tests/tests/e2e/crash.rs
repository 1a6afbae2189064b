//! Killing rovisd (SIGKILL, no chance to clean up) while it stores task versions as fast as a
//! client sends them: every version the server acknowledged is there after a restart, with its
//! document, and the versions have no gaps.

use std::process::Child;
use std::time::{Duration, Instant};

use rovis_client::{ClientOptions, RovisClient};
use rovis_proto::rovis::v1 as pb;

/// Starts the real rovisd on ephemeral ports with `data`; returns it and its gRPC URL. Every
/// version is kept (retention would delete the old ones this test reads back).
fn start(data: &std::path::Path) -> (Child, String) {
    let config = data.join("keep-every-version.toml");
    std::fs::write(&config, "[inspection]\ntask_versions_kept = 10000\n").unwrap();
    let (server, grpc, _) = rovis_e2e::spawn_rovisd(
        &[
            "--config".as_ref(),
            config.as_os_str(),
            "--data-dir".as_ref(),
            data.as_os_str(),
            "--grpc-addr".as_ref(),
            "127.0.0.1:0".as_ref(),
            "--http-addr".as_ref(),
            "127.0.0.1:0".as_ref(),
        ],
        std::process::Stdio::null(),
    );
    (server, grpc)
}

fn document(write: u32) -> String {
    format!(
        "name = \"stress\"\ndescription = \"write {write}\"\n[[steps]]\nname = \"blobs\"\nkind = \"blob_count\"\nregion = [0, 0, 64, 64]\nmin_area_px = 10\nmin_count = 0\nmax_count = 10\n"
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_kill_during_task_writes_loses_no_acknowledged_version() {
    let data = tempfile::tempdir().unwrap();
    let mut acknowledged: Vec<(u32, u32)> = Vec::new();
    // Where each round's writes end in `acknowledged`: the versions written just before a kill.
    let mut round_ends = Vec::new();
    let mut write = 0u32;
    for round in 0..3u64 {
        let (mut server, grpc) = start(data.path());
        let client = RovisClient::connect(ClientOptions::new(grpc))
            .await
            .unwrap();
        // The kill lands at a different moment of the write stream each round.
        let kill_after = Duration::from_millis(600 + 170 * round);
        let started = Instant::now();
        let killer = std::thread::spawn(move || {
            std::thread::sleep(kill_after);
            server.kill().unwrap();
            server.wait().unwrap();
        });
        while started.elapsed() < kill_after + Duration::from_secs(2) {
            write += 1;
            let put = client
                .put_task(pb::PutTaskRequest {
                    document: document(write),
                    format: pb::TaskFormat::Toml as i32,
                })
                .await;
            match put {
                Ok(answer) => acknowledged.push((answer.task.unwrap().version, write)),
                Err(_) => break,
            }
        }
        killer.join().unwrap();
        round_ends.push(acknowledged.len());
    }
    assert!(
        acknowledged.len() >= 10,
        "only {} writes",
        acknowledged.len()
    );

    let (mut server, grpc) = start(data.path());
    let client = RovisClient::connect(ClientOptions::new(grpc))
        .await
        .unwrap();
    let latest = client.get_task("stress", 0).await.unwrap();
    let versions = latest.versions;
    let last = acknowledged.last().unwrap().0;
    assert!(
        versions.last().copied().unwrap() >= last,
        "acknowledged up to {last}, stored {versions:?}"
    );
    assert_eq!(
        versions,
        (1..=versions.len() as u32).collect::<Vec<_>>(),
        "no gaps"
    );
    // Thousands of versions are acknowledged; each one read back costs a call. Read the ones
    // a kill could have lost (the last 20 before each kill) and every 50th of the rest; with
    // the versions gapless and reaching the last acknowledged one, a lost or misnumbered
    // write shows among these.
    let checked: Vec<&(u32, u32)> = acknowledged
        .iter()
        .enumerate()
        .filter(|(index, _)| {
            index % 50 == 0
                || round_ends
                    .iter()
                    .any(|end| index + 20 >= *end && index < end)
        })
        .map(|(_, entry)| entry)
        .collect();
    for (version, write) in checked {
        let stored = client.get_task("stress", *version).await.unwrap();
        assert!(
            stored.document.contains(&format!("write {write}\"")),
            "version {version}: {}",
            stored.document
        );
    }
    server.kill().unwrap();
    server.wait().unwrap();
}
