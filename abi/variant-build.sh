#!/usr/bin/env bash
# Builds a variant of the C library into OUT, and puts the release library back: the ABI
# check's copy with debug info (abi/describe.sh) and the grown-struct build of
# cpp-tests/run.sh.
#
#   bash abi/variant-build.sh OUT SUBCOMMAND [CARGO ARGS...]
#   e.g. bash abi/variant-build.sh /tmp/grown.so build --features abi-grown-test
#
# The variant differs in this crate only (its flags or its features), so it builds on the
# release build's dependencies, already built (a profile or target directory of its own builds
# them all again: 2-3 minutes of faer on two cores). Cargo writes it into target/release, so the
# release library is built again after it, which reuses everything; callers install and test
# that library afterwards, so it must come back byte-identical, and is checked to.
# CARGO_TARGET_DIR is honoured.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
case "$target_dir" in /*) ;; *) target_dir="$root/$target_dir" ;; esac
export CARGO_TARGET_DIR="$target_dir"
out="$1" sub="$2"
shift 2
cd "$root"
release="$target_dir/release/libspectralmark.so"
common=(--quiet --release --lib --no-default-features)
cargo build "${common[@]}" # up to date first (usually a no-op)
before="$(sha256sum <"$release")"
cargo "$sub" "${common[@]}" "$@"
mkdir -p "$(dirname "$out")"
cp "$release" "$out"
cargo build "${common[@]}"
if [ "$(sha256sum <"$release")" != "$before" ]; then
  echo "abi/variant-build.sh: $release changed (the release build was not put back)" >&2
  exit 1
fi
if cmp -s "$release" "$out"; then
  echo "abi/variant-build.sh: the variant ($sub $*) is the release library itself" >&2
  exit 1
fi
