apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: rovisd-data
  labels: { app.kubernetes.io/name: rovisd }
spec:
  # One pod writes the SQLite database (replicas: 1, strategy Recreate).
  accessModes: ["ReadWriteOnce"]
  resources:
    # Results keep a thumbnail each (about 30 kB; 200 per task by default), templates their
    # PNG: a few hundred MB serve a cell with dozens of tasks.
    requests: { storage: 1Gi }
