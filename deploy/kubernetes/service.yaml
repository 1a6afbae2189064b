apiVersion: v1
kind: Service
metadata:
  name: rovisd
  labels: { app.kubernetes.io/name: rovisd }
spec:
  selector: { app.kubernetes.io/name: rovisd }
  ports:
    - { name: grpc, port: 50051, targetPort: grpc, appProtocol: grpc }
    - { name: http, port: 8080, targetPort: http }
