#!/usr/bin/env bash
# The Python package (python/): builds the C library if missing, installs the package and its
# test dependencies into a venv inside the repository, runs pytest and the Python examples.
# Idempotent (the venv is reused, the package reinstalled). Exits non-zero on any failure,
# including pytest finding no tests. CARGO_TARGET_DIR is honoured (venv: $target/py-venv).
#
#   bash .ci/python-tests.sh [extra pytest arguments]
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
case "$target_dir" in /*) ;; *) target_dir="$root/$target_dir" ;; esac
export CARGO_TARGET_DIR="$target_dir"
lib="$target_dir/release/libspectralmark.so"
venv="$target_dir/py-venv"
py="$venv/bin/python"

step() { printf '\n==> %s [%s s]\n' "$*" "$SECONDS"; }

step "C library ($lib)"
if [ ! -f "$lib" ]; then
  (cd "$root" && cargo build --release --lib --no-default-features)
fi
test -f "$lib"

step "venv $venv"
if [ ! -x "$py" ]; then
  python3 -m venv "$venv"
fi
"$py" -m pip install --quiet --upgrade pip
# pillow: trimesh needs it to load textured OBJ files (materials); dask[distributed]: the
# package inside a local Dask cluster (tests/test_dask.py, examples/python/dask_batch.py)
"$py" -m pip install --quiet numpy trimesh pillow pymeshlab pytest "dask[distributed]"
# usd-core (Pixar's USD as a wheel, pxr): spectralmark.usd and tests/test_usd.py, which fail
# rather than skip when SM_EXPECT_USD is set
"$py" -m pip install --quiet usd-core
# The package bundles the library found above (setup.py); reinstalled every run so that a
# rebuilt library is picked up.
SPECTRALMARK_LIB="$lib" "$py" -m pip install --quiet --force-reinstall --no-deps "$root/python"
"$py" - <<'PY'
import spectralmark, importlib.metadata as md
print("spectralmark", spectralmark.version(), "from", spectralmark.library_path())
print("numpy", md.version("numpy"), "trimesh", md.version("trimesh"), "pymeshlab", md.version("pymeshlab"))
PY

step "pytest python/tests (the installed package, not the source tree)"
status=0
(cd "$root/python" && SM_EXPECT_BUNDLED=1 SM_EXPECT_USD=1 "$py" -m pytest -p no:cacheprovider -q "$@" tests) || status=$?
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests: failing" >&2
  exit 1
elif [ "$status" -ne 0 ]; then
  exit "$status"
fi

step "examples/python/embed_detect.py (the README's Python example)"
"$py" "$root/examples/python/embed_detect.py"

step "examples/python/pymeshlab_attacks.py"
"$py" "$root/examples/python/pymeshlab_attacks.py"

step "examples/python/dask_batch.py (a local Dask cluster of 1, then 2 workers)"
"$py" "$root/examples/python/dask_batch.py" --files 20

step "python: all passed"
