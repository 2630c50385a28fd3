#!/bin/bash
# Uniform against adaptive photons (`--photon-sampler adaptive`, issue 44),
# with our path tracer beside them where PT=1, at equal time against each
# scene's reference (its size is the benchmark's): one worker with every
# core, T seconds a render (default 120), ROUNDS rounds (default 1), the
# two samplers interleaved. SCENES the scenes' folders under scenes/
# (default "door-ajar two-rooms"), FLAGS more `bench accuracy` flags (e.g.
# "--exclude-above 20"), SPPM the binary, OUT the folder of the CSVs (one
# sub-folder a scene, sampler and round).
#
#   OUT=benches/results/photon-chains PT=1 benches/photon-chains.sh
#   OUT=benches/results/photon-chains SCENES=cornell-box T=60 benches/photon-chains.sh
#   OUT=benches/results/photon-chains SCENES="caustic sharp-caustic" FLAGS="--exclude-above 20" T=60 benches/photon-chains.sh
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
B=${SPPM:-$ROOT/target/release/sppm}
T=${T:-120}
OUT=${OUT:-$(mktemp -d)}
for r in $(seq 1 "${ROUNDS:-1}"); do
  for scene in ${SCENES:-door-ajar two-rooms}; do
    S=$ROOT/scenes/$scene
    with_pt=sppm
    [ "${PT:-0}" = 1 ] && with_pt=sppm,pt
    "$B" bench accuracy "$S/scene.gltf" --reference "$S/reference.exr" --time-limit "$T" ${FLAGS:-} \
      --integrators "$with_pt" --flags "sppm=--photon-sampler independent" --out "$OUT/$scene-uniform-$r" \
      | sed "s/^/$scene round $r uniform: /"
    "$B" bench accuracy "$S/scene.gltf" --reference "$S/reference.exr" --time-limit "$T" ${FLAGS:-} \
      --integrators sppm --flags "sppm=--photon-sampler adaptive" --out "$OUT/$scene-adaptive-$r" \
      | sed "s/^/$scene round $r adaptive: /"
  done
done
