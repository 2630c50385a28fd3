#!/usr/bin/env bash
# Runs every fuzz target for SECONDS (default 30) from the seeds that
# fuzz/make_seeds.py writes, and fails on the first crash, leak of memory
# past 4 GiB, or input slower than 10 s (libFuzzer leaves it in
# fuzz/artifacts/TARGET/). CI runs it short; the long run is
# `fuzz/run.sh 3600` (fuzz/README.md records what it did).
#
# cargo fuzz needs nightly's -Z flags: RUSTC_BOOTSTRAP=1 lets the stable
# toolchain take them. No sanitizer: the code has no unsafe of its own,
# and what is looked for is panics, aborts, huge allocations and hangs.
set -euo pipefail
cd "$(dirname "$0")"
SECONDS_EACH="${1:-30}"
if ! cargo fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked --version 0.13.2
fi
python3 make_seeds.py
export RUSTC_BOOTSTRAP=1
cargo fuzz build -s none -O
for target in $(cargo fuzz list); do
  mkdir -p "corpus/$target"
  echo "fuzz: $target for ${SECONDS_EACH} s"
  cargo fuzz run -s none -O "$target" "corpus/$target" -- \
    -max_total_time="$SECONDS_EACH" -rss_limit_mb=4096 -malloc_limit_mb=4096 \
    -timeout=10 -print_final_stats=1 2>&1 |
    grep -E "^(stat::number_of_executed_units|stat::new_units_added|Done)|panicked|ERROR|SUMMARY" || true
  # cargo fuzz run exits non-zero on a finding; the pipe above hides it.
  if compgen -G "artifacts/$target/*" >/dev/null; then
    echo "fuzz: $target found an input that fails: $(ls artifacts/"$target")" >&2
    exit 1
  fi
done
