//! The deploy manifests hold together and run as the security notes say: every manifest a
//! Kubernetes object of a known kind, the Deployment's references resolved among them (the
//! ConfigMap, the Secret, the claim, the ports its probes and the scrape name), the container
//! locked down (non-root, no privilege escalation, read-only root, no capabilities, the
//! runtime's seccomp profile, no service-account token), the data on a claim at the config's
//! data_dir, the metrics scraped with the token, and the Containerfile preparing that folder
//! for its user. No Kubernetes schema tool is in the package registries here, so the schema is
//! the fields this checks.

use std::path::{Path, PathBuf};

use serde_yaml::Value;

fn deploy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy")
}

/// Every manifest of deploy/kubernetes, by kind.
fn manifests() -> Vec<(String, Value)> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(deploy().join("kubernetes")).expect("deploy/kubernetes") {
        let path = entry.expect("an entry").path();
        let text = std::fs::read_to_string(&path).expect("a manifest");
        let value: Value = serde_yaml::from_str(&text)
            .unwrap_or_else(|error| panic!("{}: {error}", path.display()));
        let kind = value["kind"].as_str().unwrap_or_default().to_owned();
        let known = [
            ("Deployment", "apps/v1"),
            ("Service", "v1"),
            ("ConfigMap", "v1"),
            ("PersistentVolumeClaim", "v1"),
            ("ServiceMonitor", "monitoring.coreos.com/v1"),
        ];
        assert!(
            known
                .iter()
                .any(|(name, api)| *name == kind && value["apiVersion"] == *api),
            "{}: kind {kind:?} of apiVersion {:?} is none of {known:?}",
            path.display(),
            value["apiVersion"]
        );
        assert!(
            value["metadata"]["name"].is_string(),
            "{}: no name",
            path.display()
        );
        found.push((kind, value));
    }
    found
}

fn one<'a>(manifests: &'a [(String, Value)], kind: &str) -> &'a Value {
    let mut of_kind = manifests.iter().filter(|(found, _)| found == kind);
    let first = of_kind.next().map(|(_, value)| value);
    assert!(of_kind.next().is_none(), "one {kind}");
    first.unwrap_or_else(|| panic!("no {kind} in deploy/kubernetes"))
}

fn text(value: &Value) -> &str {
    value.as_str().unwrap_or_default()
}

#[test]
fn the_kubernetes_manifests_resolve_and_lock_the_container_down() {
    let manifests = manifests();
    let deployment = one(&manifests, "Deployment");
    let pod = &deployment["spec"]["template"]["spec"];
    assert_eq!(pod["automountServiceAccountToken"], false);
    assert_eq!(pod["securityContext"]["runAsNonRoot"], true);
    assert_eq!(
        pod["securityContext"]["seccompProfile"]["type"],
        "RuntimeDefault"
    );
    let containers = pod["containers"].as_sequence().expect("containers");
    assert_eq!(containers.len(), 1);
    let container = &containers[0];
    let locked = &container["securityContext"];
    assert_eq!(locked["allowPrivilegeEscalation"], false);
    assert_eq!(locked["readOnlyRootFilesystem"], true);
    assert_eq!(locked["capabilities"]["drop"][0], "ALL");
    assert!(
        locked["capabilities"]["add"].is_null(),
        "no capability added"
    );

    // Volumes: each mount names a volume, each volume what it needs from the other manifests.
    let volumes = pod["volumes"].as_sequence().expect("volumes");
    let volume = |name: &str| {
        volumes
            .iter()
            .find(|volume| volume["name"] == name)
            .unwrap_or_else(|| panic!("no volume {name}"))
    };
    for mount in container["volumeMounts"].as_sequence().expect("mounts") {
        volume(text(&mount["name"]));
    }
    let named = |kind: &str| text(&one(&manifests, kind)["metadata"]["name"]).to_owned();
    assert_eq!(
        volume("config")["configMap"]["name"],
        named("ConfigMap").as_str()
    );
    assert_eq!(
        volume("data")["persistentVolumeClaim"]["claimName"],
        named("PersistentVolumeClaim").as_str()
    );
    assert!(
        volume("data")["emptyDir"].is_null(),
        "data outlives the pod"
    );

    // The configuration the ConfigMap carries is rovisd's, with its data where the claim is
    // mounted and its token where the Secret is.
    let config: toml::Table =
        toml::from_str(text(&one(&manifests, "ConfigMap")["data"]["rovis.toml"]))
            .expect("rovis.toml in the ConfigMap parses");
    let mount_of = |name: &str| {
        container["volumeMounts"]
            .as_sequence()
            .and_then(|mounts| mounts.iter().find(|mount| mount["name"] == name))
            .map(|mount| text(&mount["mountPath"]).to_owned())
            .unwrap_or_default()
    };
    assert_eq!(
        config["storage"]["data_dir"].as_str(),
        Some(mount_of("data").as_str())
    );
    let token_file = config["auth"]["token_file"].as_str().expect("a token file");
    assert!(token_file.starts_with(&mount_of("token")), "{token_file}");

    // Ports: the probes', the Service's targets and the scrape's port are the container's.
    let ports: Vec<&str> = container["ports"]
        .as_sequence()
        .expect("ports")
        .iter()
        .map(|port| text(&port["name"]))
        .collect();
    for probe in ["livenessProbe", "readinessProbe"] {
        let port = text(&container[probe]["httpGet"]["port"]);
        assert!(ports.contains(&port), "{probe} port {port}");
    }
    let service = one(&manifests, "Service");
    let labels = &deployment["spec"]["template"]["metadata"]["labels"];
    for (key, value) in service["spec"]["selector"]
        .as_mapping()
        .expect("a selector")
    {
        assert_eq!(&labels[key], value, "the Service selects the pod");
    }
    let service_ports: Vec<&str> = service["spec"]["ports"]
        .as_sequence()
        .expect("service ports")
        .iter()
        .map(|port| {
            assert!(ports.contains(&text(&port["targetPort"])), "{port:?}");
            text(&port["name"])
        })
        .collect();

    // Metrics: no annotation scrape (it could not send the token); the ServiceMonitor sends it.
    assert!(
        deployment["spec"]["template"]["metadata"]["annotations"]["prometheus.io/scrape"].is_null()
    );
    let monitor = one(&manifests, "ServiceMonitor");
    let endpoint = &monitor["spec"]["endpoints"][0];
    assert_eq!(endpoint["path"], "/metrics");
    assert!(service_ports.contains(&text(&endpoint["port"])));
    let secret = text(&volume("token")["secret"]["secretName"]);
    assert_eq!(endpoint["authorization"]["credentials"]["name"], secret);
    assert_eq!(endpoint["authorization"]["type"], "Bearer");
}

#[test]
fn the_container_image_prepares_its_data_folder_for_its_user() {
    let containerfile =
        std::fs::read_to_string(deploy().join("Containerfile")).expect("deploy/Containerfile");
    let config: toml::Table = toml::from_str(
        &std::fs::read_to_string(deploy().join("rovis.toml")).expect("deploy/rovis.toml"),
    )
    .expect("deploy/rovis.toml parses");
    let data_dir = config["storage"]["data_dir"].as_str().expect("data_dir");
    let user = containerfile
        .lines()
        .find_map(|line| line.strip_prefix("USER "))
        .expect("a USER")
        .trim();
    assert_ne!(user, "root");
    assert!(
        containerfile
            .lines()
            .any(|line| line.trim() == format!("VOLUME {data_dir}")),
        "the data folder {data_dir} is a volume"
    );
    // Created owned by the user before USER takes effect (a volume mounted over a folder the
    // image does not have is root's).
    let prepared = containerfile.lines().any(|line| {
        line.contains(data_dir)
            && (line.contains(&format!("-o {user}")) || line.contains(&format!("chown {user}")))
    });
    assert!(
        prepared,
        "the Containerfile creates {data_dir} owned by {user}"
    );
}
