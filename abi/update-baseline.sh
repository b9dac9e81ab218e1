#!/usr/bin/env bash
# Regenerates abi/libspectralmark.abi, the ABI baseline abi/check.sh compares builds with,
# with abi/describe.sh (abidw's description of a build with debug info). Run it after an
# intended ABI change (for instance once SmParams lost or gained fields before a release),
# review `git diff abi/`, and commit the baseline with the change.
#
#   bash abi/update-baseline.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# CARGO_TARGET_DIR, if set, is honoured there.
cp "$(bash "$root/abi/describe.sh")" "$root/abi/libspectralmark.abi"
echo "abi/libspectralmark.abi: $(grep -c '<elf-symbol ' "$root/abi/libspectralmark.abi") exported functions"
