#!/bin/bash
# Interleaved A/B of two builds on real renders, cornell-box at 512 x 512
# (benches/HISTORY.md, "Against one core, and two workers against one"): the
# default render (one worker, every core) alone and under `taskset -c 0`,
# and `bench scaling` of 1 and 2 one-thread workers at 262,144 and at
# 1,048,576 photons an iteration; NEW also with each EXTRA flag set (for
# example EXTRA="--coordinator-fan-in 2"). ROUNDS rounds (default 2). Each
# default render also prints the idle core seconds over it.
#   OLD=/path/to/old/release NEW=target/release [EXTRA=...] bash benches/real-ab.sh
S=scenes/cornell-box/scene.gltf
for round in $(seq 1 ${ROUNDS:-2}); do
  for v in old new; do
    if [ $v = old ]; then B=$OLD/sppm; else B=$NEW/sppm; fi
    for pin in "" "taskset -c 0"; do
      echo "== round $round $v default render 512 ${pin:-all cores}"
      # Idle core seconds over the render (/proc/stat idle + iowait, in
      # USER_HZ): the serial gaps, steadier than the rate on a shared host.
      read -r _ _ _ _ i0 w0 _ < /proc/stat
      $pin $B render $S --width 512 --height 512 --iterations 8 --seed 1 --out /tmp/real-ab.exr 2>&1 | grep "M photons/s"
      read -r _ _ _ _ i1 w1 _ < /proc/stat
      awk -v d=$((i1 + w1 - i0 - w0)) -v t="$(getconf CLK_TCK)" 'BEGIN { printf "idle core seconds: %.2f\n", d / t }'
    done
  done
  for v in old new ${EXTRA:+extra}; do
    if [ $v = old ]; then B=$OLD/sppm; X=; else B=$NEW/sppm; X=; fi
    if [ $v = extra ]; then X=$EXTRA; fi
    for p in 262144 1048576; do
      if [ $p = 262144 ]; then it=6; else it=3; fi
      echo "== round $round $v $X scaling 512, $p photons"
      $B bench scaling $S --workers 1,2 --threads 1 --width 512 --height 512 --iterations $it \
        --photons-per-iteration $p $X 2>&1 | grep -A3 "workers   jobs"
    done
  done
done
