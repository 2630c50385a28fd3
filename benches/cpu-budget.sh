#!/bin/bash
# Where two one-thread workers' iteration goes on this host: the CPU each
# process spends an iteration, against the wall time (issue 43). Two
# workers started here (`--threads 1`), `sppm bench scaling` at 512 x 512
# on 1 and then 2 of them (--connect), at 8 and at 16 iterations; an
# iteration's figures are the differences over 8, so that loading and
# iteration 0 drop out. The coordinator's CPU is /usr/bin/time's, each
# worker's from /proc/PID/stat. ROUNDS rounds (default 2), 1 and 2
# workers interleaved; PASS the camera pass (default whole: the trial of
# `auto` would differ between the two runs), SCENE (default cornell-box), OUT a file for the
# table (default stdout only).
#
#   OUT=benches/results/report/cpu-budget.txt benches/cpu-budget.sh
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
B=$ROOT/target/release
SCENE=${SCENE:-$ROOT/scenes/cornell-box/scene.gltf}
TCK=$(getconf CLK_TCK)
TMP=$(mktemp -d)
ticks() { awk '{print $14 + $15}' "/proc/$1/stat"; }
"$B/sppm-worker" --listen 127.0.0.1:47101 --threads 1 > "$TMP/w1.log" 2>&1 & W1=$!
"$B/sppm-worker" --listen 127.0.0.1:47102 --threads 1 > "$TMP/w2.log" 2>&1 & W2=$!
trap 'kill $W1 $W2 2>/dev/null || true; rm -rf "$TMP"' EXIT
sleep 1
# One run: wall, coordinator CPU, worker 1 CPU, worker 2 CPU (seconds).
run() {
  local n=$1 it=$2 a1 a2 b1 b2 e u s
  a1=$(ticks $W1); a2=$(ticks $W2)
  /usr/bin/time -f "%e %U %S" -o "$TMP/t" "$B/sppm" bench scaling "$SCENE" --workers "$n" \
    --connect 127.0.0.1:47101,127.0.0.1:47102 --width 512 --height 512 --iterations "$it" --camera-pass "${PASS:-whole}" > /dev/null 2>&1
  b1=$(ticks $W1); b2=$(ticks $W2)
  read -r e u s < "$TMP/t"
  echo "$e $(echo "$u + $s" | bc) $(echo "($b1 - $a1) / $TCK" | bc -l) $(echo "($b2 - $a2) / $TCK" | bc -l)"
}
{
  echo "round workers | ms an iteration: wall, coordinator CPU, worker 1 CPU, worker 2 CPU, all CPU | cores busy"
  for r in $(seq 1 "${ROUNDS:-2}"); do
    for n in 1 2; do
      read -r e8 c8 x8 y8 <<< "$(run "$n" 8)"
      read -r e16 c16 x16 y16 <<< "$(run "$n" 16)"
      awk -v r="$r" -v n="$n" -v e="$e16-$e8" \
        -v w=$(echo "($e16 - $e8) * 125" | bc -l) -v c=$(echo "($c16 - $c8) * 125" | bc -l) \
        -v x=$(echo "($x16 - $x8) * 125" | bc -l) -v y=$(echo "($y16 - $y8) * 125" | bc -l) \
        'BEGIN { printf "%d %d | %.0f %.0f %.0f %.0f %.0f | %.2f\n", r, n, w, c, x, y, c + x + y, (c + x + y) / w }'
    done
  done
} | tee ${OUT:+"$OUT"}
