apiVersion: v1
kind: ConfigMap
metadata:
  name: rovisd-config
  labels: { app.kubernetes.io/name: rovisd }
data:
  rovis.toml: |
    [server]
    grpc_addr = "0.0.0.0:50051"
    http_addr = "0.0.0.0:8080"
    # max_concurrent_requests: 8 per core by default (the pod's CPU limit is 2)
    debug_endpoints = false

    [auth]
    # The Deployment mounts the rovisd-token Secret here; rovisd will not listen on 0.0.0.0
    # without a token.
    token_file = "/etc/rovis/secret/token"

    [log]
    format = "json"

    [storage]
    data_dir = "/var/lib/rovis"

    [[cameras]]
    id = "bumblebee"
    frame_rate_hz = 10
    [cameras.synthetic]
    illuminance_lux = 570
