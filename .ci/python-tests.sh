#!/usr/bin/env bash
# The Python package (python/): builds it the way a user does (pip compiles the C library
# through setuptools-rust: no cargo step first), into fresh venvs, and runs the README's Python
# example in each; then installs the same wheel into the test venv (cached, with the test
# dependencies), runs pytest, the Python examples and the snippets of README.md and docs/
# (.ci/check-snippets.py). Exits non-zero on any failure, including pytest finding no tests.
# CARGO_TARGET_DIR is honoured (venvs: $target/py-*): the package's cargo build is the C
# library's own (`cargo build --release --lib --no-default-features`), so a library already
# built by cpp-tests/run.sh is reused, not compiled again.
#
#   bash .ci/python-tests.sh [extra pytest arguments]
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
case "$target_dir" in /*) ;; *) target_dir="$root/$target_dir" ;; esac
export CARGO_TARGET_DIR="$target_dir"
venv="$target_dir/py-venv"
py="$venv/bin/python"
unset SPECTRALMARK_LIB  # the packages must carry their own library

step() { printf '\n==> %s [%s s]\n' "$*" "$SECONDS"; }
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
# The README's Python example, run by the snippet checker with the given interpreter from a
# scratch directory (nothing of the repository on sys.path), after checking that the package
# loads the library inside itself.
readme_example() {
  (cd "$scratch" && "$1" - "$2" <<'PY'
import sys, spectralmark
lib = spectralmark.library_path()
print("spectralmark", spectralmark.version(), "from", lib)
assert lib.startswith(sys.argv[1]), f"{lib} is not the package's own copy (under {sys.argv[1]})"
PY
  )
  "$1" "$root/.ci/check-snippets.py" --python "$1" --kinds python "$root/README.md"
}

step "test venv $venv (cached: numpy, trimesh, pymeshlab, dask, pytest)"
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

step "fresh venv: pip install ./python alone (compiles the library), then the README's example"
rm -rf "$target_dir/py-fresh"
python3 -m venv "$target_dir/py-fresh"
t0=$SECONDS
"$target_dir/py-fresh/bin/python" -m pip install --quiet "$root/python"
echo "pip install ./python: $((SECONDS - t0)) s (cargo's part reuses $target_dir/release)"
readme_example "$target_dir/py-fresh/bin/python" "$target_dir/py-fresh/"

step "pip wheel ./python, installed into a venv outside the repository, then the README's example"
t0=$SECONDS
"$py" -m pip wheel --quiet --no-deps -w "$scratch/wheel" "$root/python"
wheel="$(ls "$scratch"/wheel/spectralmark-*.whl)"
echo "$(basename "$wheel"): $((SECONDS - t0)) s"
case "$(basename "$wheel")" in *-py3-none-linux_*.whl) ;; *) echo "unexpected wheel tags: $wheel" >&2; exit 1 ;; esac
python3 -m venv "$scratch/venv"
"$scratch/venv/bin/python" -m pip install --quiet "$wheel"
readme_example "$scratch/venv/bin/python" "$scratch/venv/"

step "the same wheel into the test venv"
"$py" -m pip install --quiet --force-reinstall --no-deps "$wheel"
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

step "examples/python/embed_detect.py (the whole Python example program)"
"$py" "$root/examples/python/embed_detect.py"

step "examples/python/pymeshlab_attacks.py"
"$py" "$root/examples/python/pymeshlab_attacks.py"

step "examples/python/dask_batch.py (a local Dask cluster of 1, then 2 workers)"
"$py" "$root/examples/python/dask_batch.py" --files 20

step "snippets of README.md and docs/ (.ci/check-snippets.py)"
"$py" "$root/.ci/check-snippets.py" --python "$py"

step "python: all passed"
