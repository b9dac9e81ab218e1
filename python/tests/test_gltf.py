"""glTF written by the CLI, read by an independent reader (trimesh): every accessor but the
POSITION ones byte-identical, the geometry the same faces with moved vertices, and the payload
read back with 0 bit errors from trimesh's world-space scene through the library."""

import io
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import spectralmark as sm
from conftest import REPO, mesh_path, read_obj

KEY, PAYLOAD = "gltf", "c0de"
FAST = ["--patches", "24", "--check", "0"]


def cli():
    """The CLI binary of this checkout (cargo test --release builds it; built here if missing)."""
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    if not target.is_absolute():
        target = REPO / target
    exe = Path(os.environ.get("SPECTRALMARK_CLI", target / "release" / "spectralmark"))
    if not exe.is_file():
        subprocess.run(["cargo", "build", "--release", "--bin", "spectralmark"], cwd=REPO, check=True)
    assert exe.is_file(), f"no CLI at {exe}"
    return str(exe)


def png_bytes():
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]],
                             dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def make_glb(path):
    """spot in two primitives (normals, UVs, a textured material) under a TRS node, and an
    octahedron as a second mesh under a child node with a matrix; padding between views."""
    p, t = read_obj(mesh_path("spot.obj"))
    # node 0: T (0.5, -1, 2), R 90 degrees about y, S 2; local = R^T (p - T) / 2
    v = (p - [0.5, -1.0, 2.0]) / 2.0
    local = np.stack([-v[:, 2], v[:, 1], v[:, 0]], axis=1)
    bin_, views, accessors, prims = bytearray(b"PAD!"), [], [], []

    def view(data, stride=None):
        at = len(bin_)
        bin_.extend(data)
        bin_.extend(b"\xee" * ((-len(bin_)) % 4 + 8))
        views.append({"buffer": 0, "byteOffset": at, "byteLength": len(data)}
                     | ({"byteStride": stride} if stride else {}))
        return len(views) - 1

    def accessor(data, ctype, kind, count, **extra):
        accessors.append({"bufferView": view(data), "componentType": ctype, "count": count,
                          "type": kind} | extra)
        return len(accessors) - 1

    half = len(t) // 2
    for tris in (t[:half], t[half:]):
        used, inv = np.unique(tris, return_inverse=True)
        q = local[used].astype(np.float32)
        n = (q / np.linalg.norm(q, axis=1, keepdims=True).clip(1e-6)).astype(np.float32)
        uv = (np.arange(len(used))[:, None] * [0.001, 0.002] % 1).astype(np.float32)
        pa = accessor(q.tobytes(), 5126, "VEC3", len(q),
                      min=[float(x) for x in q.min(0)], max=[float(x) for x in q.max(0)])
        na = accessor(n.tobytes(), 5126, "VEC3", len(q))
        ua = accessor(uv.tobytes(), 5126, "VEC2", len(q))
        ia = accessor(inv.reshape(-1).astype(np.uint32).tobytes(), 5125, "SCALAR", inv.size)
        prims.append({"attributes": {"POSITION": pa, "NORMAL": na, "TEXCOORD_0": ua},
                      "indices": ia, "material": 0})
    octa = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                    dtype=np.float32) * 0.125
    ot = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5],
                   [0, 3, 5]], dtype=np.uint8)
    oa = accessor(octa.tobytes(), 5126, "VEC3", 6, min=[-0.125] * 3, max=[0.125] * 3)
    oi = accessor(ot.tobytes(), 5121, "SCALAR", 24)
    img = view(png_bytes())
    r = 0.5 ** 0.5
    doc = {
        "asset": {"version": "2.0", "generator": "spectralmark python test"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "children": [1], "translation": [0.5, -1, 2],
                   "rotation": [0, r, 0, r], "scale": [2, 2, 2]},
                  {"mesh": 1, "matrix": [1, 0, 0, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0.25, 0.5, 0, 1]}],
        "meshes": [{"name": "spot", "primitives": prims},
                   {"name": "octahedron", "primitives": [{"attributes": {"POSITION": oa}, "indices": oi}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        "textures": [{"source": 0}], "images": [{"bufferView": img, "mimeType": "image/png"}],
        "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(bin_)}],
    }
    j = json.dumps(doc, indent=1).encode()
    j += b" " * ((-len(j)) % 4)
    bin_.extend(b"\0" * ((-len(bin_)) % 4))
    out = struct.pack("<4sII", b"glTF", 2, 28 + len(j) + len(bin_))
    out += struct.pack("<I4s", len(j), b"JSON") + j + struct.pack("<I4s", len(bin_), b"BIN\0") + bin_
    Path(path).write_bytes(out)


def read_glb(path):
    b = Path(path).read_bytes()
    jl = struct.unpack_from("<I", b, 12)[0]
    doc = json.loads(b[20:20 + jl])
    bl = struct.unpack_from("<I", b, 20 + jl)[0]
    return doc, b[28 + jl:28 + jl + bl]


def accessor_bytes(doc, bin_, i):
    """The bytes of accessor i's elements (without the gaps of a stride)."""
    a = doc["accessors"][i]
    v = doc["bufferViews"][a["bufferView"]]
    size = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}[a["componentType"]] * \
        {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a["type"]]
    start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    stride = v.get("byteStride", size)
    return b"".join(bin_[start + e * stride:start + e * stride + size] for e in range(a["count"]))


def test_gltf_cross_loads_in_trimesh(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    src, out = tmp_path / "spot.glb", tmp_path / "marked.glb"
    make_glb(src)
    r = subprocess.run([cli(), "embed", str(src), str(out), "--key", KEY, "--payload", PAYLOAD]
                       + FAST, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr

    # Every accessor but POSITION, and the image, byte-identical.
    (d0, b0), (d1, b1) = read_glb(src), read_glb(out)
    positions = {p["attributes"]["POSITION"] for m in d0["meshes"] for p in m["primitives"]}
    for i in range(len(d0["accessors"])):
        same = accessor_bytes(d0, b0, i) == accessor_bytes(d1, b1, i)
        assert same or i in positions, f"accessor {i} changed"
    # spot's two POSITION accessors moved (the small octahedron may hold no patch of the mark)
    assert all(accessor_bytes(d0, b0, i) != accessor_bytes(d1, b1, i) for i in (0, 4))
    iv = d0["bufferViews"][d0["images"][0]["bufferView"]]
    s = slice(iv["byteOffset"], iv["byteOffset"] + iv["byteLength"])
    assert b0[s] == b1[s]
    # The JSON is the same document but for the POSITION bounds, which bound the new data.
    for i in positions:
        q = np.frombuffer(accessor_bytes(d1, b1, i), dtype=np.float32).reshape(-1, 3)
        # float32 numbers (the shortest text that reads back as the float32)
        assert np.array_equal(np.float32(d1["accessors"][i]["min"]), q.min(0))
        assert np.array_equal(np.float32(d1["accessors"][i]["max"]), q.max(0))
        d0["accessors"][i].pop("min"), d0["accessors"][i].pop("max")
        d1["accessors"][i].pop("min"), d1["accessors"][i].pop("max")
    assert d0 == d1

    # trimesh's reading: the same geometries, faces, normals and UVs; the vertices moved a little.
    a = trimesh.load(src, process=False)
    m = trimesh.load(out, process=False)
    assert sorted(a.geometry) == sorted(m.geometry) and len(a.geometry) == 3
    for name, g in a.geometry.items():
        h = m.geometry[name]
        assert np.array_equal(g.faces, h.faces)
        if len(g.vertices) > 6:  # the spot halves have NORMALs (the octahedron's are computed)
            assert np.array_equal(g.vertex_normals, h.vertex_normals)
        if hasattr(g.visual, "uv") and g.visual.uv is not None:
            assert np.array_equal(g.visual.uv, h.visual.uv)
        moved = np.linalg.norm(g.vertices - h.vertices, axis=1).max()
        if len(g.vertices) == 6:
            continue  # the octahedron: too small for a patch, may stay
        assert 0 < moved < 0.05 * np.linalg.norm(np.ptp(g.vertices, axis=0)), name

    # The payload, read by the library from trimesh's world-space scene.
    world = m.to_geometry() if hasattr(m, "to_geometry") else m.dump(concatenate=True)
    spot, _ = read_obj(mesh_path("spot.obj"))
    assert len(world.vertices) >= len(spot)
    det = sm.detect(np.asarray(world.vertices, dtype=np.float64), np.asarray(world.faces),
                    KEY.encode(), bits=16, method="spectral", patches=24)
    assert det.bit_errors(PAYLOAD) == 0
