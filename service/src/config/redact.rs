//! Secrets kept out of what rovisd prints, logs and answers: the bearer token, and the
//! `user:password@` part of camera URLs (an RTSP source usually carries one).

use super::Config;

/// What stands in for a secret that was removed.
pub const REDACTED: &str = "<redacted>";

/// `text` with the userinfo of every URL in it replaced, so `rtsp://user:pass@host/x` reads
/// `rtsp://<redacted>@host/x`. Works on whole messages (an OpenCV error that quotes its source)
/// as well as on bare URLs; text without `://` comes back unchanged.
pub fn without_userinfo(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(scheme_end) = rest.find("://") {
        let (before, after) = rest.split_at(scheme_end + 3);
        out.push_str(before);
        // The authority ends at the path, query, fragment or the end of the word.
        let authority_len = after
            .find(|c: char| {
                matches!(c, '/' | '?' | '#') || c.is_whitespace() || c == '\'' || c == '"'
            })
            .unwrap_or(after.len());
        let authority = &after[..authority_len];
        match authority.rfind('@') {
            Some(at) => {
                out.push_str(REDACTED);
                out.push_str(&authority[at..]);
            }
            None => out.push_str(authority),
        }
        rest = &after[authority_len..];
    }
    out.push_str(rest);
    out
}

impl Config {
    /// This configuration as `--print-config` shows it: the token and camera URL credentials
    /// replaced, so the output can be pasted into a ticket or committed as a template.
    pub fn redacted(&self) -> Config {
        let mut config = self.clone();
        if config.auth.token.is_some() {
            config.auth.token = Some(REDACTED.to_owned());
        }
        for camera in &mut config.cameras {
            if let Some(opencv) = &mut camera.opencv {
                opencv.source = without_userinfo(&opencv.source);
            }
        }
        config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn userinfo_is_removed_from_every_url_and_nothing_else() {
        for (text, expected) in [
            (
                "rtsp://operator:hunter2@10.0.0.7:554/live",
                "rtsp://<redacted>@10.0.0.7:554/live",
            ),
            (
                "cannot open 'rtsp://a:b@cam/x': timeout, then http://u@h?q=1",
                "cannot open 'rtsp://<redacted>@cam/x': timeout, then http://<redacted>@h?q=1",
            ),
            ("rtsp://cam.local/live", "rtsp://cam.local/live"),
            ("/dev/video0", "/dev/video0"),
            ("0", "0"),
            ("rtsp://p@ss:w@rd@host/", "rtsp://<redacted>@host/"),
            ("ends with ://", "ends with ://"),
            ("mail me at a@b.c", "mail me at a@b.c"),
        ] {
            assert_eq!(without_userinfo(text), expected, "{text}");
        }
    }

    #[test]
    #[cfg_attr(
        not(feature = "sim"),
        ignore = "the config names the simulator's cameras"
    )]
    fn the_printed_config_holds_no_token_or_camera_password() {
        let mut config = Config::default();
        config.auth.token = Some("s3cret-token".into());
        config.cameras[0].opencv = Some(super::super::OpencvCameraConfig {
            source: "rtsp://operator:hunter2@10.0.0.7/live".into(),
            width: None,
            height: None,
        });
        let printed = toml::to_string_pretty(&config.redacted()).expect("printable");
        assert!(!printed.contains("s3cret"), "{printed}");
        assert!(!printed.contains("hunter2"), "{printed}");
        assert!(
            printed.contains("rtsp://<redacted>@10.0.0.7/live"),
            "{printed}"
        );
    }
}
