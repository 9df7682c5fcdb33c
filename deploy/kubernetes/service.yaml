apiVersion: v1
kind: Service
metadata:
  name: meshae
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: meshae
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
