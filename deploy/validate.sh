#!/usr/bin/env bash
# Every overlay rendered with kustomize (kubectl's) and every object it
# makes checked against the Kubernetes API's schemas, strictly (an unknown
# field fails), offline: kubernetes-validate ships the schemas.
#   deploy/validate.sh KUBERNETES_VALIDATE [OUT_DIR]
set -euo pipefail
validate="${1:?usage: deploy/validate.sh PATH_TO_kubernetes-validate [OUT_DIR]}"
out="${2:-$(mktemp -d)}"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
cd "$(dirname "$0")"
for overlay in overlays/*/; do
  name="$(basename "$overlay")"
  kubectl kustomize "$overlay" > "$out/$name.yaml"
  objects="$(grep -c '^kind: ' "$out/$name.yaml")"
  "$validate" --strict --kubernetes-version 1.32.0 --quiet "$out/$name.yaml"
  echo "deploy/$overlay: $objects objects valid"
done
