//! Which web pages may talk to rovisd's HTTP API. Without a token, anyone who can make the
//! operator's browser send a request could drive the cell: a page on another site posting a
//! form (CSRF) or a name of theirs re-pointed at 127.0.0.1 (DNS rebinding). Browsers always
//! say where a request goes (`Host`) and, for cross-site ones, where it comes from (`Origin`);
//! both must name rovisd itself. JSON routes also insist on `application/json`, which no
//! cross-site form can send without a CORS preflight rovisd never grants.
//!
//! A cross-site GET sends no `Origin` (an `<img>`, a `no-cors` fetch), yet rovisd's GETs can
//! start work: a monitor that stores and publishes results, a debug image over 14 MP, a live
//! view holding a stream slot. Browsers say who asked in `Sec-Fetch-Site`; anything but
//! rovisd's own pages (`same-origin`) and an address typed or bookmarked (`none`) is refused,
//! token or not. `same-site` is refused too: another port of the same host is another site's
//! server for rovisd's purposes.

use http::HeaderMap;

use crate::config::ServerConfig;
use crate::error::ServiceError;

/// Whether the host is one a browser may use to reach rovisd: loopback, the address it
/// listens on, or one the configuration names.
fn allowed_host(host: &str, server: &ServerConfig) -> bool {
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let host = host.to_ascii_lowercase();
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
        || (!server.http_addr.ip().is_unspecified() && host == server.http_addr.ip().to_string())
        || server
            .allowed_hosts
            .iter()
            .any(|allowed| allowed.eq_ignore_ascii_case(&host))
}

/// The host of a `Host` value (`name:port`, `[v6]:port`).
fn host_of_authority(authority: &str) -> &str {
    if let Some(rest) = authority.strip_prefix('[') {
        return rest.split(']').next().unwrap_or_default();
    }
    authority.split(':').next().unwrap_or_default()
}

/// Refuses a request whose `Host` or `Origin` names another site. Applies while no token is
/// configured (a token already keeps foreign pages out: they cannot read it), and whenever
/// `server.allowed_hosts` is set. Requests without these headers are not from a browser.
pub fn check(
    headers: &HeaderMap,
    server: &ServerConfig,
    token_required: bool,
) -> Result<(), ServiceError> {
    let header = |name: &str| {
        headers
            .get(name)
            .map(|value| value.to_str().unwrap_or("<not text>").to_owned())
    };
    if let Some(site) = header("sec-fetch-site")
        && !(site.eq_ignore_ascii_case("same-origin") || site.eq_ignore_ascii_case("none"))
    {
        return Err(ServiceError::ForeignOrigin {
            header: "Sec-Fetch-Site",
            value: site,
        });
    }
    if token_required && server.allowed_hosts.is_empty() {
        return Ok(());
    }
    if let Some(host) = header(http::header::HOST.as_str())
        && !allowed_host(host_of_authority(&host), server)
    {
        return Err(ServiceError::ForeignOrigin {
            header: "Host",
            value: host,
        });
    }
    if let Some(origin) = header(http::header::ORIGIN.as_str()) {
        // `null` is a sandboxed frame or a file: page, never rovisd's own.
        let authority = origin
            .split_once("://")
            .map(|(_, rest)| rest)
            .unwrap_or_default();
        if !allowed_host(host_of_authority(authority), server) {
            return Err(ServiceError::ForeignOrigin {
                header: "Origin",
                value: origin,
            });
        }
    }
    Ok(())
}

/// A JSON body must say it is one: a cross-site form can only send text/plain, urlencoded or
/// multipart without a preflight.
pub fn require_json(headers: &HeaderMap) -> Result<(), ServiceError> {
    let content_type = headers
        .get(http::header::CONTENT_TYPE)
        .and_then(|value| value.to_str().ok())
        .unwrap_or_default();
    let media = content_type.split(';').next().unwrap_or_default().trim();
    if media.eq_ignore_ascii_case("application/json") {
        Ok(())
    } else {
        Err(ServiceError::invalid(
            "content-type",
            format!(
                "is '{content_type}'; this route takes a JSON body: send 'content-type: application/json'"
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use http::HeaderValue;

    use super::*;

    fn headers(pairs: &[(http::HeaderName, &str)]) -> HeaderMap {
        let mut map = HeaderMap::new();
        for (name, value) in pairs {
            map.insert(
                name.clone(),
                HeaderValue::from_str(value).expect("a header value"),
            );
        }
        map
    }

    #[test]
    fn only_rovisd_s_own_names_pass_while_there_is_no_token() {
        use http::header::{HOST, ORIGIN};
        let server = ServerConfig::default();
        for good in [
            vec![(HOST, "127.0.0.1:8080")],
            vec![(HOST, "localhost:8080"), (ORIGIN, "http://localhost:8080")],
            vec![(HOST, "[::1]:8080"), (ORIGIN, "http://[::1]:8080")],
            vec![(HOST, "127.0.0.2")],
            vec![],
        ] {
            assert!(check(&headers(&good), &server, false).is_ok(), "{good:?}");
        }
        for bad in [
            vec![(HOST, "evil.example:8080")],
            vec![(HOST, "127.0.0.1:8080"), (ORIGIN, "https://evil.example")],
            vec![(HOST, "127.0.0.1:8080"), (ORIGIN, "null")],
            vec![(HOST, "localhost.evil.example")],
        ] {
            let error = check(&headers(&bad), &server, false).expect_err("foreign");
            assert!(
                matches!(error, ServiceError::ForeignOrigin { .. }),
                "{bad:?}"
            );
        }
        // A token keeps foreign pages out already; a list, once given, applies anyway.
        let foreign = headers(&[(HOST, "cell-7.plant.example")]);
        assert!(check(&foreign, &server, true).is_ok());
        let listed = ServerConfig {
            allowed_hosts: vec!["cell-7.plant.example".into()],
            ..ServerConfig::default()
        };
        assert!(check(&foreign, &listed, true).is_ok());
        assert!(check(&headers(&[(HOST, "other.example")]), &listed, true).is_err());
    }

    #[test]
    fn json_routes_want_application_json() {
        use http::header::CONTENT_TYPE;
        for good in [
            "application/json",
            "application/json; charset=utf-8",
            "Application/JSON",
        ] {
            assert!(
                require_json(&headers(&[(CONTENT_TYPE, good)])).is_ok(),
                "{good}"
            );
        }
        for bad in [
            "text/plain",
            "application/x-www-form-urlencoded",
            "multipart/form-data",
        ] {
            assert!(
                require_json(&headers(&[(CONTENT_TYPE, bad)])).is_err(),
                "{bad}"
            );
        }
        assert!(require_json(&HeaderMap::new()).is_err());
    }
}
