# A data-parallel training of N ranks (docs/design.md section 14) as an Indexed Job plus a headless Service.
#
# Why an Indexed Job and not Kubeflow's PyTorchJob: it is built into Kubernetes (stable since 1.24), so the job runs
# on any cluster without installing an operator, and it gives exactly what the rendezvous needs: a stable index per
# pod (the rank, from the job-completion-index annotation) and, with `subdomain`, a stable DNS name for rank 0
# (meshae-train-0.meshae-train). meshae reads the same WORLD_SIZE / RANK / MASTER_ADDR / MASTER_PORT variables a
# PyTorchJob sets, so the same container runs under that operator unchanged where one is installed.
#
# Failure: a rank that dies makes the others exit non-zero within --collective-timeout, naming it, and the Job fails
# (backoffLimit 0, restartPolicy Never: pods restarted one by one could rejoin a dying group's store, so the group
# restarts as a whole instead). Start it again with
#   kubectl -n meshae delete job meshae-train && kubectl apply -f deploy/kubernetes/training/
# and --resume continues from the last checkpoint rank 0 wrote on the shared volume (the other ranks receive it from
# rank 0). Nothing is published until the training ends: rank 0 then publishes one version into the model store
# (--publish, the store's atomic rename), which the serving Deployment's rescan picks up (hot reload,
# --rescan-seconds).
#
# Set WORLD_SIZE, completions and parallelism to the same N. Run: kubectl apply -f deploy/kubernetes/training/
apiVersion: v1
kind: Service
metadata:
  name: meshae-train
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae-train
spec:
  clusterIP: None          # headless: DNS names for the pods, no load balancing
  publishNotReadyAddresses: true  # rank 0 must be resolvable before any probe could pass
  selector:
    app.kubernetes.io/name: meshae-train
  ports:
    - name: rendezvous
      port: 29500
---
apiVersion: batch/v1
kind: Job
metadata:
  name: meshae-train
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae-train
spec:
  completionMode: Indexed
  completions: 2           # = WORLD_SIZE
  parallelism: 2           # = WORLD_SIZE: every rank runs at once
  backoffLimit: 0          # one failed rank fails the Job; re-create it to resume (see above)
  template:
    metadata:
      labels:
        app.kubernetes.io/name: meshae-train
    spec:
      subdomain: meshae-train   # pod DNS: meshae-train-<index>.meshae-train.meshae.svc
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: train
          image: registry.example.com/meshae:0.1.0   # the serving image: it carries meshae-lab
          imagePullPolicy: IfNotPresent
          command: ["meshae-lab"]
          args:
            - train
            - --dataset=/var/lib/meshae/data/faust_r
            - --split=unknown-individuals
            - --model=autoencoder
            - --epochs=150
            - --out=/tmp/model              # the local copy; the served one is published below
            - --checkpoint-dir=/var/lib/meshae/training/faust-ui/checkpoints   # rank 0 writes and reads it
            - --operator-cache=/var/lib/meshae/training/faust-ui/operators     # shared: each shape computed once
            - --publish=/var/lib/meshae/models
            - --name=faust-ui
            - --resume                      # a restarted group continues; a first run starts from scratch
            - --collective-timeout=300
            - --torch-threads=1
            - --json
          env:
            - name: WORLD_SIZE
              value: "2"
            - name: RANK
              valueFrom:
                fieldRef:
                  fieldPath: metadata.annotations['batch.kubernetes.io/job-completion-index']
            - name: MASTER_ADDR
              value: meshae-train-0.meshae-train
            - name: MASTER_PORT
              value: "29500"
          ports:
            - name: rendezvous     # rank 0 hosts the store here; every rank's Gloo pairs use ephemeral ports
              containerPort: 29500
          resources:
            requests:
              cpu: "1"             # one LibTorch thread per rank (--torch-threads); add ranks, not threads
              memory: 6Gi
            limits:
              memory: 6Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: models
              mountPath: /var/lib/meshae/models
            - name: training
              mountPath: /var/lib/meshae/training
            - name: data
              mountPath: /var/lib/meshae/data
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: models             # the serving Deployment's store (../pvc.yaml)
          persistentVolumeClaim:
            claimName: meshae-models
        - name: training           # checkpoints and operators, shared by the ranks (ReadWriteMany)
          persistentVolumeClaim:
            claimName: meshae-training
        - name: data               # the collection to train on; replace with your dataset volume
          persistentVolumeClaim:
            claimName: meshae-datasets
            readOnly: true
        - name: tmp
          emptyDir: {}
---
# Checkpoints and the operator cache of the trainings: ReadWriteMany, as the model store.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: meshae-training
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae-train
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 20Gi
