# The scenes a render reads beyond those built into the image
# (/opt/sppm/scenes), and its output: the EXR, the PNG preview, the error
# estimate's files and the checkpoint, under /data/out.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: sppm-data
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 2Gi
