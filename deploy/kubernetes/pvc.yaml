# The model store, shared by every replica: ReadWriteMany (NFS, CephFS, EFS, Azure Files, Filestore...).
# Versions are published by an atomic rename of a fully written directory, so readers never see a partial one.
# Alternative without RWX storage: mount the store read-only in the serving replicas (a ReadOnlyMany volume, or
# an image/volume populated by CI) and publish from a single trainer (one replica, or `meshae-lab` offline).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: meshae-models
  namespace: meshae
  labels:
    app.kubernetes.io/name: meshae
spec:
  accessModes: ["ReadWriteMany"]
  # storageClassName: nfs-client     # a class that supports ReadWriteMany
  resources:
    requests:
      storage: 20Gi
