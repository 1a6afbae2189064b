apiVersion: apps/v1
kind: Deployment
metadata:
  name: rovisd
  labels: { app.kubernetes.io/name: rovisd }
spec:
  # One replica: rovisd owns the cell's cameras, and a device has one owner.
  replicas: 1
  strategy: { type: Recreate }
  selector:
    matchLabels: { app.kubernetes.io/name: rovisd }
  template:
    metadata:
      labels: { app.kubernetes.io/name: rovisd }
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      terminationGracePeriodSeconds: 20
      securityContext: { runAsNonRoot: true, runAsUser: 10001 }
      containers:
        - name: rovisd
          image: rovisd:latest
          args: ["--config", "/etc/rovis/rovis.toml"]
          ports:
            - { name: grpc, containerPort: 50051 }
            - { name: http, containerPort: 8080 }
          env:
            - { name: RUST_LOG, value: info }
            # OpenCV's own decode ceiling, behind rovisd's header check (the same 50 MP).
            - { name: OPENCV_IO_MAX_IMAGE_PIXELS, value: "50000000" }
          livenessProbe:
            httpGet: { path: /healthz, port: http }
            periodSeconds: 10
            failureThreshold: 3
          readinessProbe:
            # Ready once every configured camera has delivered a frame.
            httpGet: { path: /readyz, port: http }
            periodSeconds: 5
            failureThreshold: 2
          resources:
            requests: { cpu: "1", memory: 512Mi }
            limits: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: config, mountPath: /etc/rovis }
            - { name: token, mountPath: /etc/rovis/secret, readOnly: true }
            - { name: data, mountPath: /var/lib/rovis }
      volumes:
        - name: config
          configMap: { name: rovisd-config }
        # The bearer token for gRPC and HTTP (health and readiness stay open). Create it first:
        #   kubectl create secret generic rovisd-token --from-literal=token=$(openssl rand -hex 32)
        - name: token
          secret: { secretName: rovisd-token, defaultMode: 0400 }
        # Taught examples live here. emptyDir keeps them for the pod's life only; use a
        # PersistentVolumeClaim to keep them across rescheduling.
        - name: data
          emptyDir: {}
