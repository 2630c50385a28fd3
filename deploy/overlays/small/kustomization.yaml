# A small render to try a cluster with: 128 x 128, 32 iterations of 50,000
# photons, two workers. tests/deploy.rs runs these very commands as local
# processes and checks the image against `sppm render --workers 2`.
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
        value: "128"
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --height
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: "128"
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --iterations
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: "32"
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --photons-per-iteration
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: "50000"
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --seed
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: "1"
  - target:
      kind: Job
      name: sppm-workers
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/cpu
        value: "1"
