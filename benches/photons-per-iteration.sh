#!/bin/bash
# Equal total photons (256 x 65,536 = 16.8 M) at 1x, 4x, 16x and 64x the
# default photons per iteration (65,536 at 256 x 256): cornell-box, one
# worker with every core, each image against the Mitsuba reference
# (BENCHMARKS.md, "Time to error"). SEEDS (default 1000) the seeds, KS
# (default "1 4 16 64") the multiples, FLAGS more render flags for every
# run (e.g. FLAGS="--eye-rays 1"), SPPM the binary; the images go to a
# temporary folder, the table to standard output.
#
#   benches/photons-per-iteration.sh > benches/results/time-to-error/photons-per-iteration.txt
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
B=${SPPM:-$ROOT/target/release/sppm}
O=$(mktemp -d)
trap 'rm -rf "$O"' EXIT
for seed in ${SEEDS:-1000}; do
  for k in ${KS:-1 4 16 64}; do
    p=$((65536 * k)); it=$((256 / k))
    start=$(date +%s.%N)
    "$B" render "$ROOT/scenes/cornell-box/scene.gltf" --out "$O/p$k.exr" --quiet --width 256 --height 256 \
      --photons-per-iteration "$p" --iterations "$it" --seed "$seed" --snapshot-every 0 ${FLAGS:-} >/dev/null
    echo "k=$k seed=$seed time $(echo "$(date +%s.%N) - $start" | bc) s"
    "$B" compare "$O/p$k.exr" "$ROOT/scenes/cornell-box/reference.exr" | sed "s/^/k=$k seed=$seed /"
  done
done
