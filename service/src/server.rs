//! Assembles and runs rovisd: cameras, CPU pool, gRPC and HTTP servers on listeners the caller
//! bound, until the shutdown future completes.

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tracing::info;

use crate::cameras::{CameraRegistry, DriverFactory};
use crate::config::{CameraConfig, Config};
use crate::containers::Containers;
use crate::runtime::connections::{CappedListener, ConnectionLimits};
use crate::runtime::cpu::CpuPool;
use crate::runtime::gate::{Gate, GrpcGateLayer};
use crate::runtime::metrics::Metrics;
use crate::runtime::tls::{Alpn, Tls};
use crate::segmentation::object_classes::ObjectClasses;
use crate::state::AppState;
use crate::store::Store;

/// The bound listeners. Tests bind `127.0.0.1:0` and read the ports before serving.
#[derive(Debug)]
pub struct Listeners {
    pub grpc: TcpListener,
    pub http: TcpListener,
    /// When `[opcua]` is on.
    pub opcua: Option<TcpListener>,
}

impl Listeners {
    /// Binds both configured addresses (port 0 picks free ports).
    pub async fn bind(config: &Config) -> anyhow::Result<Self> {
        let grpc = TcpListener::bind(config.server.grpc_addr)
            .await
            .with_context(|| {
                format!(
                    "cannot listen on server.grpc_addr {}",
                    config.server.grpc_addr
                )
            })?;
        let http = TcpListener::bind(config.server.http_addr)
            .await
            .with_context(|| {
                format!(
                    "cannot listen on server.http_addr {}",
                    config.server.http_addr
                )
            })?;
        let opcua = if config.opcua.enabled {
            Some(
                TcpListener::bind(config.opcua.listen)
                    .await
                    .with_context(|| {
                        format!("cannot listen on opcua.listen {}", config.opcua.listen)
                    })?,
            )
        } else {
            None
        };
        Ok(Self { grpc, http, opcua })
    }

    pub fn addresses(&self) -> anyhow::Result<(SocketAddr, SocketAddr)> {
        Ok((self.grpc.local_addr()?, self.http.local_addr()?))
    }

    /// The OPC UA listener's address, when there is one.
    pub fn opcua_address(&self) -> anyhow::Result<Option<SocketAddr>> {
        Ok(self
            .opcua
            .as_ref()
            .map(TcpListener::local_addr)
            .transpose()?)
    }
}

/// Serves until `shutdown` completes, then stops accepting, lets requests finish (streams end
/// at once), and stops the cameras.
pub async fn serve(
    config: Config,
    listeners: Listeners,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    serve_with_drivers(config, listeners, shutdown, None).await
}

/// `serve`, with camera drivers supplied by the caller instead of built from the config:
/// the seam for tests that need a device which fails on cue.
pub async fn serve_with_drivers(
    config: Config,
    listeners: Listeners,
    shutdown: impl Future<Output = ()> + Send + 'static,
    drivers: Option<Vec<(CameraConfig, DriverFactory)>>,
) -> anyhow::Result<()> {
    let Started {
        state,
        stop: stop_sender,
    } = start(config, drivers).await?;
    let shutting_down = state.shutting_down.clone();
    let (grpc_addr, http_addr) = listeners.addresses()?;
    let tls = &state.config.tls;
    let scheme = if tls.cert_path.is_some() {
        "https"
    } else {
        "http"
    };
    let opcua_addr = listeners.opcua_address()?;
    let opcua_log = opcua_addr.map_or_else(|| "off".to_owned(), |address| address.to_string());
    info!(grpc = %grpc_addr, http = %http_addr, opcua = %opcua_log, tls = tls.cert_path.is_some(), "rovisd listening");
    // Also on stdout, one line, for scripts and tests that start the binary with port 0.
    let opcua_field = opcua_addr.map_or_else(String::new, |address| {
        format!(" opcua=opc.tcp://{address}/")
    });
    println!(
        "rovisd listening grpc={scheme}://{grpc_addr} http={scheme}://{http_addr}{opcua_field}"
    );

    tokio::spawn(async move {
        shutdown.await;
        info!("shutting down");
        let _ = stop_sender.send(true);
    });
    let stopped = |mut receiver: watch::Receiver<bool>| async move {
        let _ = receiver.wait_for(|stopping| *stopping).await;
    };

    let tls = Tls::load(&state.config.tls)?;
    if let Some(tls) = &tls {
        crate::runtime::tls::reload_on_hangup(tls.clone(), state.metrics.clone())?;
    }
    let grpc = run_grpc(
        state.clone(),
        listeners.grpc,
        tls.clone(),
        stopped(shutting_down.clone()),
    );
    let http = run_http(
        state.clone(),
        listeners.http,
        tls,
        stopped(shutting_down.clone()),
    );
    let opcua = async {
        match listeners.opcua {
            Some(listener) => {
                crate::opcua::serve(state.clone(), listener, stopped(shutting_down.clone())).await
            }
            None => Ok(()),
        }
    };
    let (grpc_result, http_result, opcua_result) = tokio::join!(grpc, http, opcua);
    if let Some(mqtt) = &state.mqtt {
        mqtt.stop().await;
    }
    let registry_state = state.clone();
    tokio::task::spawn_blocking(move || registry_state.cameras.shutdown())
        .await
        .context("camera shutdown")?;
    grpc_result.context("gRPC server")?;
    http_result.context("HTTP server")?;
    opcua_result.context("OPC UA server")?;
    info!("rovisd stopped");
    Ok(())
}

/// A state that is ready: what `serve` runs on, and what service-level tests call the domain
/// functions and the HTTP router with (no listener needed).
#[derive(Debug)]
pub struct Started {
    pub state: Arc<AppState>,
    /// Sending `true` starts the shutdown: long-lived streams end on it.
    pub stop: watch::Sender<bool>,
}

/// Builds the whole state from the config (the database in `storage.data_dir`, the World
/// Model, the cameras, with `drivers` instead of the configured ones when given) and applies
/// what is applied at start (stored calibrations, inspection tasks). Binds nothing.
pub async fn start(
    config: Config,
    drivers: Option<Vec<(CameraConfig, DriverFactory)>>,
) -> anyhow::Result<Started> {
    // ring rather than aws-lc-rs: it builds without cmake and a C toolchain setup on Debian.
    #[allow(deprecated)]
    let _ = rustls::crypto::ring::default_provider().install_default();
    let metrics = Metrics::new().context("cannot register metrics")?;
    let credentials = crate::runtime::gate::Credentials::from_config(&config)?;
    let data_dir = config.storage.data_dir.clone();
    let world_config = config.clone();
    let decoded_gauge = metrics.templates_decoded_pixels.clone();
    let archive_metrics = metrics.archive.clone();
    let (store, classes, containers, inspection, scene) = tokio::task::spawn_blocking(move || {
        let references = rovis_vision::segment::built_in_references();
        let store = Arc::new(Store::open(&data_dir)?);
        info!(database = %data_dir.join(crate::store::DATABASE_FILE).display(), "database open");
        let classes = ObjectClasses::load(
            references,
            rovis_vision::segment::DEFAULT_NOISE_DISTANCE,
            store.clone(),
        )?;
        let containers = Containers::load(&world_config, store.clone())
            .map_err(|error| anyhow::anyhow!("cannot load the containers: {error}"))?;
        let inspection = crate::inspection::Inspection::load(
            store.clone(),
            &world_config.inspection,
            world_config.storage.decoded_template_pixels,
            decoded_gauge,
            archive_metrics,
        )?;
        let scene = Arc::new(crate::scene::SceneKeeper::load(
            store.clone(),
            world_config.storage.max_scene_objects,
        )?);
        Ok::<_, anyhow::Error>((store, classes, containers, inspection, scene))
    })
    .await
    .context("loading the World Model")??;
    let cameras = match drivers {
        Some(drivers) => CameraRegistry::start_with_drivers(drivers, &metrics),
        None => CameraRegistry::start(&config.cameras, &metrics),
    }
    .map_err(|error| anyhow::anyhow!("{error}"))?;
    let (stop_sender, shutting_down) = watch::channel(false);
    let gate = Arc::new(Gate::new(credentials, &config.server, metrics.clone()));
    let mqtt = config
        .mqtt
        .enabled
        .then(|| crate::mqtt::Mqtt::start(&config.mqtt, metrics.clone()))
        .transpose()?;
    crate::runtime::cpu::limit_opencv_threads(config.server.opencv_threads)?;
    let state = Arc::new(AppState {
        cpu: CpuPool::new(
            config.server.cpu_workers,
            metrics.cpu_jobs_queued.clone(),
            metrics.cpu_jobs_active.clone(),
        ),
        cameras,
        metrics,
        gate: gate.clone(),
        classes,
        containers,
        inspection,
        scene,
        store,
        uploads: Arc::default(),
        live_views: crate::cameras::live_view::LiveViews::default(),
        mqtt,
        shutting_down: shutting_down.clone(),
        config,
    });
    crate::cameras::calibration::apply_stored(&state).context("reading the stored calibrations")?;
    crate::cameras::hand_eye::apply_stored(&state).context("reading the stored camera mounts")?;
    crate::cameras::head::apply_stored(&state).context("reading the stored pan-tilt heads")?;
    crate::inspection::apply_at_start(&state)
        .await
        .context("applying the inspection tasks")?;
    Ok(Started {
        state,
        stop: stop_sender,
    })
}

async fn run_grpc(
    state: Arc<AppState>,
    listener: TcpListener,
    tls: Option<Arc<Tls>>,
    stopped: impl Future<Output = ()> + Send,
) -> anyhow::Result<()> {
    let (routes, health) =
        crate::grpc::routes(state.clone()).map_err(|error| anyhow::anyhow!("{error}"))?;
    health
        .set_service_status("", tonic_health::ServingStatus::Serving)
        .await;
    health
        .set_serving::<rovis_proto::rovis::v1::camera_service_server::CameraServiceServer<
            crate::grpc::CameraGrpcService,
        >>()
        .await;
    let builder = tonic::transport::Server::builder()
        .timeout(Duration::from_millis(
            state.config.server.request_timeout_ms,
        ))
        .layer(GrpcGateLayer::new(state.gate.clone()))
        .add_routes(routes);
    let listener = capped(&state, listener, "grpc");
    let served = match tls {
        Some(tls) => {
            let incoming = tls.accept(listener, Alpn::Grpc).into_stream();
            builder
                .serve_with_incoming_shutdown(incoming, stopped)
                .await
        }
        // The accept sets TCP_NODELAY: without it a small answer waits for the client's
        // delayed ACK (Nagle), 40 ms added to every call on loopback.
        None => {
            builder
                .serve_with_incoming_shutdown(listener.into_stream(), stopped)
                .await
        }
    };
    served.context("serving gRPC")
}

/// `listener` under the configured connection caps.
fn capped(state: &AppState, listener: TcpListener, name: &str) -> CappedListener {
    let server = &state.config.server;
    CappedListener {
        listener,
        limits: ConnectionLimits::new(
            server.max_connections,
            server.max_connections_per_client,
            state.metrics.connections_refused(name),
        ),
    }
}

async fn run_http(
    state: Arc<AppState>,
    listener: TcpListener,
    tls: Option<Arc<Tls>>,
    stopped: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let router = crate::http::router(state.clone());
    let header_read_timeout = Duration::from_millis(state.config.server.header_read_timeout_ms);
    let listener = capped(&state, listener, "http");
    // Requests carry the connection's peer: its address, and over TLS the client's
    // certificate (TlsPeer).
    match tls {
        Some(tls) => {
            let listener = tls.accept(listener, Alpn::Http);
            crate::http::serve::serve(listener, router, header_read_timeout, stopped).await;
        }
        None => crate::http::serve::serve(listener, router, header_read_timeout, stopped).await,
    }
    Ok(())
}
