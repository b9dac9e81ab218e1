#!/usr/bin/env bash
# Builds the MeshLab filter plugin against Debian's meshlab and tests it headless: meshlabserver
# (under xvfb-run: without a display it aborts, "GLEW initialization failed") runs filter
# scripts that load the shared bunny, select half of it, embed and save; the plugin must change
# the positions only (every other vertex property, the selection flags and the faces
# byte-identical to the same script without the embed filter); the command line then detects
# the payload with 0 bit errors; the detect filter reports it in MeshLab's log; an empty key
# and a too-small mesh give the filter's error message, not a crash. Needs what .ci/setup
# installs (meshlab, xvfb, Qt/GLEW/Eigen headers, MeshLab's source under target/meshlab-src).
#
#   bash plugins/meshlab/test.sh        # from anywhere; CARGO_TARGET_DIR is honoured
#
# MeshLab 2020.09 loads plugins only from <its binary>/../lib/<arch>/meshlab/plugins, so the
# test runs a private copy of meshlabserver whose plugin folder links the system's plugins and
# this one: nothing is installed into /usr.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
case "$target_dir" in /*) ;; *) target_dir="$root/$target_dir" ;; esac
export CARGO_TARGET_DIR="$target_dir"
work="$target_dir/meshlab-plugin"
arch="$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || gcc -print-multiarch)"
key="meshlab test key"
payload="5a17c0ffee20"

step() { printf '\n==> %s [%s s]\n' "$*" "$SECONDS"; }

meshlab_version="$(dpkg-query -W -f='${source:Version}' meshlab)"
meshlab_src="$target_dir/meshlab-src/$meshlab_version"
test -f "$meshlab_src/ML_VERSION" || { echo "no MeshLab source in $meshlab_src: run .ci/setup" >&2; exit 1; }

step "the C library (static, for the plugin) and the command line"
# Built if missing only, as .ci/python-tests.sh does: in the test command the Rust tests have
# built the command line and cpp-tests/run.sh the C library, and building either again with
# the other's features would recompile the crate (minutes on a 2-core machine).
cli="$target_dir/release/spectralmark"
[ -x "$cli" ] || (cd "$root" && cargo build --release --quiet --bin spectralmark)
for f in libspectralmark.a libspectralmark.so; do
  [ -f "$target_dir/release/$f" ] || (cd "$root" && cargo build --release --quiet --lib --no-default-features)
done
rm -rf "$work"
mkdir -p "$work"
cmake -S "$root/cmake" -B "$work/package" -DCMAKE_INSTALL_PREFIX="$work/prefix" >/dev/null
cmake --install "$work/package" >/dev/null

step "a private meshlabserver whose plugin folder holds Debian's plugins and this one"
ml="$work/meshlab"
plugins="$ml/lib/$arch/meshlab/plugins"
mkdir -p "$ml/bin" "$plugins"
cp /usr/bin/meshlabserver "$ml/bin/"
ln -s "/usr/lib/$arch/meshlab/libmeshlab-common.so" "$ml/lib/$arch/meshlab/"
for p in /usr/lib/"$arch"/meshlab/plugins/*.so; do ln -s "$p" "$plugins/"; done

step "build the plugin against MeshLab $meshlab_version ($meshlab_src)"
cmake -S "$here" -B "$work/build" -DCMAKE_BUILD_TYPE=Release -DMESHLAB_SOURCE_DIR="$meshlab_src" \
  -DCMAKE_PREFIX_PATH="$work/prefix" -DMESHLAB_PLUGIN_DIR="$plugins" >/dev/null
cmake --build "$work/build" -j "${SM_JOBS:-2}"
cmake --install "$work/build" >/dev/null
so="$plugins/libfilter_spectralmark.so"
ls -l "$so"
if readelf -d "$so" | grep -q 'NEEDED.*libspectralmark'; then
  echo "the plugin must link spectralmark statically" >&2; exit 1
fi

# meshlabserver ARGS...: runs it headless, returns its exit code (255 when a filter fails: it
# exits with -1); a crash (killed by a signal: 128 + its number) fails the test.
server() {
  local rc=0
  xvfb-run -a "$ml/bin/meshlabserver" "$@" >"$work/server.out" 2>&1 || rc=$?
  if [ "$rc" -gt 128 ] && [ "$rc" -lt 255 ]; then
    cat "$work/server.out"; echo "meshlabserver crashed (exit $rc)" >&2; exit 1
  fi
  return "$rc"
}
# script FILE [FILTER PARAMS...]: a filter script selecting x > 0, then the named filter.
script() {
  local out="$1"; shift
  {
    echo '<!DOCTYPE FilterScript>'
    echo '<FilterScript>'
    echo ' <filter name="Conditional Vertex Selection">'
    echo '  <Param type="RichString" value="x &gt; 0" name="condSelect"/>'
    echo ' </filter>'
    if [ $# -gt 0 ]; then
      echo " <filter name=\"$1\">"; shift
      for p in "$@"; do echo "  $p"; done
      echo ' </filter>'
    fi
    echo '</FilterScript>'
  } >"$out"
}
# embed_params KEY PAYLOAD FORMAT METHOD: sets the array `params` (one element per Param).
# meshlabserver 2020.09 needs every parameter, in the filter's order (else an assertion in
# mainserver.cpp aborts it), and an enum's enum_cardinality.
embed_params() {
  params=("<Param type=\"RichString\" value=\"$1\" name=\"key\"/>"
          "<Param type=\"RichString\" value=\"$2\" name=\"payload\"/>"
          "<Param type=\"RichEnum\" value=\"$3\" enum_cardinality=\"2\" name=\"payloadFormat\"/>"
          "<Param type=\"RichEnum\" value=\"$4\" enum_cardinality=\"$ncard\" name=\"method\"/>"
          "<Param type=\"RichFloat\" value=\"0\" name=\"strength\"/>")
}
# detect_params KEY METHOD
detect_params() {
  params=("<Param type=\"RichString\" value=\"$1\" name=\"key\"/>"
          "<Param type=\"RichEnum\" value=\"$2\" enum_cardinality=\"$ncard\" name=\"method\"/>"
          "<Param type=\"RichFloat\" value=\"0\" name=\"strength\"/>")
}

# The method parameter: 0 is the default, i + 1 the i-th row of the library's table
# (sm_method_info, the CLI's order).
read -r idx ncard <<<"$(python3 - "$target_dir/release/libspectralmark.so" <<'PY'
import ctypes, sys
lib = ctypes.CDLL(sys.argv[1])
class Info(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("method", ctypes.c_int32), ("description", ctypes.c_char_p),
                ("auto_preset", ctypes.c_uint8), ("repeats", ctypes.c_uint8), ("check_bits", ctypes.c_uint8)]
lib.sm_method_count.restype = ctypes.c_size_t
for k in range(lib.sm_method_count()):
    info = Info()
    assert lib.sm_method_info(ctypes.c_size_t(k), ctypes.byref(info)) == 0
    if info.name == b"spectral":
        spectral = k + 1
print(spectral, lib.sm_method_count() + 1)
PY
)"
test -n "$idx"

step "the plugin is loaded: its filters in meshlabserver's list"
server -d "$work/filters.txt" || true
grep -A8 'Watermark: embed' "$work/filters.txt" | sed 's/<[^>]*>/ /g' | head -n 9
grep -q 'Watermark: detect' "$work/filters.txt"

step "input: the bunny as binary PLY with vertex colours, quality, texture coordinates and face colours"
python3 "$here/ply_tool.py" make "$root/data/meshes/bunny.obj" "$work/bunny.ply"
python3 "$here/ply_tool.py" tiny "$work/tiny.ply"
mask=(-m vc vf vq vt fc)

step "embed inside MeshLab (defaults: the library chooses the method)"
script "$work/ref.mlx"
server -i "$work/bunny.ply" -o "$work/ref.ply" "${mask[@]}" -s "$work/ref.mlx"
embed_params "$key" "$payload" 0 0
script "$work/embed.mlx" "Watermark: embed" "${params[@]}"
server -i "$work/bunny.ply" -o "$work/marked.ply" "${mask[@]}" -s "$work/embed.mlx" -l "$work/embed.log"
grep 'spectralmark embed' "$work/embed.log"
python3 "$here/ply_tool.py" compare "$work/bunny.ply" "$work/ref.ply" "$work/marked.ply"

step "detect outside MeshLab: spectralmark detect"
"$cli" detect "$work/marked.ply" --key "$key" --expect "$payload" | tee "$work/cli.txt"
grep -q '^bit errors 0 / 48' "$work/cli.txt"

step "detect inside MeshLab: the result in MeshLab's log"
detect_params "$key" 0
script "$work/detect.mlx" "Watermark: detect" "${params[@]}"
server -i "$work/marked.ply" -s "$work/detect.mlx" -l "$work/detect.log"
grep 'spectralmark detect' "$work/detect.log"
grep -q "spectralmark detect: watermark found: this key's mark, method surface-sync, 48 payload bits" "$work/detect.log"
grep -q "spectralmark detect: payload $payload\$" "$work/detect.log"
grep -Eq 'spectralmark detect: p_false [0-9.e+-]+ \(19 readings' "$work/detect.log"
detect_params "another key" 0
script "$work/other.mlx" "Watermark: detect" "${params[@]}"
server -i "$work/marked.ply" -s "$work/other.mlx" -l "$work/other.log"
grep -q 'spectralmark detect: no watermark of this key found' "$work/other.log"
echo "another key: $(grep -m1 'no watermark' "$work/other.log")"

step "a named method and a text payload (spectral, progress through SmParams.progress)"
# "mark": 32 bits of text, with 32 check bits in 64 carriers (the paper preset's capacity).
embed_params "$key" "mark" 1 "$idx"
script "$work/named.mlx" "Watermark: embed" "${params[@]}"
server -i "$work/bunny.ply" -o "$work/named.ply" -s "$work/named.mlx" -l "$work/named.log"
grep 'spectralmark embed' "$work/named.log"
grep -q 'spectralmark embed: method spectral, 32 payload bits in 64 carriers' "$work/named.log"
"$cli" detect "$work/named.ply" --key "$key" --message | tee "$work/named-cli.txt"
grep -q '^watermark found' "$work/named-cli.txt"
grep -q '^message "mark"$' "$work/named-cli.txt"
detect_params "$key" "$idx"
script "$work/named-detect.mlx" "Watermark: detect" "${params[@]}"
server -i "$work/named.ply" -s "$work/named-detect.mlx" -l "$work/named-detect.log"
grep 'spectralmark detect' "$work/named-detect.log"
grep -q "spectralmark detect: payload as text \"mark\"" "$work/named-detect.log"

step "errors: an empty key, a mesh too small; the filter's message, no output, no crash"
embed_params "" "$payload" 0 0
script "$work/nokey.mlx" "Watermark: embed" "${params[@]}"
rc=0; server -i "$work/bunny.ply" -o "$work/nokey.ply" -s "$work/nokey.mlx" -l "$work/nokey.log" || rc=$?
grep 'spectralmark: error' "$work/nokey.log"
test "$rc" -ne 0
test ! -e "$work/nokey.ply"
grep -q 'spectralmark: error: the key is empty' "$work/nokey.log"
embed_params "$key" "$payload" 0 0
script "$work/tiny.mlx" "Watermark: embed" "${params[@]}"
rc=0; server -i "$work/tiny.ply" -o "$work/tiny-out.ply" -s "$work/tiny.mlx" -l "$work/tiny.log" || rc=$?
grep 'spectralmark: error' "$work/tiny.log"
test "$rc" -ne 0
test ! -e "$work/tiny-out.ply"
grep -q 'spectralmark: error: embedding failed, mesh unchanged' "$work/tiny.log"

step "meshlab plugin: all passed"
