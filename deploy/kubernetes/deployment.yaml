# meshae-server replicas behind the `meshae` Service. The image's ENTRYPOINT supplies --listen 0.0.0.0:50051,
# --model-store /var/lib/meshae/models and --data-root /var/lib/meshae/data; args add the tunables from the
# ConfigMap. Probes use Kubernetes' native gRPC probe (grpc.health.v1; Kubernetes >= 1.24) on the service name
# meshae.v1.Meshae: NOT_SERVING until the model store is loaded, and again while it drains after SIGTERM. The plain
# check ("") also turns NOT_SERVING when a model's newest version was refused; the probes do not ask it, since a
# restart cannot fix a bad version on the shared volume (alert on it, or on meshae_store_refused_versions, instead).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: meshae
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: meshae
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: meshae
      annotations:
        # Prometheus' kubernetes_sd pod role (the common relabelling convention) scrapes the metrics port; with the
        # Prometheus Operator, a PodMonitor on the port named "metrics" does the same.
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
        prometheus.io/path: /metrics
    spec:
      # Longer than --shutdown-limit-seconds (the grace, 20, + 15): the server exits by then whatever runs.
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001      # the image's user `meshae`
        runAsGroup: 10001
        fsGroup: 10001        # makes the model-store volume writable by it
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: meshae
          image: registry.example.com/meshae:0.1.0   # replace with your registry (see deploy/README.md)
          imagePullPolicy: IfNotPresent
          envFrom:
            - configMapRef:
                name: meshae-server
          args:
            - --workers=$(MESHAE_WORKERS)
            - --queue=$(MESHAE_QUEUE)
            - --max-message-bytes=$(MESHAE_MAX_MESSAGE_BYTES)
            - --rescan-seconds=$(MESHAE_RESCAN_SECONDS)
            - --shutdown-grace-seconds=$(MESHAE_SHUTDOWN_GRACE_SECONDS)
            - --metrics-listen=0.0.0.0:9090
            - --log-level=$(MESHAE_LOG_LEVEL)
            # Bearer token (secret-token.yaml); also uncomment the volume and its mount below:
            # - --token-file=/etc/meshae/token/token
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics        # GET /metrics, Prometheus text format (docs/design.md section 9.6)
              containerPort: 9090
              protocol: TCP
          startupProbe:            # loading a large store can take a while; liveness waits for it
            grpc:
              port: 50051
              service: meshae.v1.Meshae
            periodSeconds: 5
            failureThreshold: 60
          readinessProbe:
            grpc:
              port: 50051
              service: meshae.v1.Meshae
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
              service: meshae.v1.Meshae
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 4Gi          # no CPU limit: throttling hurts latency; the worker pool bounds the work
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: models
              mountPath: /var/lib/meshae/models
            - name: data
              mountPath: /var/lib/meshae/data
              readOnly: true
            - name: tmp
              mountPath: /tmp
            # - name: token
            #   mountPath: /etc/meshae/token
            #   readOnly: true
      volumes:
        - name: models
          persistentVolumeClaim:
            claimName: meshae-models
        # Datasets that Train --server-dataset may name. Empty here; mount a dataset volume to train in-cluster.
        - name: data
          emptyDir: {}
        - name: tmp
          emptyDir: {}
        # - name: token
        #   secret:
        #     secretName: meshae-token
        #     defaultMode: 0440
