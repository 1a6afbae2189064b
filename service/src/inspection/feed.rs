//! Every inspection result, whichever path made it (Inspect, a monitor, a trigger), to whoever
//! listens in the process: the OPC UA server's ResultManagement and ResultReady event.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use tokio::sync::broadcast;

/// Results a slow listener may fall behind by before it misses some (it is told how many).
const BACKLOG: usize = 256;

#[derive(Debug)]
pub struct ResultFeed {
    sender: broadcast::Sender<Arc<pb::InspectResponse>>,
}

impl Default for ResultFeed {
    fn default() -> Self {
        Self {
            sender: broadcast::channel(BACKLOG).0,
        }
    }
}

impl ResultFeed {
    /// Sends `result` (without its overlay) to the listeners; costs nothing without one.
    pub fn publish(&self, result: &pb::InspectResponse) {
        if self.sender.receiver_count() > 0 {
            let _ = self.sender.send(Arc::new(result.clone()));
        }
    }

    pub fn subscribe(&self) -> broadcast::Receiver<Arc<pb::InspectResponse>> {
        self.sender.subscribe()
    }
}
