//! Inspection results to an MQTT broker, for a line's historian or MES: each result as proto3
//! JSON on `{prefix}/{cell}/results/{task}` (QoS 1), and a retained `{prefix}/{cell}/status`
//! of `online`, with `offline` as the last will (the broker says it when rovisd vanishes).
//!
//! Inspection never waits for the broker: results go into a bounded queue that a task drains
//! while connected; a result that finds the queue full is dropped and counted. The connection
//! is retried with a doubling backoff, and the broker keeps the session, so results handed over
//! just before a disconnect are sent again after it.

use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use rovis_proto::rovis::v1 as pb;
use rumqttc::{AsyncClient, Event, LastWill, MqttOptions, Packet, QoS};
use serde::Serialize;
use tokio::sync::{mpsc, watch};
use tracing::{info, warn};

use crate::config::{ConfigError, MqttConfig};
use crate::runtime::metrics::Metrics;

/// The first wait before connecting again; it doubles up to [`MAX_BACKOFF`].
const FIRST_BACKOFF: Duration = Duration::from_millis(250);
const MAX_BACKOFF: Duration = Duration::from_secs(15);
/// Requests the client library holds between this module's queue and the socket.
const CLIENT_CAPACITY: usize = 16;
/// Seconds the broker is given to answer a connection attempt.
const CONNECT_TIMEOUT_S: u64 = 5;
/// How long shutdown waits for `offline` to reach the broker.
const GOODBYE_WAIT: Duration = Duration::from_secs(1);

const ONLINE: &str = "online";
const OFFLINE: &str = "offline";

/// One message waiting for the broker.
#[derive(Debug)]
struct Outgoing {
    topic: String,
    payload: Vec<u8>,
}

/// What /readyz reports of the broker (an open route: not the broker's address).
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct MqttStatus {
    pub connected: bool,
    /// Why the last attempt failed or the connection ended; empty while none has.
    pub last_error: String,
}

/// The publisher: cheap to call from any inspection; `None` in [`crate::state::AppState`]
/// when MQTT is off.
#[derive(Debug)]
pub struct Mqtt {
    config: MqttConfig,
    queue: mpsc::Sender<Outgoing>,
    client: AsyncClient,
    metrics: Metrics,
    /// Whether the broker is connected, as the connection task last said.
    connected: watch::Receiver<bool>,
    /// Why the last attempt failed or the connection ended.
    last_error: Arc<Mutex<String>>,
    /// Turns true at shutdown: the connection task ends, connected or not.
    stopping: watch::Sender<bool>,
}

impl Mqtt {
    /// Starts the connection task; returns at once, connected or not.
    pub fn start(config: &MqttConfig, metrics: Metrics) -> Result<Arc<Self>, ConfigError> {
        let (host, port) = config.broker_address()?;
        let mut options = MqttOptions::new(config.client_id(), host, port);
        options
            .set_keep_alive(Duration::from_secs(config.keep_alive_s))
            .set_clean_session(false)
            .set_last_will(LastWill::new(
                config.status_topic(),
                OFFLINE,
                QoS::AtLeastOnce,
                true,
            ));
        if let Some(username) = &config.username {
            options.set_credentials(username, config.password()?.unwrap_or_default());
        }
        let (client, mut eventloop) = AsyncClient::new(options, CLIENT_CAPACITY);
        eventloop
            .network_options
            .set_connection_timeout(CONNECT_TIMEOUT_S);
        let (queue, mut waiting) = mpsc::channel::<Outgoing>(config.buffer);
        let last_error = Arc::new(Mutex::new(String::new()));
        let (connected_sender, mut connected) = watch::channel(false);
        let up = connected.clone();
        let (stopping, mut stopped) = watch::channel(false);
        let mqtt = Arc::new(Self {
            config: config.clone(),
            queue,
            client: client.clone(),
            metrics: metrics.clone(),
            connected: connected.clone(),
            last_error: last_error.clone(),
            stopping,
        });
        // The connection: polled without pause (the library sends and reconnects from here).
        let status_topic = config.status_topic();
        let broker = config.broker.clone();
        let driver_client = client.clone();
        let driver_metrics = metrics.clone();
        // The connection state, said once: to the drain, /readyz and the gauge.
        let report = move |up: bool, error: Option<String>| {
            if let Some(error) = error {
                *last_error.lock().unwrap_or_else(PoisonError::into_inner) = error;
            }
            driver_metrics.mqtt_connected.set(i64::from(up));
            let _ = connected_sender.send(up);
        };
        tokio::spawn(async move {
            let mut backoff = FIRST_BACKOFF;
            loop {
                let polled = tokio::select! {
                    polled = eventloop.poll() => polled,
                    _ = stopped.wait_for(|stop| *stop) => return,
                };
                match polled {
                    Ok(Event::Incoming(Packet::ConnAck(_))) => {
                        backoff = FIRST_BACKOFF;
                        info!(%broker, "MQTT broker connected");
                        report(true, None);
                        // Retained, so a subscriber arriving later hears it too.
                        if let Err(error) =
                            driver_client.try_publish(&status_topic, QoS::AtLeastOnce, true, ONLINE)
                        {
                            warn!(%error, "MQTT status could not be queued");
                        }
                    }
                    Ok(Event::Outgoing(rumqttc::Outgoing::Disconnect)) => {
                        report(false, None);
                        return;
                    }
                    Ok(_) => {}
                    Err(error) => {
                        if *up.borrow() {
                            warn!(%broker, %error, "MQTT connection lost; retrying");
                        }
                        report(false, Some(error.to_string()));
                        tokio::select! {
                            () = tokio::time::sleep(backoff) => {}
                            _ = stopped.wait_for(|stop| *stop) => return,
                        }
                        backoff = (backoff * 2).min(MAX_BACKOFF);
                    }
                }
            }
        });
        // The queue's drain: hands results to the library only while connected, so that
        // while the broker is away they wait (bounded) here.
        tokio::spawn(async move {
            loop {
                if connected.wait_for(|up| *up).await.is_err() {
                    return;
                }
                let Some(message) = waiting.recv().await else {
                    return;
                };
                // The connection may have dropped while this waited for a result: the result
                // then waits here, not in the client library's channel.
                if connected.wait_for(|up| *up).await.is_err() {
                    return;
                }
                match client
                    .publish(message.topic, QoS::AtLeastOnce, false, message.payload)
                    .await
                {
                    Ok(()) => metrics.mqtt_published(),
                    Err(error) => {
                        warn!(%error, "MQTT publish refused by the client; dropped");
                        metrics.mqtt_dropped();
                    }
                }
            }
        });
        Ok(mqtt)
    }

    /// Queues an inspection result; never waits. A full queue drops it (counted).
    pub fn publish_result(&self, response: &pb::InspectResponse) {
        let payload = match serde_json::to_vec(response) {
            Ok(payload) => payload,
            Err(error) => {
                warn!(%error, "an inspection result could not be encoded for MQTT");
                self.metrics.mqtt_dropped();
                return;
            }
        };
        let message = Outgoing {
            topic: self.config.results_topic(&response.task),
            payload,
        };
        if self.queue.try_send(message).is_err() {
            self.metrics.mqtt_dropped();
        }
    }

    pub fn status(&self) -> MqttStatus {
        MqttStatus {
            connected: *self.connected.borrow(),
            last_error: self
                .last_error
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .clone(),
        }
    }

    /// Says `offline` (retained) and disconnects cleanly when connected (waiting at most
    /// [`GOODBYE_WAIT`]), then ends the connection task.
    pub async fn stop(&self) {
        if *self.connected.borrow() {
            let goodbye = async {
                let _ = self
                    .client
                    .publish(self.config.status_topic(), QoS::AtLeastOnce, true, OFFLINE)
                    .await;
                let _ = self.client.disconnect().await;
                // Down once the disconnect has gone out (after the status, sent before it).
                let _ = self.connected.clone().wait_for(|up| !*up).await;
            };
            let _ = tokio::time::timeout(GOODBYE_WAIT, goodbye).await;
        }
        let _ = self.stopping.send(true);
    }
}
