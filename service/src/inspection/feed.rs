//! Every inspection result, whichever path made it (Inspect, a monitor, a trigger), to whoever
//! listens in the process: the OPC UA server's ResultManagement and ResultReady event; and the
//! tasks deleted, whose result objects the OPC UA server removes.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use tokio::sync::broadcast;

/// Results a slow listener may fall behind by before it misses some (it is told how many).
const BACKLOG: usize = 256;

/// What a listener hears.
#[derive(Debug, Clone)]
pub enum FeedEvent {
    Result(Arc<pb::InspectResponse>),
    /// A task and every version of it were deleted.
    TaskDeleted(Arc<str>),
}

#[derive(Debug)]
pub struct ResultFeed {
    sender: broadcast::Sender<FeedEvent>,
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
            let _ = self
                .sender
                .send(FeedEvent::Result(Arc::new(result.clone())));
        }
    }

    pub fn task_deleted(&self, task: &str) {
        let _ = self.sender.send(FeedEvent::TaskDeleted(Arc::from(task)));
    }

    pub fn subscribe(&self) -> broadcast::Receiver<FeedEvent> {
        self.sender.subscribe()
    }
}
