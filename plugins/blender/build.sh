#!/usr/bin/env bash
# Packs the Blender add-on into a zip Blender installs (Preferences > Add-ons > Install, or
# bpy.ops.preferences.addon_install): plugins/blender/spectralmark_blender with, in its vendor/
# folder, the spectralmark Python package (python/src/spectralmark) and the C library bundled
# in it, because Blender's Python is not the one pip installed the package into.
#
#   bash plugins/blender/build.sh [OUT.zip]   # default target/blender/spectralmark_blender.zip
#
# The library: $SPECTRALMARK_LIB, else $CARGO_TARGET_DIR/release/libspectralmark.so (built
# here with `cargo build --release --lib --no-default-features` when missing).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
case "$target_dir" in /*) ;; *) target_dir="$root/$target_dir" ;; esac
lib="${SPECTRALMARK_LIB:-$target_dir/release/libspectralmark.so}"
out="${1:-$target_dir/blender/spectralmark_blender.zip}"
case "$out" in /*) ;; *) out="$PWD/$out" ;; esac
if [ ! -f "$lib" ]; then
  (cd "$root" && cargo build --release --lib --no-default-features)
fi
stage="$(mktemp -d)"
trap 'rm -rf "$stage"' EXIT
cp -r "$root/plugins/blender/spectralmark_blender" "$stage/"
mkdir -p "$stage/spectralmark_blender/vendor"
cp -r "$root/python/src/spectralmark" "$stage/spectralmark_blender/vendor/"
cp "$lib" "$stage/spectralmark_blender/vendor/spectralmark/libspectralmark.so"
find "$stage" -name __pycache__ -prune -exec rm -rf {} +
mkdir -p "$(dirname "$out")"
rm -f "$out"
(cd "$stage" && python3 -m zipfile -c "$out" spectralmark_blender)
echo "add-on: $out ($(du -h "$out" | cut -f1), library $lib)"
