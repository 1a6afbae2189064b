//! How many connections a listener holds open, in all and per client address.
//!
//! A connection costs a file descriptor and a task before it has sent a single request, and
//! one that sends half a request line and stops costs them for as long as it stays. With no
//! cap, a thousand such connections from one address decide when the robot and the health
//! checks are locked out, not the request limits. So each listener admits at most
//! `server.max_connections` connections, and one client address at most
//! `server.max_connections_per_client` of them (well below the first, so the health checks
//! and the robot still get in while one address is at its cap); a connection beyond either is
//! closed as soon as it is accepted. What bounds how long a silent connection stays is the
//! HTTP header-read timeout (`http/serve.rs`) and the TLS handshake timeout.

use std::collections::HashMap;
use std::io;
use std::net::{IpAddr, SocketAddr};
use std::pin::Pin;
use std::sync::{Arc, Mutex, PoisonError};
use std::task::{Context, Poll};

use prometheus::IntCounter;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};

/// One listener's caps and what it holds.
#[derive(Debug)]
pub struct ConnectionLimits {
    total: usize,
    per_client: usize,
    open: Mutex<Open>,
    refused: IntCounter,
}

#[derive(Debug, Default)]
struct Open {
    all: usize,
    by_client: HashMap<IpAddr, usize>,
}

impl ConnectionLimits {
    pub fn new(total: u32, per_client: u32, refused: IntCounter) -> Arc<Self> {
        Arc::new(Self {
            total: total as usize,
            per_client: per_client as usize,
            open: Mutex::default(),
            refused,
        })
    }

    fn open(&self) -> std::sync::MutexGuard<'_, Open> {
        self.open.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// A place for a connection just accepted from `client`, or `None`: close it.
    pub fn admit(self: &Arc<Self>, client: IpAddr) -> Option<ConnectionSlot> {
        let mut open = self.open();
        let mine = open.by_client.get(&client).copied().unwrap_or(0);
        if open.all >= self.total || mine >= self.per_client {
            drop(open);
            self.refused.inc();
            return None;
        }
        open.all += 1;
        open.by_client.insert(client, mine + 1);
        Some(ConnectionSlot {
            limits: self.clone(),
            client,
        })
    }
}

/// A connection's place under its listener's caps, given back when the connection closes.
#[derive(Debug)]
pub struct ConnectionSlot {
    limits: Arc<ConnectionLimits>,
    client: IpAddr,
}

impl Drop for ConnectionSlot {
    fn drop(&mut self) {
        let mut open = self.limits.open();
        open.all -= 1;
        if let Some(count) = open.by_client.get_mut(&self.client) {
            *count -= 1;
            if *count == 0 {
                open.by_client.remove(&self.client);
            }
        }
    }
}

/// A stream holding its slot: reads and writes go to the stream, and the slot is given back
/// when it is dropped (the connection closed, by either side).
#[derive(Debug)]
pub struct Held<S> {
    io: S,
    _slot: ConnectionSlot,
}

impl<S> Held<S> {
    pub fn get_ref(&self) -> &S {
        &self.io
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for Held<S> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        context: &mut Context<'_>,
        buffer: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        Pin::new(&mut self.io).poll_read(context, buffer)
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for Held<S> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        context: &mut Context<'_>,
        buffer: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.io).poll_write(context, buffer)
    }

    fn poll_flush(mut self: Pin<&mut Self>, context: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.io).poll_flush(context)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, context: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.io).poll_shutdown(context)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        context: &mut Context<'_>,
        buffers: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.io).poll_write_vectored(context, buffers)
    }

    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }
}

impl tonic::transport::server::Connected for Held<TcpStream> {
    type ConnectInfo = tonic::transport::server::TcpConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.io.connect_info()
    }
}

/// The next connection of `listener` that its caps admit, with TCP_NODELAY set (small
/// answers must not wait for the client's delayed ACK). Accept errors (out of file
/// descriptors) are waited out, not spun on.
pub async fn accept(
    listener: &TcpListener,
    limits: &Arc<ConnectionLimits>,
) -> (Held<TcpStream>, SocketAddr) {
    loop {
        match listener.accept().await {
            Ok((stream, peer)) => {
                // Refused: dropped here, which closes it.
                if let Some(slot) = limits.admit(peer.ip()) {
                    let _ = stream.set_nodelay(true);
                    return (
                        Held {
                            io: stream,
                            _slot: slot,
                        },
                        peer,
                    );
                }
            }
            Err(error) => {
                tracing::warn!(%error, "accepting a connection failed");
                tokio::time::sleep(std::time::Duration::from_millis(50)).await;
            }
        }
    }
}

/// A plain TCP listener under caps, for `axum::serve`-style loops and tonic (as a stream).
#[derive(Debug)]
pub struct CappedListener {
    pub listener: TcpListener,
    pub limits: Arc<ConnectionLimits>,
}

impl CappedListener {
    /// For tonic's `serve_with_incoming`: the admitted connections, never an error.
    pub fn into_stream(self) -> impl futures::Stream<Item = Result<Held<TcpStream>, io::Error>> {
        futures::stream::unfold(self, |capped| async move {
            let (stream, _) = accept(&capped.listener, &capped.limits).await;
            Some((Ok(stream), capped))
        })
    }
}

impl axum::serve::Listener for CappedListener {
    type Io = Held<TcpStream>;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        accept(&self.listener, &self.limits).await
    }

    fn local_addr(&self) -> io::Result<Self::Addr> {
        self.listener.local_addr()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_client_is_held_below_the_listener_cap_and_slots_come_back() {
        let limits = ConnectionLimits::new(3, 2, IntCounter::new("r", "r").unwrap());
        let crowd: IpAddr = "127.0.0.2".parse().unwrap();
        let robot: IpAddr = "127.0.0.1".parse().unwrap();
        let first = limits.admit(crowd).expect("first");
        let _second = limits.admit(crowd).expect("second");
        assert!(
            limits.admit(crowd).is_none(),
            "a third from the same address"
        );
        let robot_slot = limits.admit(robot).expect("another address still gets in");
        assert!(
            limits.admit("127.0.0.3".parse().unwrap()).is_none(),
            "the listener is full"
        );
        drop(first);
        assert!(
            limits.admit(crowd).is_some(),
            "a closed connection gives its slot back"
        );
        drop(robot_slot);
        assert_eq!(limits.refused.get(), 2);
    }
}
