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
      # No prometheus.io/scrape annotations: /metrics needs the bearer token, which scrapers
      # driven by annotations cannot send. servicemonitor.yaml scrapes with it.
      labels: { app.kubernetes.io/name: rovisd }
    spec:
      terminationGracePeriodSeconds: 20
      # rovisd calls no Kubernetes API: no service-account token in the pod.
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # The data volume is writable by the image's user.
        fsGroup: 10001
        seccompProfile: { type: RuntimeDefault }
      containers:
        - name: rovisd
          image: rovisd:latest
          args: ["--config", "/etc/rovis/rovis.toml"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            capabilities: { drop: ["ALL"] }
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
            - { name: config, mountPath: /etc/rovis, readOnly: true }
            - { name: token, mountPath: /etc/rovis/secret, readOnly: true }
            - { name: data, mountPath: /var/lib/rovis }
            # The root file system is read-only; anything a library writes to /tmp goes here.
            - { name: tmp, mountPath: /tmp }
      volumes:
        - name: config
          configMap: { name: rovisd-config }
        # The bearer token for gRPC, HTTP and the metrics scrape (health and readiness stay
        # open). Create it first:
        #   kubectl create secret generic rovisd-token --from-literal=token=$(openssl rand -hex 32)
        - name: token
          secret: { secretName: rovisd-token, defaultMode: 0400 }
        # storage.data_dir: templates, tasks, results, containers, calibrations and taught
        # examples, kept across restarts and rescheduling (persistentvolumeclaim.yaml).
        - name: data
          persistentVolumeClaim: { claimName: rovisd-data }
        - name: tmp
          emptyDir: { sizeLimit: 64Mi }
