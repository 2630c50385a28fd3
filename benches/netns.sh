#!/bin/bash
# Workers on hosts of their own: one network namespace per worker on this
# machine, each joined to the coordinator's (the root namespace) by a veth
# pair whose both ends are shaped by tc's token bucket (tbf) to RATE, then
# `sppm bench scaling --connect` over those links (benches/HISTORY.md, "Across
# network namespaces"). Needs root, ip and tc (iproute2). netem is not in
# this machine kind's kernel ("Specified qdisc kind is unknown"), so the
# links have a bandwidth but no added latency.
#
#   benches/netns.sh [RATES...]      e.g. benches/netns.sh 1gbit 10gbit none
#
# BENCH=time-to-error runs `sppm bench time-to-error` over the same links
# instead (cornell-box at 512 x 512 against its 256 x 256 reference,
# TIME_LIMIT seconds a render, default 120, ROUNDS rounds, default 1; OUT a
# folder for its files).
#
# WORKERS (default 2) namespaces; COUNTS the worker counts to run (default
# 1..WORKERS); EXTRA more flags for `sppm bench scaling` (say
# "--take-stripes 1"). Each namespace routes through the root one (IP
# forwarding on for the run), so that relays of the aggregation tree reach
# their children: a relay's traffic crosses two shaped links.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=$ROOT/target/release
S=$ROOT/scenes/cornell-box/scene.gltf
WORKERS=${WORKERS:-2}
RATES=${*:-1gbit 10gbit none}
TOKEN=$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')
PIDS=()

cleanup() {
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
  for i in $(seq 1 "$WORKERS"); do
    ip netns del "sppm-w$i" 2>/dev/null || true
    ip link del "sppm-v$i" 2>/dev/null || true
  done
}
FORWARD=$(cat /proc/sys/net/ipv4/ip_forward)
trap 'cleanup; echo "$FORWARD" > /proc/sys/net/ipv4/ip_forward' EXIT
echo 1 > /proc/sys/net/ipv4/ip_forward

shape() { # dev rate [netns]
  local ns=()
  [ -n "${3:-}" ] && ns=(ip netns exec "$3")
  "${ns[@]}" tc qdisc del dev "$1" root 2>/dev/null || true
  [ "$2" = none ] || "${ns[@]}" tc qdisc add dev "$1" root tbf rate "$2" burst 1mb latency 50ms
}

for i in $(seq 1 "$WORKERS"); do
  ip netns add "sppm-w$i"
  ip link add "sppm-v$i" type veth peer name eth0 netns "sppm-w$i"
  ip addr add "10.78.$i.1/24" dev "sppm-v$i"
  ip link set "sppm-v$i" up
  ip netns exec "sppm-w$i" ip addr add "10.78.$i.2/24" dev eth0
  ip netns exec "sppm-w$i" ip link set eth0 up
  ip netns exec "sppm-w$i" ip link set lo up
  ip netns exec "sppm-w$i" ip route add default via "10.78.$i.1"
done

ADDRS=()
for i in $(seq 1 "$WORKERS"); do
  out=$(mktemp)
  SPPM_TOKEN=$TOKEN ip netns exec "sppm-w$i" "$BIN/sppm-worker" --listen "10.78.$i.2:0" --threads 1 >"$out" 2>/dev/null &
  PIDS+=($!)
  for _ in $(seq 1 100); do [ -s "$out" ] && break; sleep 0.1; done
  ADDRS+=("$(head -1 "$out")")
  rm -f "$out"
done
CONNECT=$(IFS=,; echo "${ADDRS[*]}")
echo "workers: $CONNECT (one namespace and veth pair each, 1 thread each)"

COUNTS=${COUNTS:-$(seq -s, 1 "$WORKERS")}
for rate in $RATES; do
  for i in $(seq 1 "$WORKERS"); do
    shape "sppm-v$i" "$rate"
    shape eth0 "$rate" "sppm-w$i"
  done
  echo "== link rate $rate"
  if [ "${BENCH:-scaling}" = time-to-error ]; then
    SPPM_TOKEN=$TOKEN "$BIN/sppm" bench time-to-error "$S" --connect "$CONNECT" --workers "$COUNTS" \
      --reference "$(dirname "$S")/reference.exr" --scale 2 --time-limit "${TIME_LIMIT:-120}" \
      --rounds "${ROUNDS:-1}" ${OUT:+--out "$OUT-$rate"} ${EXTRA:-}
  else
    SPPM_TOKEN=$TOKEN "$BIN/sppm" bench scaling "$S" --connect "$CONNECT" --workers "$COUNTS" \
      --width 512 --height 512 --iterations "${ITERATIONS:-4}" ${EXTRA:-} |
      sed -n '/workers/,/model/p'
  fi
done
