//! rovisd: the ROVIS robot-vision server.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use rovis_service::config::{Config, LogFormat, Overrides};
use rovis_service::runtime::telemetry;
use rovis_service::{Listeners, serve};

/// rovisd owns the cameras of a robot cell and answers typed gRPC calls (rovis.v1) from robot
/// controllers, task planners and HMIs, plus HTTP for health, metrics and debugging.
#[derive(Debug, Parser)]
#[command(
    name = "rovisd",
    version,
    about,
    after_help = "With no config file rovisd starts two synthetic cameras, so it runs with no hardware: \
'bumblebee' (a stereo camera looking into the FRIEND fridge) and 'workcell' (14 MP over headlamp assemblies, \
good and defective in turn, with the paper's four inspection tasks housing, screw, lwr_drive and bulb_holder \
ready to run).\n\nConfig layers, later wins: built-in defaults, the --config file (TOML), environment variables \
ROVIS_SECTION__KEY (for example ROVIS_SERVER__GRPC_ADDR=0.0.0.0:50051, ROVIS_AUTH__TOKEN_FILE=/etc/rovis/token), then these \
flags. deploy/rovis.toml documents every key. A config file turns the debug endpoints off unless it sets \
server.debug_endpoints; listening beyond loopback needs a token (auth.token_file or auth.token) or \
auth.allow_unauthenticated = true.\n\nExamples:\n  rovisd\n  rovisd --config /etc/rovis/rovis.toml\n  \
ROVIS_AUTH__TOKEN_FILE=/etc/rovis/token rovisd --grpc-addr 0.0.0.0:50051 --http-addr 0.0.0.0:8080 --log-format json\n  \
rovisd --print-config > rovis.toml"
)]
struct Arguments {
    /// TOML config file.
    #[arg(long, env = "ROVIS_CONFIG", value_name = "FILE")]
    config: Option<PathBuf>,
    /// gRPC listen address (default 127.0.0.1:50051; port 0 picks a free port).
    #[arg(long, value_name = "ADDR")]
    grpc_addr: Option<SocketAddr>,
    /// HTTP listen address (default 127.0.0.1:8080; port 0 picks a free port).
    #[arg(long, value_name = "ADDR")]
    http_addr: Option<SocketAddr>,
    /// Log format on stderr.
    #[arg(long, value_enum)]
    log_format: Option<LogFormat>,
    /// Directory of the database of taught examples (default ./rovis-data).
    #[arg(long, value_name = "DIR")]
    data_dir: Option<PathBuf>,
    /// Print the effective configuration as TOML and exit (the token and camera URL passwords
    /// redacted).
    #[arg(long)]
    print_config: bool,
}

fn main() -> ExitCode {
    let arguments = Arguments::parse();
    let environment: BTreeMap<String, String> = std::env::vars().collect();
    let overrides = Overrides {
        grpc_addr: arguments.grpc_addr,
        http_addr: arguments.http_addr,
        log_format: arguments.log_format,
        data_dir: arguments.data_dir,
    };
    let config = match Config::load(arguments.config.as_deref(), &environment, &overrides) {
        Ok(config) => config,
        Err(error) => {
            eprintln!("rovisd: {error}");
            return ExitCode::from(2);
        }
    };
    if arguments.print_config {
        return match toml::to_string_pretty(&config.redacted()) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(error) => {
                eprintln!("rovisd: cannot print config: {error}");
                ExitCode::FAILURE
            }
        };
    }
    if let Err(error) = telemetry::init(&config.log) {
        eprintln!("rovisd: {error}");
        return ExitCode::from(2);
    }
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("rovisd-async")
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("rovisd: cannot start the async runtime: {error}");
            return ExitCode::FAILURE;
        }
    };
    let result = runtime.block_on(async move {
        let listeners = Listeners::bind(&config).await?;
        serve(config, listeners, shutdown_signal()).await
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("rovisd: {error:#}");
            ExitCode::FAILURE
        }
    }
}

/// Completes on SIGINT (Ctrl-C) or SIGTERM (systemd, Kubernetes).
async fn shutdown_signal() {
    let interrupt = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut terminate =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(signal) => signal,
                Err(_) => {
                    let _ = interrupt.await;
                    return;
                }
            };
        tokio::select! {
            _ = interrupt => {}
            _ = terminate.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = interrupt.await;
    }
}
