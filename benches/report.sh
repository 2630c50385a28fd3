#!/bin/bash
# The headline figures of BENCHMARKS.md, in one sitting, with one build:
#   cargo build --release && bash benches/report.sh [OUT_DIR]
# OUT_DIR (default benches/results/report) gets one file or folder per
# figure; BENCHMARKS.md quotes them. About 25 minutes on 2 cores: run it on
# an otherwise idle machine, and read each figure with the host's 13-20%
# drift between rounds in mind (every ratio below is of runs made
# back to back).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-benches/results/report}
B=target/release
mkdir -p "$OUT"
{ date -u; lscpu | grep -m1 "Model name"; nproc; git rev-parse --short HEAD; } > "$OUT/machine.txt"

# 1. The photon pass against the bare ray rate, one thread, cornell-box.
cargo bench -p sppm-benches --bench photons > "$OUT/photons.txt" 2>&1

# 2. Equal time against each shipped scene's reference, SPPM and our path
#    tracer, at the reference's size (emitters seen directly left out
#    where the scene's README says so).
for s in cornell-box:60: caustic:120:20 sharp-caustic:120:20 blender-room:60:; do
  IFS=: read -r scene t above <<< "$s"
  $B/sppm bench accuracy scenes/$scene/scene.gltf --reference scenes/$scene/reference.exr \
    --time-limit "$t" --integrators sppm,pt ${above:+--exclude-above $above} \
    --out "$OUT/accuracy-$scene" > "$OUT/accuracy-$scene.txt" 2>&1
done

# 3. One machine: the default render on both cores against the same render
#    pinned to one, 512 x 512, 8 iterations; two rounds, interleaved.
for round in 1 2; do
  for pin in "" "taskset -c 0"; do
    echo "== round $round ${pin:-both cores}"
    $pin $B/sppm render scenes/cornell-box/scene.gltf --width 512 --height 512 \
      --iterations 8 --seed 1 --out /tmp/sppm-report.exr 2>&1 | grep "M photons/s"
  done
done > "$OUT/one-machine.txt"

# 4. Two one-thread workers against one, 512 x 512, the default photons
#    (the pixel count) and 1,048,576 an iteration.
for p in 262144 1048576; do
  $B/sppm bench scaling scenes/cornell-box/scene.gltf --workers 1,2 --threads 1 \
    --width 512 --height 512 --iterations 8 --photons-per-iteration $p \
    --out "$OUT/scaling-$p" > "$OUT/scaling-$p.txt" 2>&1
done

# 5. Memory per region: peak RSS of a worker and of the coordinator, each
#    in a process of its own, SPPM at 512 x 512 (262,144 regions) and PPM
#    at 512 x 512 with 4 strata (1,048,576 regions), 4 iterations.
mem() {
  local name=$1; shift
  /usr/bin/time -f "worker max RSS %M KB" $B/sppm-worker --listen 127.0.0.1:7391 2> "$OUT/mem-$name-worker.txt" &
  local w=$!
  sleep 1
  /usr/bin/time -f "coordinator max RSS %M KB" $B/sppm render scenes/cornell-box/scene.gltf \
    --connect 127.0.0.1:7391 --width 512 --height 512 --iterations 4 --seed 1 \
    --out /tmp/sppm-report-mem.exr "$@" > /dev/null 2> "$OUT/mem-$name-coordinator.txt"
  # The worker, not time(1), which ignores SIGINT while it waits.
  pkill -INT -P $w; wait $w || true
}
mem sppm
mem ppm --integrator ppm --ppm-samples 4
grep -h "max RSS" "$OUT"/mem-*.txt
