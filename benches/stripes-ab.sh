#!/bin/sh
# Interleaved A/B of the coordinator load test (replay workers, C = 2):
# OLD is a build of 30aea3f (whole partials up one tree, the radii from the
# coordinator to every worker), NEW this tree's (partials in 16 stripes,
# each up its own tree; the radii down the tree). Usage:
#   OLD=/path/to/old/release NEW=target/release sh benches/stripes-ab.sh OUTDIR
set -e
out=${1:-benches/results/stripes-ab}
mkdir -p "$out"
for round in 1 2; do
  for side in old new; do
    if [ $side = old ]; then bin=$OLD; else bin=$NEW; fi
    "$bin/sppm" bench scaling scenes/cornell-box/scene.gltf --replay --workers 1,4,16,64,256 \
      --width 512 --height 512 --iterations 3 --coordinator-fan-in 2 \
      --out "$out/$side-$round" > "$out/$side-$round.txt" 2>&1
    echo "== $side, round $round"; tail -7 "$out/$side-$round.txt" | head -6
  done
done
