#!/bin/bash
# One one-thread worker, 512², 120 s a render: the default photons an
# iteration (262,144) against 4x (1,048,576: S = 4, 4 eye rays, 1 point),
# interleaved A, B per seed; E from the first A run.
cd /work/main; B=target/release/sppm
run() { # scene ref extra seed flags out
  $B bench time-to-error scenes/$1/scene.gltf --reference scenes/$1/reference.exr --scale 2 --workers 1 \
    --threads 1 --rounds 1 --seed $3 $2 ${5:+--flags "$5"} --out /tmp/big/$4 > /tmp/big/$4.txt 2>&1
}
for scene in cornell-box caustic; do
  ex=""; [ $scene = caustic ] && ex="--exclude-above 20"
  run $scene "$ex" 1000 $scene-A-0 ""
  E=$(grep "target error" /tmp/big/$scene-A-0.txt | awk '{print $3}')
  run $scene "$ex --error $E" 1000 $scene-B-0 "--photons-per-iteration 1048576"
  run $scene "$ex --error $E" 1001 $scene-A-1 ""
  run $scene "$ex --error $E" 1001 $scene-B-1 "--photons-per-iteration 1048576"
done
echo done > /tmp/big/done
