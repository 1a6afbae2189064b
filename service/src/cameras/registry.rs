//! Every configured camera by id: one actor each, started together and stopped together.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::{ActorTiming, CameraHandle, DriverFactory, actor, driver_factory, lock};
use crate::config::CameraConfig;
use crate::error::ServiceError;
use crate::runtime::metrics::Metrics;

/// Every configured camera, by id.
#[derive(Debug)]
pub struct CameraRegistry {
    cameras: BTreeMap<String, CameraHandle>,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
    /// Set at shutdown; every actor checks it between captures.
    stop: Arc<AtomicBool>,
}

impl CameraRegistry {
    /// Starts one actor per configured camera.
    pub fn start(configs: &[CameraConfig], metrics: &Metrics) -> Result<Self, ServiceError> {
        let mut drivers = Vec::with_capacity(configs.len());
        for config in configs {
            drivers.push((config.clone(), driver_factory(config)?));
        }
        Self::start_with_drivers(drivers, metrics)
    }

    /// Starts actors over the given drivers: the seam tests use to inject a failing device.
    pub fn start_with_drivers(
        drivers: Vec<(CameraConfig, DriverFactory)>,
        metrics: &Metrics,
    ) -> Result<Self, ServiceError> {
        let mut cameras = BTreeMap::new();
        let mut threads = Vec::new();
        let stop = Arc::new(AtomicBool::new(false));
        for (config, factory) in drivers {
            let timing = ActorTiming {
                frame_period: Duration::from_secs_f64(1.0 / config.frame_rate_hz()),
                keep_warm: Duration::from_millis(config.keep_warm_ms),
                reconnect_initial: Duration::from_millis(config.reconnect_initial_ms),
                reconnect_max: Duration::from_millis(config.reconnect_max_ms),
            };
            let (handle, thread) = actor::spawn(
                &config,
                factory,
                timing,
                metrics.camera(&config.id),
                stop.clone(),
            )?;
            cameras.insert(config.id.clone(), handle);
            threads.push(thread);
        }
        Ok(Self {
            cameras,
            threads: Mutex::new(threads),
            stop,
        })
    }

    /// The camera called `id`, or NOT_FOUND naming the cameras there are.
    pub fn get(&self, id: &str) -> Result<&CameraHandle, ServiceError> {
        self.cameras
            .get(id)
            .ok_or_else(|| ServiceError::UnknownCamera {
                id: id.to_owned(),
                known: self.cameras.keys().cloned().collect(),
            })
    }

    pub fn all(&self) -> impl Iterator<Item = &CameraHandle> {
        self.cameras.values()
    }

    /// Ready when every camera has delivered at least one frame.
    pub fn all_delivered(&self) -> bool {
        self.cameras.values().all(|camera| {
            let health = camera.health();
            // A triggered camera delivers on triggers only: armed and answering counts.
            health.frames_captured > 0 || health.state == crate::cameras::CameraState::Streaming
        })
    }

    /// Stops every actor and waits for their threads (each finishes its current capture).
    pub fn shutdown(&self) {
        self.stop.store(true, Ordering::SeqCst);
        let threads = std::mem::take(&mut *lock(&self.threads));
        for thread in threads {
            let _ = thread.join();
        }
    }
}
