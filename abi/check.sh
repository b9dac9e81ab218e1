#!/usr/bin/env bash
# Fails if the C library's ABI changed incompatibly since the committed baseline
# abi/libspectralmark.abi (abidw's description of the exported functions and every type they
# reach, from the debug info of a build of it: abi/describe.sh).
#
#   bash abi/check.sh            # from anywhere; CARGO_TARGET_DIR is honoured
#
# Allowed: new functions, and fields appended to SmParams (abi/suppressions.abignore).
# Anything else abidiff reports (a removed or changed function, a field inserted, removed,
# retyped or reordered, a changed enum or struct of any other kind) fails with abidiff's
# report. An intended change: bash abi/update-baseline.sh, and if it is incompatible, bump
# abi/SOVERSION in the same commit (abi/README.md).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
command -v abidiff >/dev/null || { echo "abi/check.sh: abidiff missing (Debian abigail-tools)" >&2; exit 1; }

# CARGO_TARGET_DIR, if set, is honoured there.
build_abi="$(bash "$root/abi/describe.sh")"
baseline="$root/abi/libspectralmark.abi"

# abidiff's exit status is a bit field: 1 error, 2 usage, 4 ABI change, 8 incompatible change.
status=0
report="$(abidiff --no-added-syms --suppressions "$root/abi/suppressions.abignore" "$baseline" "$build_abi")" || status=$?
if [ "$status" -ne 0 ]; then
  printf '%s\n' "$report"
  if (( status & 3 )); then
    echo "abi/check.sh: abidiff failed to compare (status $status)" >&2
  else
    echo "abi/check.sh: the ABI changed incompatibly with abi/libspectralmark.abi (abidiff status $status)" >&2
    echo "  if intended: bash abi/update-baseline.sh, and bump abi/SOVERSION for an incompatible change" >&2
  fi
  exit 1
fi
printf '%s\n' "$report" | sed -n '1,3p'
# The suppression above lets any change of SmParams through (libabigail matches the struct by
# its name: two fields swapped pass it), so its layout is checked on its own: the baseline's
# fields, at their offsets and with their types, then only appended ones.
python3 "$root/abi/layout_prefix.py" --self-test "$baseline" SmParams >/dev/null
if ! python3 "$root/abi/layout_prefix.py" "$baseline" "$build_abi" SmParams; then
  echo "abi/check.sh: SmParams changed other than by appended fields (an incompatible change)" >&2
  exit 1
fi
echo "ABI compatible with abi/libspectralmark.abi ($(grep -c '<elf-symbol ' "$baseline") exported functions)"
