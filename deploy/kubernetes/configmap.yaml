# Server flags, read by deployment.yaml as environment variables and passed as arguments
# (--listen, --model-store and --data-root come from the image's ENTRYPOINT).
apiVersion: v1
kind: ConfigMap
metadata:
  name: meshae-server
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae
data:
  MESHAE_WORKERS: "2"                  # heavy calls run concurrently per replica (match the CPU request)
  MESHAE_QUEUE: "8"                    # queued beyond the running ones; a full queue answers RESOURCE_EXHAUSTED
  MESHAE_MAX_MESSAGE_BYTES: "67108864" # 64 MiB
  MESHAE_RESCAN_SECONDS: "10"          # how soon a new model version in the shared store is served
  MESHAE_SHUTDOWN_GRACE_SECONDS: "20"  # drain time on SIGTERM; keep below terminationGracePeriodSeconds
  MESHAE_LOG_LEVEL: "info"
