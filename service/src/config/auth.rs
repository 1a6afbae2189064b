//! `[auth]`: who may call rovisd, and in which role. A caller is known by a named bearer
//! token, by the name its verified client certificate carries, or (OPC UA) by its user; each
//! of these has one of four roles, and the gate checks every call against one table of the
//! least role each operation needs (`runtime::gate::roles`).

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{ConfigError, ServerConfig, invalid};

/// What a caller may do; each role may do everything the ones before it may.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default,
)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Reads what is configured and kept: cameras, tasks, templates, results, metrics.
    Viewer,
    /// Runs the line: inspects, triggers, monitors, live view, segmentation, the head.
    #[default]
    Operator,
    /// Changes what the line does: tasks and their activation, templates, containers,
    /// calibration, taught classes, simulator settings.
    Engineer,
    /// Everything, including what cannot be undone: deleting a task with its results.
    Admin,
}

impl Role {
    pub const ALL: [Role; 4] = [Role::Viewer, Role::Operator, Role::Engineer, Role::Admin];

    /// The name in the config, in errors and in the audit trail.
    pub fn name(self) -> &'static str {
        match self {
            Role::Viewer => "viewer",
            Role::Operator => "operator",
            Role::Engineer => "engineer",
            Role::Admin => "admin",
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter.write_str(self.name())
    }
}

/// Bearer tokens for gRPC (`authorization` metadata) and HTTP (header), client-certificate
/// identities, and what callers without either may do. Health and readiness stay open so that
/// orchestrators can probe without a secret.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AuthConfig {
    /// One token with the admin role, named `default` (what a single token was before roles).
    pub token: Option<String>,
    /// A file holding that token (trailing whitespace ignored); keeps secrets out of the config
    /// (a Kubernetes Secret or a podman secret mounts as one).
    pub token_file: Option<PathBuf>,
    /// Named tokens, each with its role: one per HMI, robot controller or engineer, so each
    /// can be given only what it needs and the audit trail says which one changed what.
    pub tokens: Vec<TokenConfig>,
    /// Client-certificate identities (with `tls.client_ca_path`): a client whose verified
    /// certificate carries `name` (a DNS subjectAltName or the subject's common name) has
    /// `role` without sending a token.
    pub identities: Vec<IdentityConfig>,
    /// Lets rovisd listen beyond loopback without a token. Off: anyone who reaches such a port
    /// could turn the head, store calibrations and delete tasks, so rovisd refuses to start.
    pub allow_unauthenticated: bool,
    /// The role of a caller without credentials where one is let in: an anonymous OPC UA
    /// session (`opcua.allow_anonymous`), or a gRPC or HTTP caller from another machine under
    /// `allow_unauthenticated`. A caller on loopback while no credential is configured at all
    /// is admin: the out-of-the-box setup, one machine, one user.
    pub anonymous_role: Role,
}

/// A named bearer token and its role.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TokenConfig {
    /// Who holds it, as the audit trail and the logs name it ("line-hmi", "robot-1").
    pub name: String,
    pub role: Role,
    /// The file holding the token (trailing whitespace ignored).
    pub token_file: PathBuf,
}

/// A client-certificate identity and its role.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentityConfig {
    pub name: String,
    pub role: Role,
}

/// A token in force: whose it is, the secret, and its role.
#[derive(Clone, PartialEq, Eq)]
pub struct NamedToken {
    pub name: String,
    pub secret: String,
    pub role: Role,
}

impl std::fmt::Debug for NamedToken {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter
            .debug_struct("NamedToken")
            .field("name", &self.name)
            .field("role", &self.role)
            .finish_non_exhaustive()
    }
}

/// The name `auth.token` / `auth.token_file` goes by.
pub const DEFAULT_TOKEN_NAME: &str = "default";
/// Longest name of a token or identity.
const MAX_NAME_CHARS: usize = 64;

impl AuthConfig {
    /// Whether any token is configured (inline, as a file, or named).
    pub fn has_token(&self) -> bool {
        self.token.is_some() || self.token_file.is_some() || !self.tokens.is_empty()
    }

    /// Whether callers have credentials to show: then every gRPC and HTTP caller must show
    /// one, on loopback too.
    pub fn has_credentials(&self) -> bool {
        self.has_token() || !self.identities.is_empty()
    }

    /// The tokens in force, their files read.
    pub fn tokens_in_force(&self) -> Result<Vec<NamedToken>, ConfigError> {
        let mut tokens = Vec::new();
        let default = match (&self.token, &self.token_file) {
            (Some(token), _) => Some(token.clone()),
            (None, Some(path)) => Some(read_token(path, "auth.token_file")?),
            (None, None) => None,
        };
        if let Some(secret) = default {
            tokens.push(NamedToken {
                name: DEFAULT_TOKEN_NAME.to_owned(),
                secret,
                role: Role::Admin,
            });
        }
        for (index, token) in self.tokens.iter().enumerate() {
            let key = format!("auth.tokens[{index}].token_file");
            let secret = read_token(&token.token_file, &key)?;
            if let Some(twin) = tokens.iter().find(|other| other.secret == secret) {
                return Err(invalid(
                    key,
                    format!(
                        "holds the same token as '{}': give each holder a token of its own, so a \
                         call says whose it is",
                        twin.name
                    ),
                ));
            }
            tokens.push(NamedToken {
                name: token.name.clone(),
                secret,
                role: token.role,
            });
        }
        Ok(tokens)
    }

    /// A token that is set is not blank and comes from one place; names are names, once.
    pub(super) fn validate(&self, tls_client_ca: bool) -> Result<(), ConfigError> {
        if let Some(token) = &self.token
            && token.trim().is_empty()
        {
            return Err(invalid(
                "auth.token",
                "is empty; remove it to turn authentication off",
            ));
        }
        if self.token.is_some() && self.token_file.is_some() {
            return Err(invalid(
                "auth.token_file",
                "give either auth.token or auth.token_file, not both",
            ));
        }
        let mut names = BTreeMap::new();
        if self.token.is_some() || self.token_file.is_some() {
            names.insert(DEFAULT_TOKEN_NAME, "auth.token".to_owned());
        }
        for (index, token) in self.tokens.iter().enumerate() {
            let key = format!("auth.tokens[{index}].name");
            check_name(&token.name, &key)?;
            if let Some(first) = names.insert(token.name.as_str(), key.clone()) {
                return Err(invalid(
                    key,
                    format!("'{}' is already the name of {first}", token.name),
                ));
            }
        }
        let mut identities = BTreeMap::new();
        for (index, identity) in self.identities.iter().enumerate() {
            let key = format!("auth.identities[{index}].name");
            if identity.name.trim().is_empty() || identity.name.chars().count() > 255 {
                return Err(invalid(
                    key,
                    "must be the name the client's certificate carries (1..255 characters)",
                ));
            }
            if let Some(first) = identities.insert(identity.name.as_str(), index) {
                return Err(invalid(
                    key,
                    format!(
                        "'{}' is also auth.identities[{first}]: one role per name",
                        identity.name
                    ),
                ));
            }
        }
        if !self.identities.is_empty() && !tls_client_ca {
            return Err(invalid(
                "auth.identities",
                "needs client certificates: set tls.client_ca_path (with tls.cert_path and \
                 tls.key_path), or give the client a token in auth.tokens",
            ));
        }
        Ok(())
    }

    /// A listener other machines can reach needs credentials, unless that is waived
    /// explicitly.
    pub(super) fn validate_exposure(
        &self,
        server: &ServerConfig,
        opcua_listen: Option<SocketAddr>,
    ) -> Result<(), ConfigError> {
        if self.allow_unauthenticated {
            return Ok(());
        }
        // OPC UA has no bearer token: its users are its credentials, and anonymous sessions
        // reachable from other machines are what no token is for gRPC and HTTP.
        if let Some(listen) = opcua_listen
            && !listen.ip().is_loopback()
        {
            return Err(invalid(
                "opcua.listen",
                format!(
                    "{listen} is reachable from other machines and opcua.allow_anonymous is true, \
                     so anyone on the network could start recipes: add [[opcua.users]] and set \
                     allow_anonymous = false, bind to 127.0.0.1, or set \
                     auth.allow_unauthenticated = true"
                ),
            ));
        }
        if self.has_credentials() {
            return Ok(());
        }
        for (key, address) in [
            ("server.grpc_addr", server.grpc_addr),
            ("server.http_addr", server.http_addr),
        ] {
            if !address.ip().is_loopback() {
                return Err(invalid(
                    key,
                    format!(
                        "{address} is reachable from other machines but no token is set: set \
                         auth.token_file (or auth.tokens), bind to 127.0.0.1, or set \
                         auth.allow_unauthenticated = true to let anyone on the network call rovisd"
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// A name the logs and the audit trail can show as it is.
fn check_name(name: &str, key: &str) -> Result<(), ConfigError> {
    let fine = !name.is_empty()
        && name.chars().count() <= MAX_NAME_CHARS
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.' | '@'));
    if fine {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!(
                "'{name}' must be 1..{MAX_NAME_CHARS} letters, digits, '-', '_', '.' or '@' \
                 (it names the holder in the audit trail)"
            ),
        ))
    }
}

/// A token from its file, trailing whitespace ignored.
fn read_token(path: &Path, key: &str) -> Result<String, ConfigError> {
    let token = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_owned(),
        source,
    })?;
    let token = token.trim_end().to_owned();
    if token.is_empty() {
        return Err(invalid(key, format!("{} is empty", path.display())));
    }
    Ok(token)
}
