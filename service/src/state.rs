//! What every handler shares.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::watch;

use crate::cameras::CameraRegistry;
use crate::config::Config;
use crate::runtime::cpu::CpuPool;
use crate::runtime::gate::Gate;
use crate::runtime::metrics::Metrics;
use crate::segmentation::object_classes::ObjectClasses;

/// Share of a client's deadline a wait may use; the rest carries the answer back.
const DEADLINE_SHARE: f64 = 0.8;

#[derive(Debug)]
pub struct AppState {
    pub config: Config,
    pub cameras: CameraRegistry,
    pub cpu: CpuPool,
    pub metrics: Metrics,
    pub gate: Arc<Gate>,
    /// Shape classes known to the recogniser: built-in references and taught examples.
    pub classes: ObjectClasses,
    /// Containers of the World Model, with their models' features.
    pub containers: crate::containers::Containers,
    /// Inspection templates (decoded) over the store's tasks.
    pub inspection: crate::inspection::Inspection,
    /// The World Model's scene: the objects Reconstruct found, in the base frame.
    pub scene: Arc<crate::scene::SceneKeeper>,
    /// The database of what users create.
    pub store: Arc<crate::store::Store>,
    /// Uploads decoded lately, by their bytes' hash (an editor sends one frame per edit).
    pub uploads: Arc<crate::cameras::uploads::DecodedUploads>,
    /// The live views' shared encoders.
    pub live_views: crate::cameras::live_view::LiveViews,
    /// Inspection results to the MQTT broker; `None` when `[mqtt]` is off.
    pub mqtt: Option<Arc<crate::mqtt::Mqtt>>,
    /// Turns true when the server starts shutting down; long-lived streams end on it.
    pub shutting_down: watch::Receiver<bool>,
}

impl AppState {
    /// How long the running request may wait for a frame: the configured wait, shortened to
    /// most of what is left of its deadline (the gate's, from the client's grpc-timeout or the
    /// server's request timeout) so that the client hears why (UNAVAILABLE and the camera's
    /// state) rather than only that its deadline passed. Streams have no deadline.
    pub fn frame_wait(&self) -> Duration {
        let configured = Duration::from_millis(self.config.server.frame_wait_ms);
        crate::runtime::cpu::JobContext::current()
            .deadline
            .map_or(configured, |deadline| {
                let left = deadline.saturating_duration_since(std::time::Instant::now());
                configured.min(left.mul_f64(DEADLINE_SHARE))
            })
    }
}
