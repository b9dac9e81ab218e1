#!/usr/bin/env bash
# Builds the fuzz targets (fuzz/, cargo fuzz + libFuzzer, AddressSanitizer, debug assertions
# and overflow checks) and runs each for SECONDS (default 60) from its committed corpus, JOBS
# targets at a time (SM_FUZZ_JOBS, default 2: one per core). Fails on any crash, panic,
# sanitizer report, leak, timeout or out-of-memory. Stable toolchain: cargo fuzz passes -Z
# flags, so RUSTC_BOOTSTRAP=1 lets stable rustc accept them.
#
#   bash .ci/fuzz.sh [SECONDS] [TARGET...]      # SECONDS 0 skips (SM_FUZZ_SECONDS in test-all)
#   SM_FUZZ_SANITIZER=none bash .ci/fuzz.sh 600 parse_ply   # no ASan: more executions
#
# A cold build (fresh clone: faer and the rest under ASan) takes a few minutes; warm, the
# build is a few seconds and the runs SECONDS × ceil(targets / JOBS).
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-60}"
shift || true
if [ "$secs" = 0 ]; then
  echo "fuzz: skipped (0 seconds per target)"
  exit 0
fi
export PATH="$PWD/target/tools/bin:$PATH"
export RUSTC_BOOTSTRAP=1
# One worker thread per target: results do not depend on it, and JOBS targets share the cores.
export RAYON_NUM_THREADS="${RAYON_NUM_THREADS:-1}"
jobs="${SM_FUZZ_JOBS:-2}"
san="${SM_FUZZ_SANITIZER:-address}"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  # Slowest first, so the fast ones fill in beside it.
  targets=(detect_perturbed ffi_embed ffi_detect parse_ply parse_stl parse_obj parse_off parse_gltf confine_uri)
fi
cd fuzz
# One build directory per sanitizer: switching does not rebuild the other. Kept outside the
# clone, once per machine (SM_FUZZ_TARGET_DIR; beside the tools of .ci/setup), so that a fresh
# clone builds only the project's own crates again, not faer and the rest under ASan (about
# 250 s cold on 2 cores).
cache="${SM_TOOLS_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/spectralmark/tools}"
tdir="${SM_FUZZ_TARGET_DIR:-$cache/../fuzz-target}/san-$san"
mkdir -p "$tdir"
tdir="$(cd "$tdir" && pwd)"
start=$(date +%s)
cargo fuzz build -s "$san" -a --target-dir "$tdir"
echo "fuzz: built ($san) in $(($(date +%s) - start)) s"

run() { # TARGET: runs it, writes its log, returns libFuzzer's status
  local t="$1" work="target/work-corpus/$1"
  mkdir -p "corpus/$t" "$work"
  # Work in a copy: the run adds inputs, the repository keeps only its seeds.
  cargo fuzz run -s "$san" -a --target-dir "$tdir" "$t" "$work" "corpus/$t" -- \
    -max_total_time="$secs" -rss_limit_mb=3072 -timeout=20 -print_final_stats=1 >"target/fuzz-$t.log" 2>&1
}
report() { # TARGET STATUS
  local t="$1" rc="$2" log="target/fuzz-$1.log"
  echo "== fuzz $t (${secs}s, $san): exit $rc"
  grep -E '(INITED|DONE) |stat::number_of_executed_units|stat::peak_rss_mb|==[0-9]+==|SUMMARY|panicked' "$log" || true
  if [ "$rc" -ne 0 ]; then
    tail -n 40 "$log"
    echo "fuzz: $t failed (exit $rc; the input is in fuzz/artifacts/$t, the log in fuzz/$log)"
  fi
}

declare -A pid_of=()
failed=()
for t in "${targets[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do sleep 1; done
  run "$t" &
  pid_of[$t]=$!
  echo "fuzz: $t started"
done
for t in "${targets[@]}"; do
  rc=0
  wait "${pid_of[$t]}" || rc=$?
  report "$t" "$rc"
  [ "$rc" -eq 0 ] || failed+=("$t")
done
echo "fuzz: ${#targets[@]} targets, $jobs at a time, $(($(date +%s) - start)) s in all"
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: FAILED: ${failed[*]}"
  exit 1
fi
