//! TLS for the gRPC and HTTP listeners, one acceptor for both: the certificate (and the client
//! CA with its revocation lists, when clients must show a certificate) read from files,
//! reloaded on SIGHUP without dropping a connection (handshakes after the reload use the new
//! files; connections made before keep theirs), handshakes done off the accept loop with a
//! deadline so a slow or silent client holds up nobody, and TCP_NODELAY on every connection.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, PoisonError, RwLock};
use std::time::Duration;

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, CertificateRevocationListDer, PrivateKeyDer};
use rustls::server::WebPkiClientVerifier;
use tokio::net::TcpStream;
use tokio::sync::{Semaphore, mpsc};
use tokio_rustls::server::TlsStream;

use crate::config::TlsConfig;
use crate::runtime::connections::{self, CappedListener, Held};
use crate::runtime::metrics::Metrics;

/// How long a client has to finish its handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);
/// Handshakes in progress at once, per listener; more connections wait to be accepted.
const MAX_HANDSHAKES: usize = 256;
/// Connections handed over but not yet taken by the server.
const READY_QUEUE: usize = 64;

/// The files TLS is made of.
#[derive(Debug, Clone)]
struct Files {
    cert: PathBuf,
    key: PathBuf,
    client_ca: Option<PathBuf>,
    client_crl: Option<PathBuf>,
}

/// Which protocols a listener offers in ALPN.
#[derive(Debug, Clone, Copy)]
pub enum Alpn {
    /// gRPC: HTTP/2 only.
    Grpc,
    /// The HTTP API: HTTP/2 and HTTP/1.1.
    Http,
}

impl Alpn {
    fn protocols(self) -> Vec<Vec<u8>> {
        match self {
            Alpn::Grpc => vec![b"h2".to_vec()],
            Alpn::Http => vec![b"h2".to_vec(), b"http/1.1".to_vec()],
        }
    }
}

/// The TLS settings in force, shared by both listeners and replaced whole on reload.
#[derive(Debug)]
pub struct Tls {
    files: Files,
    grpc: RwLock<Arc<rustls::ServerConfig>>,
    http: RwLock<Arc<rustls::ServerConfig>>,
}

fn read_error(what: &str, path: &std::path::Path, error: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{what} {}: {error}", path.display())
}

/// Every PEM object of one kind in the file `key` names (`what` says which kind, for the
/// error); an error naming the key when the file does not read or holds none.
fn pem_objects<T: PemObject>(
    key: &str,
    path: &std::path::Path,
    what: &str,
) -> anyhow::Result<Vec<T>> {
    let objects = T::pem_file_iter(path)
        .and_then(|objects| objects.collect::<Result<Vec<_>, _>>())
        .map_err(|error| read_error(key, path, error))?;
    if objects.is_empty() {
        return Err(read_error(key, path, format!("holds no PEM {what}")));
    }
    Ok(objects)
}

/// One reading of the files, as the settings of both listeners (gRPC, HTTP), which differ in
/// their ALPN only: a certificate rotated while it is read cannot leave the two listeners
/// with different certificates.
struct Configs {
    grpc: rustls::ServerConfig,
    http: rustls::ServerConfig,
}

impl Files {
    fn configs(&self) -> anyhow::Result<Configs> {
        let read = self.server_config()?;
        let with = |alpn: Alpn| {
            let mut config = read.clone();
            config.alpn_protocols = alpn.protocols();
            config
        };
        Ok(Configs {
            grpc: with(Alpn::Grpc),
            http: with(Alpn::Http),
        })
    }

    fn server_config(&self) -> anyhow::Result<rustls::ServerConfig> {
        let chain: Vec<CertificateDer> = pem_objects("tls.cert_path", &self.cert, "certificate")?;
        let key = PrivateKeyDer::from_pem_file(&self.key)
            .map_err(|error| read_error("tls.key_path", &self.key, error))?;
        let builder = rustls::ServerConfig::builder();
        let builder = match &self.client_ca {
            Some(path) => {
                let mut roots = rustls::RootCertStore::empty();
                let certs: Vec<CertificateDer> =
                    pem_objects("tls.client_ca_path", path, "certificate")?;
                for cert in certs {
                    roots
                        .add(cert)
                        .map_err(|error| read_error("tls.client_ca_path", path, error))?;
                }
                let mut verifier = WebPkiClientVerifier::builder(Arc::new(roots));
                if let Some(crl_path) = &self.client_crl {
                    let crls: Vec<CertificateRevocationListDer> = pem_objects(
                        "tls.client_crl_path",
                        crl_path,
                        "certificate revocation list",
                    )?;
                    verifier = verifier.with_crls(crls);
                }
                // Building parses the CRLs as well as checking the roots.
                let verifier = verifier.build().map_err(|error| match &self.client_crl {
                    Some(crl_path) => {
                        read_error("tls.client_ca_path / tls.client_crl_path", crl_path, error)
                    }
                    None => read_error("tls.client_ca_path", path, error),
                })?;
                builder.with_client_cert_verifier(verifier)
            }
            None => builder.with_no_client_auth(),
        };
        builder.with_single_cert(chain, key).map_err(|error| {
            anyhow::anyhow!(
                "tls.cert_path {} and tls.key_path {} do not make a certificate: {error}",
                self.cert.display(),
                self.key.display()
            )
        })
    }
}

impl Tls {
    /// TLS as configured, or `None` without a certificate.
    pub fn load(config: &TlsConfig) -> anyhow::Result<Option<Arc<Self>>> {
        let (Some(cert), Some(key)) = (&config.cert_path, &config.key_path) else {
            return Ok(None);
        };
        let files = Files {
            cert: cert.clone(),
            key: key.clone(),
            client_ca: config.client_ca_path.clone(),
            client_crl: config.client_crl_path.clone(),
        };
        let Configs { grpc, http } = files.configs()?;
        Ok(Some(Arc::new(Self {
            grpc: RwLock::new(Arc::new(grpc)),
            http: RwLock::new(Arc::new(http)),
            files,
        })))
    }

    /// Reads the files again; on any problem the settings in force stay, and the error says why.
    pub fn reload(&self) -> anyhow::Result<()> {
        let Configs { grpc, http } = self.files.configs()?;
        *self.grpc.write().unwrap_or_else(PoisonError::into_inner) = Arc::new(grpc);
        *self.http.write().unwrap_or_else(PoisonError::into_inner) = Arc::new(http);
        Ok(())
    }

    fn current(&self, alpn: Alpn) -> Arc<rustls::ServerConfig> {
        let slot = match alpn {
            Alpn::Grpc => &self.grpc,
            Alpn::Http => &self.http,
        };
        slot.read().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// Accepts on `listener` (within its connection caps, counted from before the handshake)
    /// and hands over each connection once its handshake is done.
    pub fn accept(self: &Arc<Self>, listener: CappedListener, alpn: Alpn) -> TlsListener {
        let local = listener.listener.local_addr().ok();
        let (sender, receiver) = mpsc::channel(READY_QUEUE);
        let tls = self.clone();
        let handshakes = Arc::new(Semaphore::new(MAX_HANDSHAKES));
        tokio::spawn(async move {
            loop {
                let Ok(permit) = handshakes.clone().acquire_owned().await else {
                    return;
                };
                let (stream, peer) = tokio::select! {
                    accepted = connections::accept(&listener.listener, &listener.limits) => accepted,
                    () = sender.closed() => return,
                };
                let acceptor = tokio_rustls::TlsAcceptor::from(tls.current(alpn));
                let sender = sender.clone();
                tokio::spawn(async move {
                    let _permit = permit;
                    match tokio::time::timeout(HANDSHAKE_TIMEOUT, acceptor.accept(stream)).await {
                        Ok(Ok(stream)) => {
                            let _ = sender.send((stream, peer)).await;
                        }
                        Ok(Err(error)) => {
                            tracing::debug!(%peer, %error, "TLS handshake refused");
                        }
                        Err(_) => tracing::debug!(%peer, "TLS handshake timed out"),
                    }
                });
            }
        });
        TlsListener {
            receiver,
            local: local.unwrap_or_else(|| SocketAddr::from(([0, 0, 0, 0], 0))),
        }
    }
}

/// Who is at the other end of a TLS connection to the HTTP API: its address, and the
/// certificate it showed (the first of its chain, which the handshake verified against the
/// client CA) when clients must show one. The HTTP gate reads it as axum's connect info.
#[derive(Debug, Clone)]
pub struct TlsPeer {
    pub address: SocketAddr,
    pub certificate: Option<Arc<[u8]>>,
}

/// Connections whose TLS handshake is done, for `axum::serve` (a `Listener`) or tonic (as a
/// stream).
#[derive(Debug)]
pub struct TlsListener {
    receiver: mpsc::Receiver<(TlsStream<Held<TcpStream>>, SocketAddr)>,
    local: SocketAddr,
}

impl TlsListener {
    /// For tonic's `serve_with_incoming`: the connections, never an error (a failed handshake
    /// is that client's problem, not the server's).
    pub fn into_stream(
        self,
    ) -> impl futures::Stream<Item = Result<TlsStream<Held<TcpStream>>, std::io::Error>> {
        futures::stream::unfold(self.receiver, |mut receiver| async move {
            let (stream, _) = receiver.recv().await?;
            Some((Ok(stream), receiver))
        })
    }
}

impl axum::serve::Listener for TlsListener {
    type Io = TlsStream<Held<TcpStream>>;
    type Addr = TlsPeer;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        match self.receiver.recv().await {
            Some((stream, address)) => {
                let certificate = stream
                    .get_ref()
                    .1
                    .peer_certificates()
                    .and_then(|chain| chain.first())
                    .map(|certificate| Arc::from(certificate.as_ref()));
                (
                    stream,
                    TlsPeer {
                        address,
                        certificate,
                    },
                )
            }
            // The acceptor only stops when this listener is dropped.
            None => std::future::pending().await,
        }
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        Ok(TlsPeer {
            address: self.local,
            certificate: None,
        })
    }
}

/// Reloads `tls` on every SIGHUP until the process ends, logging and counting what happened.
pub fn reload_on_hangup(tls: Arc<Tls>, metrics: Metrics) -> anyhow::Result<()> {
    let mut hangups = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::hangup())?;
    tokio::spawn(async move {
        while hangups.recv().await.is_some() {
            let outcome = tls.reload();
            metrics.tls_reloaded(outcome.is_ok());
            match outcome {
                Ok(()) => tracing::info!(
                    cert = %tls.files.cert.display(),
                    "TLS certificate reloaded (SIGHUP); new connections use it"
                ),
                Err(error) => tracing::error!(
                    %error,
                    "TLS reload (SIGHUP) failed; the certificate in force stays"
                ),
            }
        }
    });
    Ok(())
}
