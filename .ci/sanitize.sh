#!/usr/bin/env bash
# The library's Rust tests under AddressSanitizer (with LeakSanitizer), debug assertions,
# overflow checks and the standard library's UB precondition checks (ub_checks: null and
# misaligned raw pointers, slice::from_raw_parts sizes, ... in every inlined std call). Stable
# toolchain: RUSTC_BOOTSTRAP=1 lets rustc accept -Z flags.
#
#   bash .ci/sanitize.sh          # CI: lib unit tests, hardening, cho. Only this
#                                 # crate and those tests are instrumented, so the dependencies
#                                 # of the ordinary release build in target/ are reused
#   bash .ci/sanitize.sh full     # every lib, integration and CLI test with every crate (faer,
#                                 # rayon, ...) instrumented, in target/asan (--target keeps build
#                                 # scripts and proc-macros plain); a cold build is ~11 min
#
# CI mode: this script is its own RUSTC_WRAPPER and adds the -Z flags (and RUSTC_BOOTSTRAP) only
# to rustc runs of the crates in SM_ASAN_CRATES. Cargo itself and build scripts never see
# RUSTC_BOOTSTRAP (proc-macro2 and others rebuild when it changes); the per-package profile
# (debug assertions for spectralmark) gives the instrumented artifacts their own file names.
#
# Not possible on stable without rust-src (-Zbuild-std): MemorySanitizer and ThreadSanitizer
# (they need an instrumented std). There is no UBSan for Rust code: ub_checks and overflow
# checks stand in for it. The C++ tests run under ASan and UBSan in cpp-tests/run.sh.
set -euo pipefail
zflags=(-Zsanitizer=address -Zub-checks=yes)
if [ -n "${SM_ASAN_CRATES:-}" ]; then # as RUSTC_WRAPPER: RUSTC ARGS...
  rustc="$1"
  shift
  name="" prev=""
  for a in "$@"; do
    [ "$prev" = --crate-name ] && name="$a"
    prev="$a"
  done
  case " $SM_ASAN_CRATES " in
    *" $name "*) RUSTC_BOOTSTRAP=1 exec "$rustc" "$@" "${zflags[@]}" -Cdebug-assertions=on -Coverflow-checks=on ;;
  esac
  exec "$rustc" "$@"
fi
cd "$(dirname "$0")/.."
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:detect_stack_use_after_return=1}"
start=$(date +%s)
case "${1:-ci}" in
  full)
    export RUSTC_BOOTSTRAP=1
    export RUSTFLAGS="${zflags[*]} -Cdebug-assertions=on -Coverflow-checks=on"
    export CARGO_TARGET_DIR="${SM_ASAN_TARGET_DIR:-$PWD/target/asan}"
    run=(cargo test --release --target x86_64-unknown-linux-gnu --lib --bins --tests)
    ;;
  ci)
    unset RUSTC_BOOTSTRAP
    tests=(hardening cho) # watermark: 3+ min under ASan, in "full"
    export SM_ASAN_CRATES="spectralmark ${tests[*]}"
    export RUSTC_WRAPPER="$PWD/.ci/sanitize.sh"
    # cargo test --release builds the crate's bins too (integration tests may run them), over
    # target/release/spectralmark: an ordinary build puts the plain one back (a relink).
    trap 'env -u RUSTC_WRAPPER -u SM_ASAN_CRATES cargo build --release --bins --quiet' EXIT
    cfg=package.spectralmark.debug-assertions=true
    run=(cargo test --release --config "profile.release.$cfg" --config "profile.bench.$cfg" --lib)
    for t in "${tests[@]}"; do run+=(--test "$t"); done
    ;;
  *) echo "usage: $0 [ci|full]" >&2; exit 2 ;;
esac
"${run[@]}" --no-run
echo "sanitize: built in $(($(date +%s) - start)) s"
"${run[@]}"
echo "sanitize: ASan + debug assertions + ub_checks, $(($(date +%s) - start)) s in all"
