#!/usr/bin/env bash
# Regenerates abi/libspectralmark.abi, the ABI baseline abi/check.sh compares builds with,
# from abi/debug-build.sh's copy of the release library (abidw reads its debug info). Run it after an
# intended ABI change (for instance once SmParams lost or gained fields before a release),
# review `git diff abi/`, and commit the baseline with the change.
#
#   bash abi/update-baseline.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# CARGO_TARGET_DIR, if set, is honoured there.
lib="$(bash "$root/abi/debug-build.sh")"
# No line numbers, no build directories, and translation units named relative to the cargo
# registry (abidw needs their names unique, not meaningful): the baseline does not depend on
# the machine or the user that made it.
abidw --no-corpus-path --no-comp-dir-path --no-show-locs --type-id-style hash \
  "$lib" \
  | sed -E "s#(<abi-instr [^>]* path=')[^']*/registry/src/[^/']*/#\1#" > "$root/abi/libspectralmark.abi"
echo "abi/libspectralmark.abi: $(grep -c '<elf-symbol ' "$root/abi/libspectralmark.abi") exported functions"
