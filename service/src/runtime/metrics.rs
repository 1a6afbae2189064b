//! Prometheus metrics, named `rovis_<thing>_<unit>` with labels for RPC, route and camera.

use prometheus::{
    HistogramOpts, HistogramVec, IntCounter, IntCounterVec, IntGauge, Opts, Registry, TextEncoder,
};

/// Latency buckets from 1 ms (a cached frame) to 30 s (the default request timeout).
const LATENCY_BUCKETS_SECONDS: &[f64] = &[
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0,
];

#[derive(Debug, Clone)]
pub struct Metrics {
    registry: Registry,
    grpc_requests: IntCounterVec,
    grpc_latency: HistogramVec,
    http_requests: IntCounterVec,
    http_latency: HistogramVec,
    opcua_calls: IntCounterVec,
    opcua_latency: HistogramVec,
    frames_captured: IntCounterVec,
    frames_dropped: IntCounterVec,
    reconnects: IntCounterVec,
    incomplete_frames: IntCounterVec,
    packets: IntCounterVec,
    shed: IntCounterVec,
    denied: IntCounterVec,
    connections_refused: IntCounterVec,
    inspections: IntCounterVec,
    inspection_latency: HistogramVec,
    history_write_failures: IntCounter,
    trial_inspections: IntCounter,
    tls_reloads: IntCounterVec,
    mqtt_published: IntCounter,
    mqtt_dropped: IntCounter,
    /// 1 while the MQTT broker is connected.
    pub mqtt_connected: IntGauge,
    pub live_view_frames: IntCounterVec,
    pub live_view_viewers: IntGauge,
    pub live_view_encoders: IntGauge,
    pub streams_open: IntGauge,
    pub cpu_jobs_queued: IntGauge,
    pub cpu_jobs_active: IntGauge,
    /// Pixels of the inspection templates held decoded (`storage.decoded_template_pixels`).
    pub templates_decoded_pixels: IntGauge,
    pub archive: ArchiveMetrics,
}

/// The replay archive's writer: what it kept, what it could not, what it holds.
#[derive(Debug, Clone)]
pub struct ArchiveMetrics {
    pub written: IntCounter,
    /// Not archived: the writer's queue was full, or the write failed.
    pub dropped: IntCounter,
    pub evicted: IntCounter,
    pub bytes: IntGauge,
}

impl Metrics {
    pub fn new() -> Result<Self, prometheus::Error> {
        let registry = Registry::new();
        let counter =
            |name: &str, help: &str, labels: &[&str]| -> Result<IntCounterVec, prometheus::Error> {
                let metric = IntCounterVec::new(Opts::new(name, help), labels)?;
                registry.register(Box::new(metric.clone()))?;
                Ok(metric)
            };
        let histogram =
            |name: &str, help: &str, labels: &[&str]| -> Result<HistogramVec, prometheus::Error> {
                let metric = HistogramVec::new(
                    HistogramOpts::new(name, help).buckets(LATENCY_BUCKETS_SECONDS.to_vec()),
                    labels,
                )?;
                registry.register(Box::new(metric.clone()))?;
                Ok(metric)
            };
        let single = |name: &str, help: &str| -> Result<IntCounter, prometheus::Error> {
            let metric = IntCounter::new(name, help)?;
            registry.register(Box::new(metric.clone()))?;
            Ok(metric)
        };
        let gauge = |name: &str, help: &str| -> Result<IntGauge, prometheus::Error> {
            let metric = IntGauge::new(name, help)?;
            registry.register(Box::new(metric.clone()))?;
            Ok(metric)
        };
        Ok(Self {
            grpc_requests: counter(
                "rovis_grpc_requests_total",
                "gRPC requests by method and status code",
                &["method", "code"],
            )?,
            grpc_latency: histogram(
                "rovis_grpc_request_duration_seconds",
                "gRPC time to response headers",
                &["method"],
            )?,
            http_requests: counter(
                "rovis_http_requests_total",
                "HTTP requests by route and status",
                &["route", "status"],
            )?,
            http_latency: histogram(
                "rovis_http_request_duration_seconds",
                "HTTP request latency",
                &["route"],
            )?,
            frames_captured: counter(
                "rovis_camera_frames_captured_total",
                "Frames delivered by each camera",
                &["camera"],
            )?,
            frames_dropped: counter(
                "rovis_camera_frames_dropped_total",
                "Frame periods without a frame: failed captures and overruns",
                &["camera"],
            )?,
            reconnects: counter(
                "rovis_camera_reconnects_total",
                "Failed attempts to (re)open a camera",
                &["camera"],
            )?,
            incomplete_frames: counter(
                "rovis_camera_incomplete_frames_total",
                "Frames a GenICam camera delivered incomplete (packets missing after resends, timed out), skipped and never inspected",
                &["camera"],
            )?,
            packets: counter(
                "rovis_camera_packets_total",
                "GigE Vision stream packets by event: missing (seen lost), resend_requested, resent (recovered)",
                &["camera", "event"],
            )?,
            opcua_calls: counter(
                "rovis_opcua_calls_total",
                "OPC UA method calls by method and status (Good, BadInvalidArgument, ...)",
                &["method", "status"],
            )?,
            opcua_latency: histogram(
                "rovis_opcua_call_duration_seconds",
                "OPC UA method call latency by method",
                &["method"],
            )?,
            shed: counter(
                "rovis_requests_shed_total",
                "Requests refused at the concurrency limit",
                &["protocol"],
            )?,
            denied: counter(
                "rovis_permission_denied_total",
                "Calls refused because the caller's role may not make them, by operation",
                &["operation"],
            )?,
            connections_refused: counter(
                "rovis_connections_refused_total",
                "Connections closed at once: their listener or their client address was at its cap",
                &["listener"],
            )?,
            inspections: counter(
                "rovis_inspections_total",
                "Inspections by task and verdict (pass or fail)",
                &["task", "verdict"],
            )?,
            inspection_latency: histogram(
                "rovis_inspection_duration_seconds",
                "Time to run an inspection task on an image, by task",
                &["task"],
            )?,
            history_write_failures: single(
                "rovis_history_write_failures_total",
                "Inspection results answered but not kept in the history (store write failed)",
            )?,
            trial_inspections: single(
                "rovis_trial_inspections_total",
                "Inspections answered as trials (overrides, an upload, a version not active): not in rovis_inspections_total",
            )?,
            tls_reloads: counter(
                "rovis_tls_reloads_total",
                "TLS certificate reloads on SIGHUP, by result (ok, or failed: the old one stays)",
                &["result"],
            )?,
            mqtt_published: single(
                "rovis_mqtt_published_total",
                "Inspection results handed to the MQTT broker connection",
            )?,
            mqtt_dropped: single(
                "rovis_mqtt_dropped_total",
                "Inspection results not published: the queue for an absent broker was full",
            )?,
            mqtt_connected: gauge(
                "rovis_mqtt_connected",
                "1 while the MQTT broker is connected (0 also when MQTT is off)",
            )?,
            live_view_frames: counter(
                "rovis_live_view_frames_encoded_total",
                "Live-view JPEG frames encoded, once per camera eye whatever the viewers",
                &["camera"],
            )?,
            live_view_viewers: gauge("rovis_live_view_viewers", "Live-view streams open")?,
            live_view_encoders: gauge(
                "rovis_live_view_encoders",
                "Live-view encoders running (one per camera eye watched)",
            )?,
            streams_open: gauge(
                "rovis_streams_open",
                "Server streams open (frames, tracking, monitors, centring, calibration)",
            )?,
            cpu_jobs_queued: gauge("rovis_cpu_jobs_queued", "CPU jobs waiting for a worker")?,
            cpu_jobs_active: gauge("rovis_cpu_jobs_active", "CPU jobs running")?,
            templates_decoded_pixels: gauge(
                "rovis_templates_decoded_pixels",
                "Pixels of the inspection templates held decoded, with the copies searches derived from them, within storage.decoded_template_pixels",
            )?,
            archive: ArchiveMetrics {
                written: single(
                    "rovis_archive_written_total",
                    "Production results written to the replay archive with their frame",
                )?,
                dropped: single(
                    "rovis_archive_dropped_total",
                    "Results the archive policy keeps that were not archived (the writer's queue full, or the write failed)",
                )?,
                evicted: single(
                    "rovis_archive_evicted_total",
                    "Archived results removed, oldest first, to stay within inspection.archive_max_mb",
                )?,
                bytes: gauge(
                    "rovis_archive_bytes",
                    "Bytes the replay archive holds (frames and answers)",
                )?,
            },
            registry,
        })
    }

    pub fn camera(&self, camera: &str) -> CameraMetrics {
        CameraMetrics {
            frames_captured: self.frames_captured.with_label_values(&[camera]),
            frames_dropped: self.frames_dropped.with_label_values(&[camera]),
            reconnects: self.reconnects.with_label_values(&[camera]),
            incomplete_frames: self.incomplete_frames.with_label_values(&[camera]),
            missing_packets: self.packets.with_label_values(&[camera, "missing"]),
            resend_requests: self
                .packets
                .with_label_values(&[camera, "resend_requested"]),
            resent_packets: self.packets.with_label_values(&[camera, "resent"]),
        }
    }

    pub fn observe_grpc(&self, method: &str, code: &str, seconds: f64) {
        self.grpc_requests.with_label_values(&[method, code]).inc();
        self.grpc_latency
            .with_label_values(&[method])
            .observe(seconds);
    }

    pub fn observe_http(&self, route: &str, status: u16, seconds: f64) {
        self.http_requests
            .with_label_values(&[route, &status.to_string()])
            .inc();
        self.http_latency
            .with_label_values(&[route])
            .observe(seconds);
    }

    pub fn observe_opcua(&self, method: &str, status: &str, seconds: f64) {
        self.opcua_calls.with_label_values(&[method, status]).inc();
        self.opcua_latency
            .with_label_values(&[method])
            .observe(seconds);
    }

    /// One finished inspection (Inspect or MonitorInspections).
    pub fn observe_inspection(&self, task: &str, passed: bool, seconds: f64) {
        let verdict = if passed { "pass" } else { "fail" };
        self.inspections.with_label_values(&[task, verdict]).inc();
        self.inspection_latency
            .with_label_values(&[task])
            .observe(seconds);
    }

    /// Drops a deleted task's series: a cell that creates and deletes tasks (a new product a
    /// week, test tasks) must not grow the exposition for ever.
    pub fn forget_task(&self, task: &str) {
        for verdict in ["pass", "fail"] {
            let _ = self.inspections.remove_label_values(&[task, verdict]);
        }
        let _ = self.inspection_latency.remove_label_values(&[task]);
    }

    /// An inspection answered as a trial: not the line's verdict, so not counted by task and
    /// verdict.
    pub fn trial_inspected(&self) {
        self.trial_inspections.inc();
    }

    /// An inspection whose result could not be kept (its verdict was answered all the same).
    pub fn history_write_failed(&self) {
        self.history_write_failures.inc();
    }

    pub fn tls_reloaded(&self, ok: bool) {
        self.tls_reloads
            .with_label_values(&[if ok { "ok" } else { "failed" }])
            .inc();
    }

    pub fn mqtt_published(&self) {
        self.mqtt_published.inc();
    }

    pub fn mqtt_dropped(&self) {
        self.mqtt_dropped.inc();
    }

    pub fn shed(&self, protocol: &str) {
        self.shed.with_label_values(&[protocol]).inc();
    }

    /// One call refused by the role table.
    pub fn denied(&self, operation: &str) {
        self.denied.with_label_values(&[operation]).inc();
    }

    /// The counter of connections `listener` (grpc, http) refused at its caps.
    pub fn connections_refused(&self, listener: &str) -> IntCounter {
        self.connections_refused.with_label_values(&[listener])
    }

    /// The Prometheus text exposition of every metric.
    pub fn render(&self) -> Result<String, prometheus::Error> {
        TextEncoder::new().encode_to_string(&self.registry.gather())
    }
}

/// Counters one camera's actor updates.
#[derive(Debug, Clone)]
pub struct CameraMetrics {
    pub frames_captured: IntCounter,
    pub frames_dropped: IntCounter,
    pub reconnects: IntCounter,
    pub incomplete_frames: IntCounter,
    pub missing_packets: IntCounter,
    pub resend_requests: IntCounter,
    pub resent_packets: IntCounter,
}

/// Counts one thing in a gauge while it lives (a waiting or running job, an open stream), so
/// that a cancelled wait or a stream whose client went away is uncounted too.
#[derive(Debug)]
pub struct GaugeGuard(IntGauge);

impl GaugeGuard {
    pub fn new(gauge: &IntGauge) -> Self {
        gauge.inc();
        Self(gauge.clone())
    }
}

impl Drop for GaugeGuard {
    fn drop(&mut self) {
        self.0.dec();
    }
}
