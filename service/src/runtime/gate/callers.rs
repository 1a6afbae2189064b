//! Who is calling: a request's credentials (a named bearer token, a client certificate's
//! name, an OPC UA user) resolved to a caller with a role, and the caller of the running
//! request, for the code that records who changed what.

use std::net::IpAddr;

use http::HeaderMap;
use subtle::ConstantTimeEq;

use super::identity;
use crate::config::{Config, NamedToken, Role};
use crate::error::ServiceError;

/// Who a request comes from, and what it may do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Caller {
    /// How the audit trail and the logs name it: `token:line-hmi`, `certificate:robot.cell`,
    /// `opcua:plc`, `anonymous@192.168.0.7`, or `rovisd` for the server's own work.
    pub who: String,
    pub role: Role,
    /// Why the caller makes its change ([`REASON_HEADER`]), empty when it gave none: recorded
    /// in the audit trail with the change.
    pub reason: String,
}

/// The request header (gRPC metadata key) carrying the reason for a change.
pub const REASON_HEADER: &str = "x-rovis-reason";
/// The longest reason, in characters.
pub const MAX_REASON_CHARS: usize = 500;

tokio::task_local! {
    static CALLER: Caller;
}

impl Caller {
    /// The server itself: work no client asked for (a `tasks_dir` applied at start).
    pub fn server() -> Self {
        Self {
            who: "rovisd".to_owned(),
            role: Role::Admin,
            reason: String::new(),
        }
    }

    /// Who the audit trail says made a change this caller asks for.
    pub fn actor(&self) -> crate::store::audit::Actor {
        crate::store::audit::Actor {
            who: self.who.clone(),
            reason: self.reason.clone(),
        }
    }

    /// This caller with the reason its request's headers give; INVALID_ARGUMENT for one that
    /// is too long, not UTF-8 once percent-decoded, or has control characters, before
    /// anything is done.
    pub fn with_reason(self, headers: &HeaderMap) -> Result<Self, ServiceError> {
        let Some(value) = headers.get(REASON_HEADER) else {
            return Ok(self);
        };
        let refuse = |what: &str| {
            ServiceError::invalid(
                REASON_HEADER,
                format!(
                    "{what}: give at most {MAX_REASON_CHARS} characters of text,                      percent-encoded where not ASCII (\"Toleranz%20ge%C3%A4ndert\")"
                ),
            )
        };
        let reason = percent_decoded(value.as_bytes())
            .ok_or_else(|| refuse("is not percent-encoded UTF-8"))?;
        if reason.chars().count() > MAX_REASON_CHARS {
            return Err(refuse("is too long"));
        }
        if reason.chars().any(char::is_control) {
            return Err(refuse("holds control characters"));
        }
        Ok(Self {
            reason: reason.trim().to_owned(),
            ..self
        })
    }

    /// The caller of the request this code runs for, or the server outside any request.
    pub fn current() -> Self {
        CALLER
            .try_with(Clone::clone)
            .unwrap_or_else(|_| Self::server())
    }

    /// Runs `future` as this caller's.
    pub async fn scope<F: Future>(self, future: F) -> F::Output {
        CALLER.scope(self, future).await
    }

    /// PERMISSION_DENIED unless this caller's role is at least `needed`.
    pub fn may(&self, operation: &str, needed: Role) -> Result<(), ServiceError> {
        if self.role >= needed {
            Ok(())
        } else {
            Err(ServiceError::PermissionDenied {
                operation: operation.to_owned(),
                needed: needed.name(),
                who: self.who.clone(),
                role: self.role.name(),
            })
        }
    }
}

/// What callers can present, from `[auth]` and `[opcua]`, and what the ones who present
/// nothing may do.
#[derive(Debug, Default)]
pub struct Credentials {
    tokens: Vec<NamedToken>,
    identities: Vec<(String, Role)>,
    /// Set when callers must show credentials (some token or identity is configured).
    required: bool,
    anonymous_role: Role,
    opcua_users: Vec<(String, Role)>,
    /// The role of an anonymous OPC UA session.
    opcua_anonymous_role: Role,
}

impl Credentials {
    /// The credentials `config` configures, token files read.
    pub fn from_config(config: &Config) -> Result<Self, crate::config::ConfigError> {
        let auth = &config.auth;
        // Anonymous sessions on a loopback-only server with no credential anywhere are the
        // one-machine setup gRPC and HTTP treat as admin; anywhere else they are anonymous.
        let opcua_anonymous_role =
            if !auth.has_credentials() && config.opcua.listen.ip().is_loopback() {
                Role::Admin
            } else {
                auth.anonymous_role
            };
        Ok(Self {
            tokens: auth.tokens_in_force()?,
            identities: auth
                .identities
                .iter()
                .map(|identity| (identity.name.clone(), identity.role))
                .collect(),
            required: auth.has_credentials(),
            anonymous_role: auth.anonymous_role,
            opcua_users: config
                .opcua
                .users
                .iter()
                .map(|user| (user.name.clone(), user.role))
                .collect(),
            opcua_anonymous_role,
        })
    }

    /// Whether gRPC and HTTP callers must show credentials.
    pub fn required(&self) -> bool {
        self.required
    }

    /// The caller of a gRPC or HTTP request: by its bearer token when it sends one (a wrong
    /// one is refused, never passed over for another credential), else by its verified
    /// client certificate, else anonymous where that is allowed. Tokens are compared in
    /// constant time, each of them, so response timing tells neither a token nor which
    /// holder's was nearly guessed.
    pub fn identify(
        &self,
        headers: &HeaderMap,
        peer: Option<IpAddr>,
        certificate: Option<&[u8]>,
    ) -> Result<Caller, ServiceError> {
        // With no token configured a token sent is nobody's; it is passed over as before roles.
        if let Some(presented) = headers
            .get(http::header::AUTHORIZATION)
            .filter(|_| !self.tokens.is_empty())
            .and_then(|value| value.to_str().ok())
            .and_then(bearer_credentials)
        {
            let mut found = None;
            for token in &self.tokens {
                if bool::from(presented.as_bytes().ct_eq(token.secret.as_bytes())) {
                    found = Some(token);
                }
            }
            return found
                .map(|token| Caller {
                    who: format!("token:{}", token.name),
                    role: token.role,
                    reason: String::new(),
                })
                .ok_or(ServiceError::Unauthenticated);
        }
        if let Some(certificate) = certificate
            && !self.identities.is_empty()
        {
            let names = identity::names(certificate);
            if let Some((name, role)) = self
                .identities
                .iter()
                .find(|(name, _)| names.contains(name))
            {
                return Ok(Caller {
                    who: format!("certificate:{name}"),
                    role: *role,
                    reason: String::new(),
                });
            }
        }
        if self.required {
            return Err(ServiceError::Unauthenticated);
        }
        // In-process callers (no address) are on this machine too.
        match peer {
            Some(address) if !address.is_loopback() => Ok(Caller {
                who: format!("anonymous@{address}"),
                role: self.anonymous_role,
                reason: String::new(),
            }),
            _ => Ok(Caller {
                who: "anonymous@loopback".to_owned(),
                role: Role::Admin,
                reason: String::new(),
            }),
        }
    }

    /// The caller of an OPC UA session, by the id of the user token it logged in with
    /// ([`opcua_user_token_id`]), anything else anonymous.
    pub fn opcua_caller(&self, token_id: &str) -> Caller {
        let user = token_id
            .strip_prefix(OPCUA_USER_PREFIX)
            .and_then(|index| index.parse::<usize>().ok())
            .and_then(|index| self.opcua_users.get(index));
        match user {
            Some((name, role)) => Caller {
                who: format!("opcua:{name}"),
                role: *role,
                reason: String::new(),
            },
            None => Caller {
                who: "opcua:anonymous".to_owned(),
                role: self.opcua_anonymous_role,
                reason: String::new(),
            },
        }
    }
}

const OPCUA_USER_PREFIX: &str = "user-";

/// The id the OPC UA server knows `opcua.users[index]` by.
pub fn opcua_user_token_id(index: usize) -> String {
    format!("{OPCUA_USER_PREFIX}{index}")
}

/// The credentials of an `Authorization: Bearer <token>` value. The scheme name is
/// case-insensitive (RFC 7235 2.1), so `bearer` and `BEARER` work too.
fn bearer_credentials(value: &str) -> Option<&str> {
    let (scheme, credentials) = value.split_once(' ')?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then(|| credentials.trim_start_matches(' '))
}

/// `%XX` escapes decoded, the result UTF-8; `None` for a bad escape or bytes that are not.
fn percent_decoded(bytes: &[u8]) -> Option<String> {
    let mut decoded = Vec::with_capacity(bytes.len());
    let mut rest = bytes;
    while let Some((&byte, tail)) = rest.split_first() {
        if byte == b'%' {
            let digits = tail
                .get(..2)
                .filter(|digits| digits.iter().all(u8::is_ascii_hexdigit))?;
            let text = std::str::from_utf8(digits).ok()?;
            decoded.push(u8::from_str_radix(text, 16).ok()?);
            rest = &tail[2..];
        } else {
            decoded.push(byte);
            rest = tail;
        }
    }
    String::from_utf8(decoded).ok()
}
