#!/bin/sh
# Interleaved A/B of the coordinator load test (replay workers, 512²,
# --coordinator-fan-in $C, 1 unless set; the runs up to
# benches/results/begin-tree-ab/ were made with C = 2), two rounds: OLD
# and NEW are two builds' target/release folders.
# benches/HISTORY.md names the builds each time it was run: 30aea3f against the
# striped take (benches/results/stripes-ab/), 75c2060 against fewer calls
# a worker (benches/results/calls-ab/). Usage:
#   OLD=/path/to/old/release NEW=target/release [C=2] sh benches/load-ab.sh OUTDIR
set -e
out=${1:?usage: OLD=... NEW=... sh benches/load-ab.sh OUTDIR}
mkdir -p "$out"
for round in 1 2; do
  for side in old new; do
    if [ $side = old ]; then bin=$OLD; else bin=$NEW; fi
    "$bin/sppm" bench scaling scenes/cornell-box/scene.gltf --replay --workers 1,4,16,64,256 \
      --width 512 --height 512 --iterations 3 --coordinator-fan-in "${C:-1}" \
      --out "$out/$side-$round" > "$out/$side-$round.txt" 2>&1
    echo "== $side, round $round"; tail -7 "$out/$side-$round.txt" | head -6
  done
done
