# A production-sized render: 1024 x 1024 until 95% of the pixels have an
# error bound under 2% (or an hour), on 16 workers of 8 cores each.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
patches:
  - target:
      kind: Job
      name: sppm-coordinator
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --width
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: "1024"
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --height
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: "1024"
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --target-error
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: "0.02"
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --time-limit
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: "3600"
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/cpu
        value: "4"
      - op: replace
        path: /spec/template/spec/containers/0/resources/limits/memory
        value: 16Gi
  - target:
      kind: Job
      name: sppm-workers
    patch: |-
      - op: replace
        path: /spec/completions
        value: 16
      - op: replace
        path: /spec/parallelism
        value: 16
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/cpu
        value: "8"
      - op: replace
        path: /spec/template/spec/containers/0/resources/limits/memory
        value: 8Gi
