"""glTF through Blender (issue 26), run by plugins/blender/test.sh:

  blender -b --factory-startup --python tests/blender/test_gltf_roundtrip.py -- \
      --meshes data/meshes/bunny.obj data/meshes/fandisk.obj --work DIR --cli path/to/spectralmark

Blender makes the asset: two meshes with UVs, normals and a material with an image texture,
exported as .glb. The command line embeds into it; every byte of every accessor that is not a
POSITION, and of every image, is checked identical between the asset and the CLI's output.
Then Blender imports the marked .glb and exports it again (its own glTF importer and
exporter), and the command line reads the payload back from that round trip with 0 bit
errors. Exits non-zero on any failure.
"""
import argparse
import json
import os
import struct
import subprocess
import sys
import traceback

import bpy
import numpy as np

# Debian's blender 3.4 glTF importer still calls np.bool, which Debian's numpy 1.24 removed
# (AttributeError in set_poly_smoothing): the alias it meant, for the importer only.
if "bool" not in np.__dict__:
    np.bool = bool

KEY = "gltf round trip key"
PAYLOAD = "5a17c0ffee20"


def args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser()
    p.add_argument("--meshes", nargs=2, required=True)
    p.add_argument("--work", required=True)
    p.add_argument("--cli", required=True)
    return p.parse_args(argv)


def check(cond, msg):
    print(("ok: " if cond else "FAILED: ") + msg)
    if not cond:
        raise AssertionError(msg)


def glb(path):
    data = open(path, "rb").read()
    magic, _version, length = struct.unpack_from("<III", data, 0)
    assert magic == 0x46546C67 and length == len(data)
    off, doc, binary = 12, None, b""
    while off < len(data):
        n, kind = struct.unpack_from("<II", data, off)
        chunk = data[off + 8: off + 8 + n]
        if kind == 0x4E4F534A:
            doc = json.loads(chunk)
        elif kind == 0x004E4942:
            binary = chunk
        off += 8 + n
    return doc, binary


def view_bytes(doc, binary, index):
    v = doc["bufferViews"][index]
    start = v.get("byteOffset", 0)
    return binary[start: start + v["byteLength"]]


def accessor_bytes(doc, binary, index):
    a = doc["accessors"][index]
    return a, view_bytes(doc, binary, a["bufferView"])[a.get("byteOffset", 0):]


def clear():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def main():
    a = args()
    os.makedirs(a.work, exist_ok=True)
    clear()
    image = bpy.data.images.new("checker", 64, 64)
    image.generated_type = "COLOR_GRID"
    image.filepath_raw = os.path.join(a.work, "checker.png")
    image.file_format = "PNG"
    image.save()
    mat = bpy.data.materials.new("textured")
    mat.use_nodes = True
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    for i, path in enumerate(a.meshes):
        bpy.ops.wm.obj_import(filepath=path)
        ob = bpy.context.selected_objects[0]
        ob.location.x += 1.5 * i
        me = ob.data
        # A planar UV projection, so that the asset has a texture coordinate per corner.
        uv = me.uv_layers.new(name="UVMap")
        co = np.empty(len(me.vertices) * 3, dtype=np.float32)
        me.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3)
        vi = np.empty(len(me.loops), dtype=np.int32)
        me.loops.foreach_get("vertex_index", vi)
        span = np.ptp(co, axis=0) + 1e-9
        uvs = ((co[vi][:, :2] - co.min(axis=0)[:2]) / span[:2]).astype(np.float32)
        uv.data.foreach_set("uv", uvs.ravel())
        me.materials.append(mat)
    asset = os.path.join(a.work, "asset.glb")
    bpy.ops.export_scene.gltf(filepath=asset, export_format="GLB", export_texcoords=True,
                              export_normals=True, export_materials="EXPORT")
    doc, binary = glb(asset)
    check(len(doc["meshes"]) == 2 and len(doc.get("images", [])) == 1
          and all("TEXCOORD_0" in p["attributes"] and "NORMAL" in p["attributes"]
                  for m in doc["meshes"] for p in m["primitives"]),
          "asset: two meshes with normals, UVs and a texture image")

    marked = os.path.join(a.work, "marked.glb")
    cli = subprocess.run([a.cli, "embed", asset, marked, "--key", KEY, "--payload", PAYLOAD],
                         capture_output=True, text=True)
    print(cli.stdout + cli.stderr)
    check(cli.returncode == 0, f"spectralmark embed {asset}: exit {cli.returncode}")
    mdoc, mbinary = glb(marked)
    positions = {p["attributes"]["POSITION"] for m in doc["meshes"] for p in m["primitives"]}
    same = [accessor_bytes(doc, binary, i) == accessor_bytes(mdoc, mbinary, i)
            for i in range(len(doc["accessors"])) if i not in positions]
    moved = [accessor_bytes(doc, binary, i)[1] != accessor_bytes(mdoc, mbinary, i)[1]
             for i in positions]
    images = [view_bytes(doc, binary, im["bufferView"]) == view_bytes(mdoc, mbinary, im["bufferView"])
              for im in doc["images"]]
    check(all(same) and len(same) > 0,
          f"the CLI's output: {len(same)} non-position accessors byte-identical")
    check(all(images), "the CLI's output: the texture image byte-identical")
    check(any(moved), "the CLI's output: the positions moved")

    clear()
    bpy.ops.import_scene.gltf(filepath=marked)
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    check(len(meshes) == 2, f"Blender imports the marked asset: {len(meshes)} meshes")
    roundtrip = os.path.join(a.work, "roundtrip.glb")
    bpy.ops.export_scene.gltf(filepath=roundtrip, export_format="GLB")
    cli = subprocess.run([a.cli, "detect", roundtrip, "--key", KEY, "--expect", PAYLOAD],
                         capture_output=True, text=True)
    print(cli.stdout + cli.stderr)
    check(cli.returncode == 0 and "bit errors 0" in cli.stdout,
          f"spectralmark detect {roundtrip} (Blender import + export): exit {cli.returncode}, 0 bit errors")


try:
    main()
    print("blender glTF round trip: all passed")
except BaseException:
    traceback.print_exc()
    sys.stdout.flush()
    sys.exit(1)
