#!/usr/bin/env bash
# The library's Rust tests under AddressSanitizer (with LeakSanitizer), debug assertions,
# overflow checks and the standard library's UB precondition checks (ub_checks: null and
# misaligned raw pointers, slice::from_raw_parts sizes, ... in every inlined std call). Stable
# toolchain: RUSTC_BOOTSTRAP=1 lets it accept -Z flags.
#
#   bash .ci/sanitize.sh          # CI: lib unit tests, hardening, watermark, cho. Only the
#                                 # spectralmark crate is instrumented (-Zprofile-rustflags), so
#                                 # the dependencies of the ordinary release build in target/
#                                 # are reused: a few minutes even right after a fresh clone
#   bash .ci/sanitize.sh full     # every lib, integration and CLI test with every crate (faer,
#                                 # rayon, ...) instrumented, in target/asan (--target keeps build
#                                 # scripts and proc-macros plain); ~11 min build, see README
#
# Not possible on stable without rust-src (-Zbuild-std): MemorySanitizer and ThreadSanitizer
# (they need an instrumented std). There is no UBSan for Rust code: ub_checks and overflow
# checks stand in for it. The C++ tests run under ASan and UBSan in cpp-tests/run.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
export RUSTC_BOOTSTRAP=1
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:detect_stack_use_after_return=1}"
flags=(-Zsanitizer=address -Cdebug-assertions=on -Coverflow-checks=on -Zub-checks=yes)
start=$(date +%s)
case "${1:-ci}" in
  full)
    export RUSTFLAGS="${flags[*]}"
    export CARGO_TARGET_DIR="${SM_ASAN_TARGET_DIR:-$PWD/target/asan}"
    run=(cargo test --release --target x86_64-unknown-linux-gnu --lib --bins --tests)
    ;;
  ci)
    list=$(printf '"%s",' "${flags[@]}")
    cfg="package.spectralmark.rustflags=[${list%,}]"
    # cargo test --release builds the crate's bins too (integration tests may run them), over
    # target/release/spectralmark: an ordinary build puts the plain one back (a relink).
    trap 'cargo build --release --bins --quiet' EXIT
    run=(cargo -Zprofile-rustflags test --release --config "profile.release.$cfg"
      --config "profile.bench.$cfg" --lib --test hardening --test watermark --test cho)
    ;;
  *) echo "usage: $0 [ci|full]" >&2; exit 2 ;;
esac
"${run[@]}" --no-run
echo "sanitize: built in $(($(date +%s) - start)) s"
"${run[@]}"
echo "sanitize: ASan + debug assertions + ub_checks, $(($(date +%s) - start)) s in all"
