//! `[opcua]`: an OPC UA server for the line's PLC and MES, in the shape of the Machine Vision
//! companion specification (OPC 40100).

use std::net::SocketAddr;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{ConfigError, invalid};

/// The endpoints a client may choose from, by their names in `opcua.security`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OpcuaSecurity {
    /// No signing, no encryption, anonymous clients only (a password would travel in the
    /// clear): for a cell network nobody else reaches, with `allow_anonymous`.
    None,
    /// Basic256Sha256, messages signed.
    Basic256sha256Sign,
    /// Basic256Sha256, messages signed and encrypted: what a PLC should use.
    Basic256sha256SignEncrypt,
    /// Aes256-Sha256-RsaPss, messages signed and encrypted (the newest policy).
    Aes256sha256rsapssSignEncrypt,
}

impl OpcuaSecurity {
    /// The name in the config and in the endpoint list rovisd logs.
    pub fn name(self) -> &'static str {
        match self {
            OpcuaSecurity::None => "none",
            OpcuaSecurity::Basic256sha256Sign => "basic256sha256-sign",
            OpcuaSecurity::Basic256sha256SignEncrypt => "basic256sha256-sign-encrypt",
            OpcuaSecurity::Aes256sha256rsapssSignEncrypt => "aes256sha256rsapss-sign-encrypt",
        }
    }
}

/// A user a client may log in as (OPC UA user-name token).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpcuaUser {
    pub name: String,
    /// The password, read from a file (a mounted secret), trailing whitespace ignored.
    pub password_file: PathBuf,
    /// What the user may call (default operator: a PLC runs the line; activating another
    /// version with ActivateRecipe needs engineer).
    #[serde(default)]
    pub role: super::Role,
}

/// Off unless `enabled`. Clients log in as one of `users`; anonymously only when
/// `allow_anonymous` says so (like `auth.allow_unauthenticated` for gRPC and HTTP).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OpcuaConfig {
    pub enabled: bool,
    /// Where the server listens (`opc.tcp://` on this address; port 0 picks a free one).
    pub listen: SocketAddr,
    /// The host name in the endpoint URLs the server gives clients; default the listen
    /// address's IP. Set it to the name PLCs dial when rovisd listens on 0.0.0.0.
    pub host: Option<String>,
    /// The endpoints offered.
    pub security: Vec<OpcuaSecurity>,
    pub users: Vec<OpcuaUser>,
    pub allow_anonymous: bool,
    /// Accept any client certificate on the secured endpoints. Off: a client's certificate is
    /// refused and lands in `{pki_dir}/rejected`; moving it to `{pki_dir}/trusted` trusts it
    /// (the usual OPC UA workflow; UaExpert and PLCs show the same dialog on their side).
    pub trust_client_certs: bool,
    /// The server's certificate and the trust lists; default `{storage.data_dir}/opcua-pki`.
    /// The server makes itself a self-signed certificate there at its first start.
    pub pki_dir: Option<PathBuf>,
    /// The server's ApplicationUri (also in its certificate).
    pub application_uri: String,
}

impl Default for OpcuaConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            listen: SocketAddr::from(([127, 0, 0, 1], 4840)),
            host: None,
            security: vec![OpcuaSecurity::Basic256sha256SignEncrypt],
            users: Vec::new(),
            allow_anonymous: false,
            trust_client_certs: false,
            pki_dir: None,
            application_uri: "urn:rovis:rovisd".into(),
        }
    }
}

/// Longest user name and password a user may have.
const MAX_CREDENTIAL_CHARS: usize = 256;

impl OpcuaUser {
    /// The password in force, read from `password_file`.
    pub fn password(&self, index: usize) -> Result<String, ConfigError> {
        let password =
            std::fs::read_to_string(&self.password_file).map_err(|source| ConfigError::Read {
                path: self.password_file.clone(),
                source,
            })?;
        let password = password.trim_end().to_owned();
        if password.is_empty() || password.chars().count() > MAX_CREDENTIAL_CHARS {
            return Err(invalid(
                format!("opcua.users[{index}].password_file"),
                format!(
                    "{} must hold a password of 1..{MAX_CREDENTIAL_CHARS} characters",
                    self.password_file.display()
                ),
            ));
        }
        Ok(password)
    }
}

impl OpcuaConfig {
    /// The directory of the server's certificate and trust lists.
    pub fn pki_dir(&self, data_dir: &std::path::Path) -> PathBuf {
        self.pki_dir
            .clone()
            .unwrap_or_else(|| data_dir.join("opcua-pki"))
    }

    /// The host in endpoint URLs.
    pub fn endpoint_host(&self) -> String {
        self.host.clone().unwrap_or_else(|| match self.listen.ip() {
            std::net::IpAddr::V6(ip) => format!("[{ip}]"),
            ip => ip.to_string(),
        })
    }

    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        if !self.enabled {
            return Ok(());
        }
        if self.security.is_empty() {
            return Err(invalid(
                "opcua.security",
                "offers no endpoint: list at least one of none, basic256sha256-sign, \
                 basic256sha256-sign-encrypt, aes256sha256rsapss-sign-encrypt",
            ));
        }
        if self.users.is_empty() && !self.allow_anonymous {
            return Err(invalid(
                "opcua.users",
                "is empty and opcua.allow_anonymous is false, so nobody could log in: add a \
                 user ([[opcua.users]] name, password_file) or set opcua.allow_anonymous = true \
                 (anyone who reaches the port may then trigger and read inspections)",
            ));
        }
        if self.security.contains(&OpcuaSecurity::None) && !self.allow_anonymous {
            return Err(invalid(
                "opcua.security",
                "offers 'none', which takes anonymous clients only (passwords are never sent \
                 unencrypted), but opcua.allow_anonymous is false: remove 'none' or allow \
                 anonymous clients",
            ));
        }
        let mut names = std::collections::BTreeSet::new();
        for (index, user) in self.users.iter().enumerate() {
            let name = user.name.trim();
            if name.is_empty() || user.name.chars().count() > MAX_CREDENTIAL_CHARS {
                return Err(invalid(
                    format!("opcua.users[{index}].name"),
                    format!("must be 1..{MAX_CREDENTIAL_CHARS} characters"),
                ));
            }
            if !names.insert(name) {
                return Err(invalid(
                    format!("opcua.users[{index}].name"),
                    format!("'{name}' is given twice"),
                ));
            }
            user.password(index)?;
        }
        if let Some(host) = &self.host
            && (host.is_empty() || host.contains(['/', ' ', ':']))
        {
            return Err(invalid(
                "opcua.host",
                format!("'{host}' is not a host name (no port, no slashes)"),
            ));
        }
        if !self.application_uri.starts_with("urn:") || self.application_uri.len() > 256 {
            return Err(invalid(
                "opcua.application_uri",
                "must be a URN of at most 256 characters (urn:...)",
            ));
        }
        Ok(())
    }
}
