# The Prometheus Operator's scrape of /metrics, with the bearer token rovisd requires there
# (the same Secret the Deployment mounts). Without the operator, give a plain Prometheus the
# token in its scrape config: `authorization: { credentials_file: ... }`.
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: rovisd
  labels: { app.kubernetes.io/name: rovisd }
spec:
  selector:
    matchLabels: { app.kubernetes.io/name: rovisd }
  endpoints:
    - port: http
      path: /metrics
      interval: 15s
      authorization:
        type: Bearer
        credentials: { name: rovisd-token, key: token }
