# Optional: everything else names this namespace.
apiVersion: v1
kind: Namespace
metadata:
  name: meshae
  labels:
    app.kubernetes.io/part-of: meshae
