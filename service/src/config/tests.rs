//! Loading and validating the configuration: layers, named errors, the shipped examples.

use std::collections::BTreeMap;
use std::path::Path;

use super::*;

fn environment(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
    pairs
        .iter()
        .map(|(name, value)| (name.to_string(), value.to_string()))
        .collect()
}

fn write(text: &str) -> tempfile::NamedTempFile {
    let file = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(file.path(), text).unwrap();
    file
}

#[test]
#[cfg_attr(
    not(feature = "sim"),
    ignore = "the config names the simulator's cameras"
)]
fn no_file_gives_the_synthetic_bumblebee_and_workcell() {
    let config = Config::load(None, &BTreeMap::new(), &Overrides::default()).unwrap();
    let ids: Vec<&str> = config
        .cameras
        .iter()
        .map(|camera| camera.id.as_str())
        .collect();
    assert_eq!(ids, ["bumblebee", "workcell"]);
    assert!(matches!(
        config.cameras[0].driver(),
        Some(DriverConfig::Synthetic(_))
    ));
    assert!(matches!(
        config.cameras[1].driver(),
        Some(DriverConfig::Workcell(_))
    ));
    // Rendering 14 MP takes a while: the workcell's rate defaults lower.
    assert_eq!(config.cameras[0].frame_rate_hz(), 10.0);
    assert_eq!(config.cameras[1].frame_rate_hz(), 1.0);
    assert_eq!(config.inspection.history_per_task, 200);
    assert_eq!(config.server.grpc_addr.to_string(), "127.0.0.1:50051");
    assert_eq!(config.server.http_addr.to_string(), "127.0.0.1:8080");
}

#[test]
fn layers_apply_in_order_file_environment_flags() {
    let file = write(
        r#"
        [server]
        grpc_addr = "0.0.0.0:6000"
        max_concurrent_requests = 8
        [auth]
        token = "layered"
        [[cameras]]
        id = "left-arm"
        [cameras.files]
        path = "/data/run1"
        "#,
    );
    let env = environment(&[
        ("ROVIS_SERVER__MAX_CONCURRENT_REQUESTS", "16"),
        ("ROVIS_SERVER__HTTP_ADDR", "0.0.0.0:9000"),
        ("ROVIS_SERVER", "http://ignored-client-variable"),
        ("PATH", "/usr/bin"),
    ]);
    let overrides = Overrides {
        grpc_addr: Some("127.0.0.1:0".parse().unwrap()),
        ..Default::default()
    };
    let config = Config::load(Some(file.path()), &env, &overrides).unwrap();
    assert_eq!(
        config.server.grpc_addr.to_string(),
        "127.0.0.1:0",
        "flag beats file"
    );
    assert_eq!(
        config.server.http_addr.to_string(),
        "0.0.0.0:9000",
        "environment beats default"
    );
    assert_eq!(
        config.server.max_concurrent_requests, 16,
        "environment beats file"
    );
    assert_eq!(
        config.cameras.len(),
        1,
        "a file's cameras replace the default camera"
    );
    assert!(matches!(
        config.cameras[0].driver(),
        Some(DriverConfig::Files(_))
    ));
}

#[test]
fn environment_strings_are_taken_verbatim_and_other_keys_as_toml() {
    for (raw, expected) in [
        ("123456", "123456"),
        ("'abc'", "'abc'"),
        ("\"q\"", "\"q\""),
        ("true", "true"),
    ] {
        let env = environment(&[("ROVIS_AUTH__TOKEN", raw)]);
        let config = Config::load(None, &env, &Overrides::default())
            .unwrap_or_else(|error| panic!("{raw}: {error}"));
        assert_eq!(config.auth.token.as_deref(), Some(expected), "{raw}");
    }
    let env = environment(&[
        ("ROVIS_SERVER__MAX_CONCURRENT_REQUESTS", "12"),
        ("ROVIS_SERVER__DEBUG_ENDPOINTS", "false"),
        ("ROVIS_LOG__FORMAT", "json"),
    ]);
    let config = Config::load(None, &env, &Overrides::default()).unwrap();
    assert_eq!(config.server.max_concurrent_requests, 12);
    assert!(!config.server.debug_endpoints);
    assert_eq!(config.log.format, LogFormat::Json);
    let env = environment(&[("ROVIS_SERVER__MAX_CONCURRENT_REQUESTS", "many")]);
    let error = Config::load(None, &env, &Overrides::default()).unwrap_err();
    assert!(
        error.to_string().contains("max_concurrent_requests"),
        "{error}"
    );
}

#[test]
#[cfg_attr(
    not(feature = "sim"),
    ignore = "the config names the simulator's cameras"
)]
fn unknown_keys_and_bad_values_are_named() {
    let typo = write("[server]\ngrpc_adr = \"127.0.0.1:1\"\n");
    let error =
        Config::load(Some(typo.path()), &BTreeMap::new(), &Overrides::default()).unwrap_err();
    assert!(error.to_string().contains("grpc_adr"), "{error}");

    let env = environment(&[("ROVIS_SERVER__MAX_CONCURRENT_REQUESTS", "0")]);
    let error = Config::load(None, &env, &Overrides::default()).unwrap_err();
    assert!(
        error.to_string().contains("server.max_concurrent_requests"),
        "{error}"
    );

    let two_drivers = write(
        "[[cameras]]\nid = \"x\"\n[cameras.files]\npath = \"/tmp\"\n[cameras.opencv]\nsource = \"0\"\n",
    );
    let error = Config::load(
        Some(two_drivers.path()),
        &BTreeMap::new(),
        &Overrides::default(),
    )
    .unwrap_err();
    assert!(error.to_string().contains("exactly one driver"), "{error}");

    let dark = write("[[cameras]]\nid = \"sim\"\n[cameras.synthetic]\nilluminance_lux = 0.0\n");
    let error =
        Config::load(Some(dark.path()), &BTreeMap::new(), &Overrides::default()).unwrap_err();
    assert!(error.to_string().contains("illuminance_lux"), "{error}");

    // Its reciprocal, the frame period, would overflow `Duration` and abort the start.
    let glacial = write("[[cameras]]\nid = \"sim\"\nframe_rate_hz = 1e-30\n[cameras.synthetic]\n");
    let error = Config::load(
        Some(glacial.path()),
        &BTreeMap::new(),
        &Overrides::default(),
    )
    .unwrap_err();
    assert!(
        error.to_string().contains("cameras[0].frame_rate_hz"),
        "{error}"
    );

    let duplicate = write(
        "[[cameras]]\nid = \"a\"\n[cameras.synthetic]\n[[cameras]]\nid = \"a\"\n[cameras.synthetic]\n",
    );
    let error = Config::load(
        Some(duplicate.path()),
        &BTreeMap::new(),
        &Overrides::default(),
    )
    .unwrap_err();
    assert!(error.to_string().contains("used by two cameras"), "{error}");

    let small = environment(&[("ROVIS_SERVER__MAX_MESSAGE_BYTES", "1000")]);
    let error = Config::load(None, &small, &Overrides::default()).unwrap_err();
    assert!(error.to_string().contains("14 MP"), "{error}");

    let calibrated_workcell =
        write("[[cameras]]\nid = \"w\"\ncalibration = \"/tmp\"\n[cameras.workcell]\nseed = 3\n");
    let error = Config::load(
        Some(calibrated_workcell.path()),
        &BTreeMap::new(),
        &Overrides::default(),
    )
    .unwrap_err();
    assert!(
        error.to_string().contains("cameras[0].calibration"),
        "{error}"
    );
    for (variable, value, named) in [
        (
            "ROVIS_INSPECTION__TASKS_DIR",
            "/no/such/folder",
            "inspection.tasks_dir",
        ),
        (
            "ROVIS_INSPECTION__HISTORY_PER_TASK",
            "1000000",
            "inspection.history_per_task",
        ),
        (
            "ROVIS_INSPECTION__TASK_VERSIONS_KEPT",
            "0",
            "inspection.task_versions_kept",
        ),
    ] {
        let error = Config::load(
            None,
            &environment(&[(variable, value)]),
            &Overrides::default(),
        )
        .unwrap_err();
        assert!(error.to_string().contains(named), "{error}");
    }
}

#[test]
fn mqtt_is_off_by_default_and_a_bad_section_is_named_when_on() {
    let config = Config::load(None, &BTreeMap::new(), &Overrides::default()).unwrap();
    assert!(!config.mqtt.enabled);
    // Off, nothing in the section is looked at.
    let off = environment(&[("ROVIS_MQTT__BROKER", "not an address")]);
    Config::load(None, &off, &Overrides::default()).unwrap();
    for (key, value, named, says) in [
        (
            "ROVIS_MQTT__BROKER",
            "broker.local",
            "mqtt.broker",
            "host:port",
        ),
        (
            "ROVIS_MQTT__BROKER",
            "broker.local:0",
            "mqtt.broker",
            "host:port",
        ),
        ("ROVIS_MQTT__CELL", "line/1", "mqtt.cell", "MQTT topic"),
        (
            "ROVIS_MQTT__TOPIC_PREFIX",
            "plant/#",
            "mqtt.topic_prefix",
            "MQTT topic",
        ),
        ("ROVIS_MQTT__BUFFER", "0", "mqtt.buffer", "1.."),
        (
            "ROVIS_MQTT__KEEP_ALIVE_S",
            "0",
            "mqtt.keep_alive_s",
            "1..3600",
        ),
        (
            "ROVIS_MQTT__PASSWORD_FILE",
            "/etc/rovis/mqtt-password",
            "mqtt.password_file",
            "mqtt.username",
        ),
    ] {
        let env = environment(&[("ROVIS_MQTT__ENABLED", "true"), (key, value)]);
        let error = Config::load(None, &env, &Overrides::default()).unwrap_err();
        let text = error.to_string();
        assert!(
            text.contains(named) && text.contains(says),
            "{key}={value}: {text}"
        );
    }
    let on = environment(&[
        ("ROVIS_MQTT__ENABLED", "true"),
        ("ROVIS_MQTT__BROKER", "[::1]:1883"),
        ("ROVIS_MQTT__CELL", "line-7"),
        ("ROVIS_MQTT__TOPIC_PREFIX", "plant/vision"),
    ]);
    let config = Config::load(None, &on, &Overrides::default()).unwrap();
    assert_eq!(config.mqtt.broker_address().unwrap(), ("::1".into(), 1883));
    assert_eq!(
        config.mqtt.results_topic("screw"),
        "plant/vision/line-7/results/screw"
    );
    assert_eq!(config.mqtt.status_topic(), "plant/vision/line-7/status");
    assert_eq!(config.mqtt.client_id(), "rovisd-line-7");
}

#[test]
fn listening_beyond_loopback_needs_a_token_or_an_explicit_waiver() {
    for (variable, key) in [
        ("ROVIS_SERVER__GRPC_ADDR", "server.grpc_addr"),
        ("ROVIS_SERVER__HTTP_ADDR", "server.http_addr"),
    ] {
        let open = environment(&[(variable, "0.0.0.0:0")]);
        let error = Config::load(None, &open, &Overrides::default()).unwrap_err();
        assert!(error.to_string().contains(key), "{error}");
        assert!(error.to_string().contains("auth.token_file"), "{error}");
    }
    for allowed in [
        vec![
            ("ROVIS_SERVER__GRPC_ADDR", "0.0.0.0:0"),
            ("ROVIS_AUTH__TOKEN", "t"),
        ],
        vec![
            ("ROVIS_SERVER__GRPC_ADDR", "0.0.0.0:0"),
            ("ROVIS_AUTH__TOKEN_FILE", "/run/t"),
        ],
        vec![
            ("ROVIS_SERVER__GRPC_ADDR", "0.0.0.0:0"),
            ("ROVIS_AUTH__ALLOW_UNAUTHENTICATED", "true"),
        ],
        vec![("ROVIS_SERVER__GRPC_ADDR", "[::1]:0")],
    ] {
        Config::load(None, &environment(&allowed), &Overrides::default())
            .unwrap_or_else(|error| panic!("{allowed:?}: {error}"));
    }
}

#[test]
fn anonymous_opc_ua_beyond_loopback_needs_an_explicit_waiver_even_with_a_token() {
    let anonymous = |listen: &str, waiver: bool| {
        write(&format!(
            "[auth]\ntoken = \"t\"\nallow_unauthenticated = {waiver}\n\
             [opcua]\nenabled = true\nlisten = \"{listen}\"\nallow_anonymous = true\n"
        ))
    };
    let open = anonymous("0.0.0.0:4840", false);
    let error =
        Config::load(Some(open.path()), &BTreeMap::new(), &Overrides::default()).unwrap_err();
    assert!(error.to_string().contains("opcua.listen"), "{error}");
    assert!(error.to_string().contains("opcua.users"), "{error}");
    for allowed in [
        anonymous("127.0.0.1:4840", false),
        anonymous("0.0.0.0:4840", true),
    ] {
        Config::load(
            Some(allowed.path()),
            &BTreeMap::new(),
            &Overrides::default(),
        )
        .unwrap_or_else(|error| panic!("{error}"));
    }
}

#[test]
fn debug_endpoints_are_on_for_the_embedded_demo_and_off_in_a_file_unless_it_says_so() {
    assert!(
        Config::load(None, &BTreeMap::new(), &Overrides::default())
            .unwrap()
            .server
            .debug_endpoints
    );
    let silent = write("[log]\nformat = \"json\"\n");
    let config =
        Config::load(Some(silent.path()), &BTreeMap::new(), &Overrides::default()).unwrap();
    assert!(!config.server.debug_endpoints);
    let asks = write("[server]\ndebug_endpoints = true\n");
    let config = Config::load(Some(asks.path()), &BTreeMap::new(), &Overrides::default()).unwrap();
    assert!(config.server.debug_endpoints);
}

#[test]
#[cfg_attr(
    not(feature = "sim"),
    ignore = "the config names the simulator's cameras"
)]
fn the_kubernetes_config_map_holds_a_valid_config() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/kubernetes/configmap.yaml");
    let yaml = std::fs::read_to_string(path).unwrap();
    let embedded: String = yaml
        .lines()
        .skip_while(|line| !line.trim_start().starts_with("rovis.toml: |"))
        .skip(1)
        .map(|line| format!("{}\n", line.strip_prefix("    ").unwrap_or(line)))
        .collect();
    let file = write(&embedded);
    let config = Config::load(Some(file.path()), &BTreeMap::new(), &Overrides::default()).unwrap();
    assert!(!config.server.debug_endpoints);
    assert_eq!(
        config.server.http_addr.to_string(),
        "0.0.0.0:8080",
        "probes reach it from outside the pod"
    );
    // The token comes from the Secret the Deployment mounts, never from the ConfigMap.
    let token_file = config
        .auth
        .token_file
        .expect("the ConfigMap names a token file");
    assert!(config.auth.token.is_none() && !config.auth.allow_unauthenticated);
    let deployment = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/kubernetes/deployment.yaml"),
    )
    .unwrap();
    let mount = token_file.parent().unwrap().to_str().unwrap();
    assert!(
        deployment.contains(&format!("mountPath: {mount}")),
        "{mount}"
    );
    assert!(
        deployment.contains("secretName: rovisd-token"),
        "{deployment}"
    );
    assert!(
        deployment.contains("OPENCV_IO_MAX_IMAGE_PIXELS"),
        "{deployment}"
    );
}

#[test]
#[cfg_attr(
    not(feature = "sim"),
    ignore = "the config names the simulator's cameras"
)]
fn the_example_config_in_deploy_loads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/rovis.toml");
    let config = Config::load(Some(&path), &BTreeMap::new(), &Overrides::default()).unwrap();
    assert!(config.cameras.iter().any(|camera| camera.id == "bumblebee"));
    assert!(
        config
            .cameras
            .iter()
            .any(|camera| camera.id == "workcell" && camera.frame_rate_hz() == 1.0)
    );
}

#[test]
fn opcua_is_off_by_default_and_needs_a_user_or_an_explicit_anonymous_waiver() {
    let config = Config::load(None, &BTreeMap::new(), &Overrides::default()).unwrap();
    assert!(!config.opcua.enabled);
    // On with nobody to log in: refused, saying how to fix it.
    let nobody = environment(&[("ROVIS_OPCUA__ENABLED", "true")]);
    let text = Config::load(None, &nobody, &Overrides::default())
        .unwrap_err()
        .to_string();
    assert!(
        text.contains("opcua.users") && text.contains("opcua.allow_anonymous"),
        "{text}"
    );
    let anonymous = environment(&[
        ("ROVIS_OPCUA__ENABLED", "true"),
        ("ROVIS_OPCUA__ALLOW_ANONYMOUS", "true"),
        ("ROVIS_OPCUA__LISTEN", "[::1]:4841"),
    ]);
    let config = Config::load(None, &anonymous, &Overrides::default()).unwrap();
    assert_eq!(config.opcua.endpoint_host(), "[::1]");
    assert_eq!(
        config.opcua.pki_dir(Path::new("/var/lib/rovis")),
        Path::new("/var/lib/rovis/opcua-pki")
    );

    let password = write("plc-secret\n");
    let section =
        |users: &str, extra: &str| write(&format!("[opcua]\nenabled = true\n{extra}\n{users}",));
    let user = |name: &str, file: &Path| {
        format!(
            "[[opcua.users]]\nname = \"{name}\"\npassword_file = \"{}\"\n",
            file.display()
        )
    };
    let good = section(&user("plc", password.path()), "");
    let config = Config::load(Some(good.path()), &BTreeMap::new(), &Overrides::default()).unwrap();
    assert_eq!(config.opcua.users[0].password(0).unwrap(), "plc-secret");

    let empty = write("\n");
    for (file, named, says) in [
        (
            section(&user("plc", Path::new("/nonexistent/password")), ""),
            "/nonexistent/password",
            "cannot read",
        ),
        (
            section(&user("plc", empty.path()), ""),
            "opcua.users[0].password_file",
            "1..256",
        ),
        (
            section(
                &format!(
                    "{}{}",
                    user("plc", password.path()),
                    user("plc", password.path())
                ),
                "",
            ),
            "opcua.users[1].name",
            "twice",
        ),
        (
            section(&user("plc", password.path()), "security = [\"none\"]"),
            "opcua.security",
            "anonymous clients only",
        ),
        (
            section(&user("plc", password.path()), "security = []"),
            "opcua.security",
            "basic256sha256-sign-encrypt",
        ),
        (
            section(&user("plc", password.path()), "security = [\"basic128\"]"),
            "security",
            "unknown variant",
        ),
        (
            section(&user("plc", password.path()), "host = \"plc.local:4840\""),
            "opcua.host",
            "no port",
        ),
        (
            section(
                &user("plc", password.path()),
                "application_uri = \"rovisd\"",
            ),
            "opcua.application_uri",
            "urn:",
        ),
    ] {
        let text = Config::load(Some(file.path()), &BTreeMap::new(), &Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(text.contains(named) && text.contains(says), "{text}");
    }
}

#[test]
fn tls_files_come_together_and_a_client_ca_needs_a_certificate() {
    for (pairs, named, says) in [
        (
            vec![("ROVIS_TLS__CERT_PATH", "/etc/rovis/tls/server.crt")],
            "tls.key_path",
            "tls.cert_path",
        ),
        (
            vec![("ROVIS_TLS__KEY_PATH", "/etc/rovis/tls/server.key")],
            "tls.cert_path",
            "tls.key_path",
        ),
        (
            vec![("ROVIS_TLS__CLIENT_CA_PATH", "/etc/rovis/tls/clients.crt")],
            "tls.client_ca_path",
            "tls.cert_path and tls.key_path",
        ),
        (
            vec![
                ("ROVIS_TLS__CERT_PATH", "/etc/rovis/tls/server.crt"),
                ("ROVIS_TLS__KEY_PATH", "/etc/rovis/tls/server.key"),
                ("ROVIS_TLS__CLIENT_CRL_PATH", "/etc/rovis/tls/clients.crl"),
            ],
            "tls.client_crl_path",
            "tls.client_ca_path",
        ),
    ] {
        let text = Config::load(None, &environment(&pairs), &Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(text.contains(named) && text.contains(says), "{text}");
    }
}

#[test]
fn priority_identities_need_client_certificates_and_real_names() {
    let tls = [
        ("ROVIS_TLS__CERT_PATH", "/etc/rovis/tls/server.crt"),
        ("ROVIS_TLS__KEY_PATH", "/etc/rovis/tls/server.key"),
    ];
    for (pairs, says) in [
        (
            vec![("ROVIS_SERVER__PRIORITY_IDENTITIES", r#"["robot.cell"]"#)],
            "tls.client_ca_path",
        ),
        (
            [
                &tls[..],
                &[("ROVIS_SERVER__PRIORITY_IDENTITIES", r#"["robot.cell"]"#)],
            ]
            .concat(),
            "tls.client_ca_path",
        ),
        (
            [
                &tls[..],
                &[
                    ("ROVIS_TLS__CLIENT_CA_PATH", "/etc/rovis/tls/clients.crt"),
                    (
                        "ROVIS_SERVER__PRIORITY_IDENTITIES",
                        r#"["robot.cell", " "]"#,
                    ),
                ],
            ]
            .concat(),
            "blank",
        ),
    ] {
        let text = Config::load(None, &environment(&pairs), &Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(
            text.contains("server.priority_identities") && text.contains(says),
            "{text}"
        );
    }
    let pairs = [
        &tls[..],
        &[
            ("ROVIS_TLS__CLIENT_CA_PATH", "/etc/rovis/tls/clients.crt"),
            ("ROVIS_SERVER__PRIORITY_IDENTITIES", r#"["robot.cell"]"#),
        ],
    ]
    .concat();
    let config = Config::load(None, &environment(&pairs), &Overrides::default()).unwrap();
    assert_eq!(config.server.priority_identities, ["robot.cell"]);
}

#[test]
fn storage_quotas_are_bounded() {
    for (key, value, named) in [
        ("ROVIS_STORAGE__MAX_TEMPLATES", "0", "storage.max_templates"),
        (
            "ROVIS_STORAGE__MAX_CONTAINERS",
            "100001",
            "storage.max_containers",
        ),
        ("ROVIS_STORAGE__MAX_EXAMPLES", "0", "storage.max_examples"),
        (
            "ROVIS_STORAGE__MAX_SCENE_OBJECTS",
            "0",
            "storage.max_scene_objects",
        ),
        (
            "ROVIS_STORAGE__MAX_TEMPLATE_PIXELS",
            "60000000",
            "storage.max_template_pixels",
        ),
    ] {
        let text = Config::load(None, &environment(&[(key, value)]), &Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(
            text.contains(named) && text.contains("is not in 1.."),
            "{text}"
        );
    }
    let config = Config::load(None, &BTreeMap::new(), &Overrides::default()).unwrap();
    assert_eq!(
        (
            config.storage.max_templates,
            config.storage.max_containers,
            config.storage.max_examples,
            config.storage.max_scene_objects
        ),
        (64, 64, 1_000, 1_000)
    );
}

#[test]
fn roles_tokens_and_identities_are_checked_and_named() {
    let load = |text: &str| {
        let file = write(text);
        Config::load(Some(file.path()), &BTreeMap::new(), &Overrides::default())
    };
    let token = |name: &str, role: &str| {
        format!("[[auth.tokens]]\nname = \"{name}\"\nrole = \"{role}\"\ntoken_file = \"/run/t\"\n")
    };
    let misspelt = load(&token("hmi", "enginer")).unwrap_err().to_string();
    assert!(
        misspelt.contains("enginer") && misspelt.contains("engineer"),
        "{misspelt}"
    );
    let twice = load(&(token("hmi", "operator") + &token("hmi", "viewer")))
        .unwrap_err()
        .to_string();
    assert!(
        twice.contains("auth.tokens[1].name") && twice.contains("already"),
        "{twice}"
    );
    let spaced = load(&token("line hmi", "operator"))
        .unwrap_err()
        .to_string();
    assert!(spaced.contains("auth.tokens[0].name"), "{spaced}");
    let clash = load(&format!(
        "[auth]\ntoken = \"t\"\n{}",
        token("default", "viewer")
    ))
    .unwrap_err()
    .to_string();
    assert!(clash.contains("auth.tokens[0].name"), "{clash}");
    let identity = load("[[auth.identities]]\nname = \"robot.cell\"\nrole = \"operator\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        identity.contains("auth.identities") && identity.contains("tls.client_ca_path"),
        "{identity}"
    );
    let config = load(&format!(
        "[auth]\nanonymous_role = \"viewer\"\n{}",
        token("hmi", "operator")
    ))
    .expect("valid");
    assert_eq!(config.auth.anonymous_role, Role::Viewer);
    assert_eq!(config.auth.tokens[0].role, Role::Operator);
}

#[test]
fn two_holders_with_one_token_are_refused_when_the_files_are_read() {
    let folder = tempfile::tempdir().unwrap();
    for name in ["a", "b", "empty"] {
        let text = if name == "empty" { "\n" } else { "same" };
        std::fs::write(folder.path().join(name), text).unwrap();
    }
    let tokens = |names: &[&str]| AuthConfig {
        tokens: names
            .iter()
            .map(|name| TokenConfig {
                name: (*name).into(),
                role: Role::Viewer,
                token_file: folder.path().join(name),
            })
            .collect(),
        ..AuthConfig::default()
    };
    let twins = tokens(&["a", "b"])
        .tokens_in_force()
        .unwrap_err()
        .to_string();
    assert!(
        twins.contains("auth.tokens[1].token_file") && twins.contains("same token as 'a'"),
        "{twins}"
    );
    let empty = tokens(&["empty"])
        .tokens_in_force()
        .unwrap_err()
        .to_string();
    assert!(empty.contains("is empty"), "{empty}");
    let one = tokens(&["a"]).tokens_in_force().unwrap();
    assert_eq!(
        (one[0].name.as_str(), one[0].secret.as_str()),
        ("a", "same")
    );
}

/// A rovisd built without the simulator (`--no-default-features`) starts with no cameras and
/// refuses a config that names the simulator's drivers, saying which build to use instead.
#[test]
fn without_the_simulator_there_are_no_default_cameras_and_its_drivers_are_refused() {
    assert!(cameras_by_default(false).is_empty());
    for camera in [
        CameraConfig::synthetic("bumblebee"),
        CameraConfig::workcell("workcell"),
    ] {
        let error = cameras::validate(std::slice::from_ref(&camera), false).unwrap_err();
        let text = error.to_string();
        assert!(
            text.contains(&format!("cameras[0] ('{}')", camera.id)),
            "{text}"
        );
        assert!(text.contains("feature `sim`"), "{text}");
    }
    let files = CameraConfig {
        synthetic: None,
        files: Some(FilesCameraConfig {
            path: "recordings".into(),
        }),
        ..CameraConfig::synthetic("replay")
    };
    cameras::validate(&[files], false).expect("a files camera needs no simulator");
}

#[test]
fn a_genicam_camera_reads_its_features_in_order_and_bad_keys_are_named() {
    let good = write(
        "[[cameras]]\nid = \"line\"\n[cameras.genicam]\ndevice = \"21234567\"\ntrigger = \"software\"\n\
         features = [{ name = \"PixelFormat\", value = \"BayerRG8\" }, { name = \"ExposureTime\", value = 8000.0 }, \
         { name = \"Width\", value = 2048 }, { name = \"ReverseX\", value = true }]\n",
    );
    let config = Config::load(Some(good.path()), &BTreeMap::new(), &Overrides::default()).unwrap();
    let genicam = config.cameras[0].genicam.clone().unwrap();
    use super::FeatureSettingValue::{Boolean, Float, Integer, Text};
    let features: Vec<_> = genicam
        .features
        .iter()
        .map(|feature| (feature.name.as_str(), feature.value.clone()))
        .collect();
    assert_eq!(
        features,
        [
            ("PixelFormat", Text("BayerRG8".into())),
            ("ExposureTime", Float(8000.0)),
            ("Width", Integer(2048)),
            ("ReverseX", Boolean(true)),
        ]
    );
    assert_eq!((genicam.buffers, genicam.trigger.as_str()), (8, "software"));
    for (table, named) in [
        ("device = \"\"", "genicam.device"),
        ("device = \"x\"\nbuffers = 1", "genicam.buffers"),
        (
            "device = \"x\"\ntrigger = \"when ready\"",
            "genicam.trigger",
        ),
        (
            "device = \"x\"\nframe_timeout_ms = 5",
            "genicam.frame_timeout_ms",
        ),
        ("device = \"x\"\nexposure = 5", "exposure"),
    ] {
        let bad = write(&format!(
            "[[cameras]]\nid = \"line\"\n[cameras.genicam]\n{table}\n"
        ));
        let error =
            Config::load(Some(bad.path()), &BTreeMap::new(), &Overrides::default()).unwrap_err();
        assert!(error.to_string().contains(named), "{table}: {error}");
    }
}
