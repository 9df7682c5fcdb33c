# Serving scales by replicas: they are stateless apart from the shared model store.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: meshae
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: meshae
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
