#!/usr/bin/env bash
# Describes the C library's ABI: builds it with full debug info and prints the path of
# abidw's description of it, target/abi-debug/libspectralmark.abi, the form of the baseline
# abi/libspectralmark.abi (abi/check.sh compares the two, abi/update-baseline.sh copies it).
#
# `cargo rustc` gives only this crate the debug info: the exported functions and every type
# they reach are this crate's, and the dependencies stay the release build's
# (abi/variant-build.sh). CARGO_TARGET_DIR is honoured.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
case "$target_dir" in /*) ;; *) target_dir="$root/$target_dir" ;; esac
lib="$target_dir/abi-debug/libspectralmark.so"
CARGO_TARGET_DIR="$target_dir" bash "$root/abi/variant-build.sh" "$lib" \
  rustc --crate-type cdylib -- -C debuginfo=2 -C strip=none
# No line numbers, no build directories, and translation units named relative to the cargo
# registry (abidw needs their names unique, not meaningful): the description does not depend
# on the machine or the user that made it.
abidw --no-corpus-path --no-comp-dir-path --no-show-locs --type-id-style hash "$lib" \
  | sed -E "s#(<abi-instr [^>]* path=')[^']*/registry/src/[^/']*/#\1#" >"${lib%.so}.abi"
echo "${lib%.so}.abi"
