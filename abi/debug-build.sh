#!/usr/bin/env bash
# Builds the C library with full debug info for abidw (abi/check.sh, abi/update-baseline.sh)
# and prints the path of that copy, target/abi-debug/libspectralmark.so.
#
# `cargo rustc` gives only this crate the debug info: the exported functions and every type
# they reach are this crate's, and the dependencies are the release build's, already built
# (a profile of its own, release-debug, builds them all again: 2-3 minutes of faer on two
# cores). It writes into target/release, so the release library is built again after it,
# which reuses everything but this crate.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
case "$target_dir" in /*) ;; *) target_dir="$root/$target_dir" ;; esac
export CARGO_TARGET_DIR="$target_dir"
out="$target_dir/abi-debug"
mkdir -p "$out"
cd "$root"
release="$target_dir/release/libspectralmark.so"
cargo build --quiet --release --lib --no-default-features # up to date first (usually a no-op)
before="$(sha256sum <"$release")"
cargo rustc --quiet --release --lib --no-default-features --crate-type cdylib -- \
  -C debuginfo=2 -C strip=none
cp "$release" "$out/libspectralmark.so"
cargo build --quiet --release --lib --no-default-features
# Callers install and test target/release's library after this: it must be the one it was.
after="$(sha256sum <"$release")"
if [ "$after" != "$before" ]; then
  echo "abi/debug-build.sh: $release changed (the release build was not put back)" >&2
  exit 1
fi
echo "$out/libspectralmark.so"
