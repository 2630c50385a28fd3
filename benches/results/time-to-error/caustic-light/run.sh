cd /work/main
S=scenes/caustic/scene.gltf
for seed in 100 101; do
 for cfg in A A2 B1 B2 B3; do
  case $cfg in
   A) f="";; A2) f="--eye-rays 4 --eye-points 1";;
   B1) f="--photons-per-iteration 1048576 --eye-rays 1";;
   B2) f="--photons-per-iteration 1048576";;
   B3) f="--photons-per-iteration 1048576 --eye-rays 4 --eye-points 4";;
  esac
  t0=$(date +%s.%N)
  target/release/sppm render $S --width 512 --height 512 --iterations 36 --seed $seed --quiet $f --out /tmp/cx/$cfg-$seed.exr > /tmp/cx/$cfg-$seed.log 2>&1
  t1=$(date +%s.%N)
  echo "$cfg $seed $(echo "$t1 - $t0" | bc) s"
 done
done
