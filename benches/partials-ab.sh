#!/bin/bash
# Interleaved A/B of two builds on cornell-box at 512 x 512 (benches/HISTORY.md, "Exact partials"):
# old = a build of OLD_REV (default 7b9d43d, f32 per-batch deltas) in OLD_TARGET
# (default /tmp/old-target), new = this tree; ROUNDS rounds (default 2).
#   git worktree add /tmp/old 7b9d43d && (cd /tmp/old && CARGO_TARGET_DIR=/tmp/old-target cargo build --release)
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OLD_TARGET=${OLD_TARGET:-/tmp/old-target}
echo "old: ${OLD_REV:-7b9d43d} in $OLD_TARGET; new: $(git -C "$ROOT" rev-parse --short HEAD)"
S=$ROOT/scenes/cornell-box/scene.gltf
bin() { if [ $1 = old ]; then echo $OLD_TARGET/release/sppm; else echo $ROOT/target/release/sppm; fi; }
for round in $(seq 1 ${ROUNDS:-2}); do
  for v in old new; do
    B=$(bin $v)
    for pin in "" "taskset -c 0"; do
      echo "== round $round $v default render 512 ${pin:-all cores}"
      $pin $B render $S --width 512 --height 512 --iterations 8 --seed 1 --out /tmp/partials-ab.exr 2>&1 | grep "M photons/s"
    done
  done
  for v in old new; do
    B=$(bin $v)
    echo "== round $round $v scaling 512 default photons"
    $B bench scaling $S --workers 1,2 --threads 1 --width 512 --height 512 --iterations 6 2>&1 | sed -n "/workers   s\/iter/,/model/p"
    echo "== round $round $v scaling 512 1M photons"
    $B bench scaling $S --workers 1,2 --threads 1 --width 512 --height 512 --iterations 3 --photons-per-iteration 1048576 2>&1 | sed -n "/workers   s\/iter/,/model/p"
  done
done
