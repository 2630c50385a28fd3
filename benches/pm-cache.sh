#!/usr/bin/env bash
# Final gathering with and without the irradiance cache on cornell-box at
# 256 x 256, 1 sample per pixel, local workers (one per core): wall time of
# the gathering (the tiles, plus the cache's levels) and the error against
# the Mitsuba reference, for a few values of Ward's a. The photon maps are
# the same in every run (same seed), so only the gathering differs.
#
#   cargo build --release && benches/pm-cache.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/bench-pm}
mkdir -p "$out"
sppm=target/release/sppm
scene=scenes/cornell-box/scene.gltf
ref=scenes/cornell-box/reference.exr
echo "| gathering | records | cache s | tiles s | total s | speed-up | block-8 RMSE | relative RMSE | vs plain gather (block-8 RMSE) |"
echo "|---|---|---|---|---|---|---|---|---|"
run() {
  local name=$1; shift
  local log
  log=$("$sppm" render "$scene" --integrator pm --width 256 --height 256 --spp 1 --quiet --out "$out/$name.exr" "$@")
  local tiles cache records
  tiles=$(grep -o 'tiles [0-9.]* s' <<<"$log" | grep -o '[0-9.]*')
  cache=$(grep -o 'cache [0-9]* records in [0-9.]* s' <<<"$log" | awk '{print $5}')
  records=$(grep -o 'cache [0-9]* records' <<<"$log" | awk '{print $2}')
  echo "$name ${records:-0} ${cache:-0} $tiles"
}
plain=$(run plain)
read -r _ _ _ plain_tiles <<<"$plain"
for spec in "plain" "a0.1 --irradiance-cache 0.1" "a0.2 --irradiance-cache 0.2" "a0.4 --irradiance-cache 0.4"; do
  set -- $spec
  name=$1; shift
  if [ "$name" = plain ]; then line=$plain; else line=$(run "$name" "$@"); fi
  read -r _ records cache tiles <<<"$line"
  total=$(awk -v a="$cache" -v b="$tiles" 'BEGIN { printf "%.2f", a + b }')
  speedup=$(awk -v p="$plain_tiles" -v t="$total" 'BEGIN { printf "%.1f", p / t }')
  cmp=$("$sppm" compare "$out/$name.exr" "$ref")
  block=$(awk '{print $6}' <<<"$cmp")
  rel=$(awk '{print $4}' <<<"$cmp")
  vs=$("$sppm" compare "$out/$name.exr" "$out/plain.exr" | awk '{print $6}')
  echo "| $name | $records | $cache | $tiles | $total | ${speedup}x | $block | $rel | $vs |"
done
