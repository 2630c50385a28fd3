# One render on a cluster: the coordinator as a Job behind a Service that
# the workers join, the workers as an Indexed Job that ends with the render,
# the token from a Secret, the scene and the output on a volume.
# Render it with `kubectl kustomize deploy/overlays/small` (or apply the
# overlay with `kubectl apply -k`); the Secret sppm-token must exist first:
#   kubectl create secret generic sppm-token --from-literal=token="$(openssl rand -hex 16)"
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/name: sppm
    includeTemplates: true
resources:
  - data-pvc.yaml
  - coordinator-service.yaml
  - coordinator-job.yaml
  - workers-job.yaml
images:
  - name: sppm
    newTag: "0.1.0"
