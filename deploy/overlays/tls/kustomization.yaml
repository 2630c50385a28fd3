# The small render over TLS both ways. The Secret sppm-tls holds one
# certificate for both names, sppm-coordinator and sppm-worker (tls.crt,
# tls.key), and the CA that signed it (ca.crt):
#   kubectl create secret generic sppm-tls --from-file=tls.crt --from-file=tls.key --from-file=ca.crt
# The coordinator checks the workers against the name sppm-worker (they are
# called back at their pod IPs), the workers the coordinator against
# sppm-coordinator. Kubernetes' gRPC probes speak no TLS, so the probes
# here are TCP ones: they tell that the port is open, not the health.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../small
patches:
  - target:
      kind: Job
      name: sppm-coordinator
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-cert
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /tls/tls.crt
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-key
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /tls/tls.key
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-ca
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /tls/ca.crt
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-domain
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: sppm-worker
      - op: add
        path: /spec/template/spec/containers/0/volumeMounts/-
        value: {name: tls, mountPath: /tls, readOnly: true}
      - op: add
        path: /spec/template/spec/volumes/-
        value: {name: tls, secret: {secretName: sppm-tls}}
      - op: replace
        path: /spec/template/spec/containers/0/readinessProbe
        value: {tcpSocket: {port: 7100}, periodSeconds: 5}
      - op: replace
        path: /spec/template/spec/containers/0/livenessProbe
        value: {tcpSocket: {port: 7100}, initialDelaySeconds: 10, periodSeconds: 20}
  - target:
      kind: Job
      name: sppm-workers
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-cert
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /tls/tls.crt
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-key
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /tls/tls.key
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-ca
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /tls/ca.crt
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-domain
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: sppm-coordinator
      - op: add
        path: /spec/template/spec/containers/0/volumeMounts
        value: [{name: tls, mountPath: /tls, readOnly: true}]
      - op: add
        path: /spec/template/spec/volumes
        value: [{name: tls, secret: {secretName: sppm-tls}}]
      - op: replace
        path: /spec/template/spec/containers/0/readinessProbe
        value: {tcpSocket: {port: 7000}, periodSeconds: 5}
      - op: replace
        path: /spec/template/spec/containers/0/livenessProbe
        value: {tcpSocket: {port: 7000}, initialDelaySeconds: 10, periodSeconds: 20}
