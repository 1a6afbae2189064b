//! How a server stream's producer runs: spawned holding its slot under `server.max_streams`
//! ([`StreamPermit`]), sending into a bounded channel that the gRPC and HTTP adapters read.
//! The slot is given back when the producer ends, whether it finished, failed or its client
//! went away, so open streams are counted as long as they cost anything.

use std::future::Future;

use tokio::sync::mpsc;

use crate::error::ServiceError;
use crate::runtime::cpu::JobContext;
use crate::runtime::gate::StreamPermit;

/// What a stream's producer sends: messages, or the error that ends the stream.
pub type StreamSender<T> = mpsc::Sender<Result<T, ServiceError>>;
/// What the adapters read.
pub type StreamReceiver<T> = mpsc::Receiver<Result<T, ServiceError>>;

/// Spawns `produce` with its permit. `capacity` is how many messages may wait for a slow
/// reader; 1 keeps a producer of frames at the newest one. The producer's CPU jobs are
/// scheduled after every request's ([`JobContext::STREAM`]).
pub fn spawn<T, F>(
    permit: StreamPermit,
    capacity: usize,
    produce: impl FnOnce(StreamSender<T>) -> F,
) -> StreamReceiver<T>
where
    T: Send + 'static,
    F: Future<Output = ()> + Send + 'static,
{
    let (sender, receiver) = mpsc::channel(capacity);
    let producer = produce(sender);
    tokio::spawn(JobContext::STREAM.scope(async move {
        let _permit = permit;
        producer.await;
    }));
    receiver
}
