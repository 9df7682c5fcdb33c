# Optional bearer token. When mounted (see the commented lines in deployment.yaml), the server requires
# 'authorization: Bearer <token>' on every call except the health service; clients pass --token-file.
# Make a real one with:
#   kubectl -n meshae create secret generic meshae-token --from-literal=token="$(openssl rand -hex 32)"
apiVersion: v1
kind: Secret
metadata:
  name: meshae-token
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae
type: Opaque
stringData:
  token: "replace-me-with-a-long-random-string"
