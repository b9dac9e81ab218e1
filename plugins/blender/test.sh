#!/usr/bin/env bash
# Tests the Blender add-on headless with Debian's blender: packs it (build.sh), then
# `blender -b --factory-startup --python tests/blender/test_addon.py` installs and enables it,
# imports the shared bunny, embeds, checks the other data is untouched, detects inside
# Blender, exports OBJ, and the command line reads the payload back with 0 bit errors. The
# add-on is installed into a scripts folder under target/ (BLENDER_USER_SCRIPTS), not ~/.config.
#
#   bash plugins/blender/test.sh        # from anywhere; CARGO_TARGET_DIR is honoured
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
case "$target_dir" in /*) ;; *) target_dir="$root/$target_dir" ;; esac
export CARGO_TARGET_DIR="$target_dir"
work="$target_dir/blender-addon"
rm -rf "$work"
mkdir -p "$work"

# The command line and the C library: built if missing only (see plugins/meshlab/test.sh).
[ -x "$target_dir/release/spectralmark" ] || (cd "$root" && cargo build --release --quiet --bin spectralmark)
bash "$root/plugins/blender/build.sh" "$work/spectralmark_blender.zip"
echo "$(blender --version 2>/dev/null | head -n1), Python $(blender -b --factory-startup --python-expr 'import sys; print("PYVER", sys.version.split()[0])' 2>/dev/null | sed -n 's/^PYVER //p')"
BLENDER_USER_SCRIPTS="$work/scripts" blender -b --factory-startup --python-exit-code 1 \
  --python "$root/tests/blender/test_addon.py" -- \
  --zip "$work/spectralmark_blender.zip" --mesh "$root/data/meshes/bunny.obj" \
  --out "$work/marked.obj" --cli "$target_dir/release/spectralmark" 2>&1 | tee "$work/blender.log"
grep -q '^blender add-on test: all passed' "$work/blender.log"

# glTF through Blender (issue 26): an asset Blender made (two meshes, UVs, normals, a texture),
# embedded by the command line (every non-position accessor and the image byte-identical),
# then imported and exported again by Blender's own glTF add-on, and read back with 0 errors.
blender -b --factory-startup --python-exit-code 1 \
  --python "$root/tests/blender/test_gltf_roundtrip.py" -- \
  --meshes "$root/data/meshes/bunny.obj" "$root/data/meshes/fandisk.obj" \
  --work "$work/gltf" --cli "$target_dir/release/spectralmark" 2>&1 | tee "$work/gltf.log"
grep -q '^blender glTF round trip: all passed' "$work/gltf.log"
