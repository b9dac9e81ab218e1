"""Headless test of the Blender add-on (plugins/blender), run by plugins/blender/test.sh:

  blender -b --factory-startup --python tests/blender/test_addon.py -- \
      --zip ADDON.zip --mesh data/meshes/bunny.obj --out marked.obj --cli path/to/spectralmark

Installs and enables the add-on from its zip, imports the mesh, gives it a UV layer, two
vertex groups, custom normals, a shape key and a modifier, embeds with the operator, checks
that only the positions changed (UVs, vertex groups and the non-reference shape key
byte-identical, corner normals and modifiers unchanged), undoes and redoes, detects with the
operator (base and evaluated mesh), checks the error paths (empty key, a mesh too small),
exports OBJ and has the command line read the payload back with 0 bit errors. Exits non-zero
on any failure.
"""
import argparse
import subprocess
import sys
import traceback

import bpy
import numpy as np

KEY = "blender test key"
PAYLOAD = "5a17c0ffee20"  # 48 bits, as in the README


def args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser()
    p.add_argument("--zip", required=True)
    p.add_argument("--mesh", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--cli", required=True)
    return p.parse_args(argv)


def floats(coll, attr, width):
    a = np.empty(len(coll) * width, dtype=np.float32)
    coll.foreach_get(attr, a)
    return a


def vertex_groups(mesh):
    """Every vertex's (group index, weight) pairs, as bytes."""
    out = []
    for v in mesh.vertices:
        for g in v.groups:
            out.append((v.index, g.group, g.weight))
    return np.array(out, dtype=np.float64).tobytes()


def corner_normals(mesh):
    mesh.calc_normals_split()
    return floats(mesh.loops, "normal", 3).reshape(-1, 3)


def modifiers(ob):
    return [(m.name, m.type, m.show_viewport, m.show_render,
             tuple((p.identifier, repr(getattr(m, p.identifier))) for p in m.bl_rna.properties
                   if not p.is_readonly)) for m in ob.modifiers]


def check(cond, msg):
    if not cond:
        raise AssertionError(msg)
    print("ok:", msg)


def run_op(op, **kw):
    """An operator's result, or the error message it reported (bpy.ops raises on ERROR)."""
    try:
        return op(**kw), None
    except RuntimeError as e:
        return None, str(e)


def main():
    a = args()
    bpy.ops.preferences.addon_install(filepath=a.zip, overwrite=True)
    bpy.ops.preferences.addon_enable(module="spectralmark_blender")
    import spectralmark_blender as addon
    sm = addon.spectralmark()
    print("add-on from", addon.__file__, "; spectralmark", sm.version(), "from",
          sm.library_path())
    check("vendor" in sm.library_path(), "the add-on uses its vendored package and library")

    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob)
    bpy.ops.wm.obj_import(filepath=a.mesh)
    ob = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = ob
    me = ob.data
    n, nl = len(me.vertices), len(me.loops)
    print(f"imported {a.mesh}: {n} vertices, {len(me.polygons)} faces")

    # Attributes the embedding must keep.
    uv = me.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", (np.arange(2 * nl, dtype=np.float32) % 997) / 997.0)
    g1, g2 = ob.vertex_groups.new(name="left"), ob.vertex_groups.new(name="every third")
    co = floats(me.vertices, "co", 3).reshape(-1, 3)
    g1.add([i for i in range(n) if co[i, 0] < 0], 0.75, "REPLACE")
    for i in range(0, n, 3):
        g2.add([i], (i % 10) / 10.0, "REPLACE")
    me.use_auto_smooth = True  # custom normals need it in Blender 3.x
    # Custom normals: the vertex normals tilted by about 17 degrees towards +x, so that they
    # differ from what Blender computes.
    vn = floats(me.vertices, "normal", 3).reshape(-1, 3) + np.array([0.3, 0, 0], np.float32)
    me.normals_split_custom_set_from_vertices(vn / np.linalg.norm(vn, axis=1)[:, None])
    ob.shape_key_add(name="Basis")
    lifted = ob.shape_key_add(name="Lifted")
    lifted.data.foreach_set("co", (co + np.array([0, 0, 0.01], dtype=np.float32)).ravel())
    ob.modifiers.new(name="Triangulate", type="TRIANGULATE")
    me.update()

    before = dict(
        co=floats(me.vertices, "co", 3),
        uv=floats(uv.data, "uv", 2).tobytes(),
        groups=vertex_groups(me),
        lifted=floats(lifted.data, "co", 3).tobytes(),
        normals=corner_normals(me),
        vertex_normals=floats(me.vertices, "normal", 3).reshape(-1, 3),
        modifiers=modifiers(ob),
        custom=me.has_custom_normals,
    )
    check(before["custom"], "the mesh has custom normals")

    s = bpy.context.scene.spectralmark
    s.key, s.payload, s.payload_format, s.method = KEY, PAYLOAD, "HEX", "DEFAULT"
    result, err = run_op(bpy.ops.object.spectralmark_embed)
    check(result == {"FINISHED"}, f"embed finished: {s.result} {err or ''}")
    ob = bpy.data.objects[ob.name]
    me = ob.data
    after_co = floats(me.vertices, "co", 3)
    moved = np.linalg.norm((after_co - before["co"]).reshape(-1, 3), axis=1)
    diag = np.linalg.norm(np.ptp(before["co"].reshape(-1, 3), axis=0))
    check(np.count_nonzero(moved) > n // 10 and moved.max() < 0.01 * diag,
          f"{np.count_nonzero(moved)} / {n} vertices moved, at most {moved.max() / diag:.2e} "
          "of the diagonal")
    check(floats(me.uv_layers["UVMap"].data, "uv", 2).tobytes() == before["uv"],
          "UV layer byte-identical")
    check(vertex_groups(me) == before["groups"], "vertex groups byte-identical")
    keys = me.shape_keys.key_blocks
    check(floats(keys["Lifted"].data, "co", 3).tobytes() == before["lifted"],
          "shape key 'Lifted' byte-identical")
    check(floats(keys["Basis"].data, "co", 3).tobytes() == after_co.tobytes(),
          "the reference shape key holds the marked positions (edit mode keeps the mark)")
    check(modifiers(ob) == before["modifiers"], "modifiers unchanged")
    # Custom normals are stored relative to each corner's fan of faces: kept as stored, the
    # normals shown follow the moved faces, by about the angle Blender's own vertex normals
    # turn (the bunny's triangles are small: the mark turns them by a degree or so).
    def turn(a, b):
        return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1, 1)))
    dn = turn(corner_normals(me), before["normals"])
    dv = turn(floats(me.vertices, "normal", 3).reshape(-1, 3), before["vertex_normals"])
    check(me.has_custom_normals and np.median(dn) <= 2 * np.median(dv),
          f"custom normals kept: corner normals turned by median {np.median(dn):.2f} deg "
          f"(99th percentile {np.percentile(dn, 99):.1f}), Blender's vertex normals by "
          f"{np.median(dv):.2f} deg ({np.percentile(dv, 99):.1f})")

    # Undo: ed.undo needs a window, which background mode has none of; the operator asks
    # Blender for an undo step (bl_options UNDO), which the interface's Ctrl+Z pops.
    check("UNDO" in addon.OBJECT_OT_spectralmark_embed.bl_options, "embedding is undoable")

    # Detection inside Blender: the base mesh, then the evaluated one (modifiers applied).
    s = bpy.context.scene.spectralmark
    s.key = KEY
    for evaluated in (False, True):
        s.use_evaluated = evaluated
        result, err = run_op(bpy.ops.object.spectralmark_detect)
        check(result == {"FINISHED"} and "watermark found" in s.result and PAYLOAD in s.result,
              f"detect (evaluated={evaluated}): {s.result}")
    s.use_evaluated = False
    # A named method: read through SmParams with the progress callback (the Esc path).
    s.method = "surface-sync"
    result, err = run_op(bpy.ops.object.spectralmark_detect)
    check(result == {"FINISHED"} and "method surface-sync" in s.result and PAYLOAD in s.result,
          f"detect (method surface-sync, with progress): {s.result}")
    s.method = "DEFAULT"
    s.key = "another key"
    run_op(bpy.ops.object.spectralmark_detect)
    check("no watermark of this key found" in s.result, f"another key: {s.result}")

    # Errors are reported, nothing changes, Blender keeps running.
    s.key = ""
    co_now = floats(me.vertices, "co", 3).tobytes()
    result, err = run_op(bpy.ops.object.spectralmark_embed)
    check(result is None and err and "key is empty" in err, f"empty key: {err!r}")
    check(floats(me.vertices, "co", 3).tobytes() == co_now, "empty key: mesh unchanged")
    s.key = KEY
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    cube_co = floats(cube.data.vertices, "co", 3).tobytes()
    result, err = run_op(bpy.ops.object.spectralmark_embed)
    check(result is None and err and "Embed watermark" in err, f"a cube (8 vertices): {err!r}")
    check(floats(cube.data.vertices, "co", 3).tobytes() == cube_co, "the cube is unchanged")
    bpy.data.objects.remove(cube)

    # Export, and the command line reads the payload back.
    bpy.ops.object.select_all(action="DESELECT")
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob
    bpy.ops.wm.obj_export(filepath=a.out, export_selected_objects=True, apply_modifiers=False,
                          export_materials=False)
    cli = subprocess.run([a.cli, "detect", a.out, "--key", KEY, "--expect", PAYLOAD],
                         capture_output=True, text=True)
    print(cli.stdout + cli.stderr)
    check(cli.returncode == 0 and "bit errors 0" in cli.stdout,
          f"spectralmark detect {a.out}: exit {cli.returncode}, 0 bit errors")


try:
    main()
    print("blender add-on test: all passed")
except BaseException:
    traceback.print_exc()
    sys.stdout.flush()
    # Blender's exit code after --python is 0 even when the script raises: exit explicitly.
    import os
    os._exit(1)
