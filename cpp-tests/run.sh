#!/usr/bin/env bash
# Builds the release library, checks the generated header and the ABI (abi/check.sh: abidiff
# against the committed baseline), installs the CMake package into build prefixes, then
# builds and runs the C/C++ tests (plain, with the soak, and under ASan+UBSan), the grown-
# struct test against a build simulating the next release, the out-of-tree consumers (CMake
# and pkg-config, both linked against the SONAME), the C and C++ examples (examples/c,
# examples/cpp) and the Python ctypes example. Exits non-zero on any failure.
# Idempotent: every build directory under cpp-tests/build/ is recreated.
#
#   cpp-tests/run.sh            # from anywhere; CARGO_TARGET_DIR is honoured
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
build="$here/build"
mesh_dir="$root/data/meshes"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
jobs="${SM_JOBS:-2}"
export CARGO_TARGET_DIR="$target_dir"

step() { printf '\n==> %s [%s s]\n' "$*" "$SECONDS"; }

step "tools"
need_pkgs=()
for p in cmake libopenmesh-dev libcgal-dev abigail-tools pkg-config; do
  dpkg -s "$p" >/dev/null 2>&1 || need_pkgs+=("$p")
done
if ((${#need_pkgs[@]})); then
  apt-get update
  apt-get install -y "${need_pkgs[@]}"
fi
command -v cbindgen >/dev/null || cargo install cbindgen --locked
echo "cmake $(cmake --version | head -n1 | cut -d' ' -f3), cbindgen $(cbindgen --version | cut -d' ' -f2)"

step "cargo build --release --lib --no-default-features (the C library: core only, no CLI or eval code)"
(cd "$root" && cargo build --release --lib --no-default-features)
lib="$target_dir/release/libspectralmark.so"
test -f "$lib"
soversion="$(cat "$root/abi/SOVERSION")"
readelf -d "$lib" | grep "SONAME.*\[libspectralmark.so.$soversion\]"

step "header: regenerate and compare with include/spectralmark.h"
rm -rf "$build"
mkdir -p "$build"
(cd "$root" && cbindgen --config cbindgen.toml --crate spectralmark --output "$build/spectralmark.h" --quiet)
if ! diff -u "$root/include/spectralmark.h" "$build/spectralmark.h"; then
  echo "include/spectralmark.h is stale: regenerate it with" >&2
  echo "  cbindgen --config cbindgen.toml --crate spectralmark --output include/spectralmark.h" >&2
  exit 1
fi
echo "header up to date"

step "ABI: abidiff against the baseline abi/libspectralmark.abi"
bash "$root/abi/check.sh"

step "install the CMake package into $build/prefix"
cmake -S "$root/cmake" -B "$build/package" -DCMAKE_INSTALL_PREFIX="$build/prefix" -DSPECTRALMARK_CARGO_TARGET_DIR="$target_dir" >/dev/null
cmake --install "$build/package"

step "C/C++ tests (Release)"
cmake -S "$here" -B "$build/release" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$build/prefix" -DSM_MESH_DIR="$mesh_dir" >/dev/null
cmake --build "$build/release" -j "$jobs"
# Two at a time: embedding already uses every core, more would only thrash.
ctest --test-dir "$build/release" --output-on-failure -j 2
echo "measured (from the test log):"
grep -hE '^  (.*bit errors|.*: embed|.*vertices, .*triangles|volume lib|worst relative|CGAL|8 jobs)' "$build/release/Testing/Temporary/LastTest.log" \
  | sed 's/^/  /' || true
grep -hE '^soak: (VmRSS|[0-9]+ iterations)' "$build/release/Testing/Temporary/LastTest.log" | sed 's/^/  /' || true

step "grown struct: this header's program against a build whose SmParams has one more field"
# The next release, simulated: the same library with one field appended to its SmParams
# (Cargo feature abi-grown-test), built on the release build's dependencies and copied out,
# the release library put back (abi/variant-build.sh).
bash "$root/abi/variant-build.sh" "$build/grown-lib/libspectralmark.so.$soversion" \
  build --features abi-grown-test
LD_LIBRARY_PATH="$build/grown-lib" "$build/release/abi_grown" "$mesh_dir/spot.obj" grown

step "C/C++ tests under AddressSanitizer + UndefinedBehaviorSanitizer (quick subset)"
cmake -S "$here" -B "$build/asan" -DCMAKE_BUILD_TYPE=Debug -DSM_SANITIZE=ON -DCGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE=TRUE \
  -DCMAKE_PREFIX_PATH="$build/prefix" -DSM_MESH_DIR="$mesh_dir" >/dev/null
cmake --build "$build/asan" -j "$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir "$build/asan" --output-on-failure -j 2

step "out-of-tree consumer against a fresh temporary install"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
cmake -S "$root/cmake" -B "$tmp/package" -DCMAKE_INSTALL_PREFIX="$tmp/prefix" -DSPECTRALMARK_CARGO_TARGET_DIR="$target_dir" >/dev/null
cmake --install "$tmp/package" >/dev/null
cmake -S "$here/consumer" -B "$build/consumer" -DCMAKE_PREFIX_PATH="$tmp/prefix" \
  -DCMAKE_C_FLAGS="-std=c99 -Wall -Wextra -Werror -pedantic" >/dev/null
cmake --build "$build/consumer" -j "$jobs"
"$build/consumer/consumer"
"$build/consumer/consumer_static"
installed="$tmp/prefix/lib/libspectralmark.so"
ls -l "$installed"* | sed "s|$tmp/prefix/||"
readelf -d "$(readlink -f "$installed")" | grep SONAME
test "$(readlink "$installed")" = "libspectralmark.so.$soversion"
# The consumer records the SONAME, not the file's name or path.
readelf -d "$build/consumer/consumer" | grep "NEEDED.*\[libspectralmark.so.$soversion\]"
echo "CMake consumer links libspectralmark.so.$soversion"

step "pkg-config consumer against the same install"
export PKG_CONFIG_PATH="$tmp/prefix/lib/pkgconfig"
pkg-config --cflags --libs spectralmark
# shellcheck disable=SC2046
cc -std=c99 -Wall -Wextra -Werror -pedantic "$here/consumer/main.c" -o "$build/consumer/pc_consumer" \
  $(pkg-config --cflags --libs spectralmark) -lm
readelf -d "$build/consumer/pc_consumer" | grep "NEEDED.*\[libspectralmark.so.$soversion\]"
LD_LIBRARY_PATH="$tmp/prefix/lib" "$build/consumer/pc_consumer"
unset PKG_CONFIG_PATH

step "examples: C and C++ (OpenMesh) programs against the installed package"
cmake -S "$root/examples/c" -B "$build/example-c" -DCMAKE_PREFIX_PATH="$build/prefix" \
  -DCMAKE_C_FLAGS="-Wall -Wextra -Werror -pedantic" >/dev/null
cmake -S "$root/examples/cpp" -B "$build/example-cpp" -DCMAKE_PREFIX_PATH="$build/prefix" \
  -DCMAKE_CXX_FLAGS="-Wall -Wextra -Werror" >/dev/null
for lang in c cpp; do
  cmake --build "$build/example-$lang" -j "$jobs"
  "$build/example-$lang/embed_detect_$lang"
done

step "Python ctypes example"
python3 "$root/examples/python/ctypes_roundtrip.py" --lib "$lib" --mesh "$mesh_dir/spot.obj"

step "all passed"
