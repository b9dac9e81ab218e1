#!/usr/bin/env bash
# Builds the fuzz targets (fuzz/, cargo fuzz + libFuzzer, AddressSanitizer, debug assertions)
# and runs each for SECONDS (default 25) from its committed corpus. Fails on any crash, panic,
# sanitizer report, leak, timeout or out-of-memory. Stable toolchain: cargo fuzz passes -Z
# flags, so RUSTC_BOOTSTRAP=1 lets stable rustc accept them.
#
#   bash .ci/fuzz.sh [SECONDS] [TARGET...]      # SECONDS 0 skips (SM_FUZZ_SECONDS in test-all)
#
# A cold build (fresh clone: faer and the rest under ASan) takes several minutes; warm, the
# build is a few seconds and the runs SECONDS each.
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-25}"
shift || true
if [ "$secs" = 0 ]; then
  echo "fuzz: skipped (0 seconds per target)"
  exit 0
fi
export PATH="$PWD/target/tools/bin:$PATH"
export RUSTC_BOOTSTRAP=1
# One worker thread: results do not depend on it, and the machine runs one target at a time.
export RAYON_NUM_THREADS="${RAYON_NUM_THREADS:-1}"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(ffi_embed ffi_detect detect_perturbed parse_obj parse_ply parse_off parse_stl)
fi
cd fuzz
start=$(date +%s)
cargo fuzz build
echo "fuzz: built in $(($(date +%s) - start)) s"
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t"
  # Work in a copy: the run adds inputs, the repository keeps only its seeds.
  work="target/work-corpus/$t"
  mkdir -p "$work"
  echo "== fuzz $t for ${secs}s"
  log="target/fuzz-$t.log"
  rc=0
  cargo fuzz run "$t" "$work" "corpus/$t" -- \
    -max_total_time="$secs" -rss_limit_mb=3072 -timeout=20 -print_final_stats=1 >"$log" 2>&1 || rc=$?
  grep -E '(INITED|DONE) |stat::number_of_executed_units|stat::peak_rss_mb|==[0-9]+==|SUMMARY|panicked' "$log" || true
  if [ "$rc" -ne 0 ]; then
    tail -n 40 "$log"
    echo "fuzz: $t failed (exit $rc; the input is in fuzz/artifacts/$t, the log in fuzz/$log)"
    exit 1
  fi
done
echo "fuzz: ${#targets[@]} targets, $(($(date +%s) - start)) s in all"
