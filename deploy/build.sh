#!/usr/bin/env bash
# The container image's build steps, as a script CI runs too (.ci/run):
# builds the two binaries and installs them, with the scenes, under PREFIX.
#   deploy/build.sh /opt/sppm      # in the Dockerfile
#   deploy/build.sh /tmp/sppm-image  # in CI, which then runs what it installed
set -euo pipefail
prefix="${1:?usage: deploy/build.sh PREFIX}"
cd "$(dirname "$0")/.."
cargo build --release --locked --bins -p sppm-worker -p sppm-coordinator
install -D -m 0755 target/release/sppm "$prefix/bin/sppm"
install -D -m 0755 target/release/sppm-worker "$prefix/bin/sppm-worker"
# The scenes the manifests name (/opt/sppm/scenes/...), without the
# validator's node packages.
mkdir -p "$prefix/scenes"
for d in scenes/*/; do
  name="$(basename "$d")"
  [ "$name" = validate ] && continue
  cp -R "$d" "$prefix/scenes/$name"
done
chmod -R a+rX "$prefix"
# What was installed runs.
"$prefix/bin/sppm" --version
"$prefix/bin/sppm-worker" --version
test -f "$prefix/scenes/cornell-box/scene.gltf"
