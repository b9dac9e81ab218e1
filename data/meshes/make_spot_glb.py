#!/usr/bin/env python3
"""Writes spot.glb from spot.obj: the test asset of the compressed-glTF fixtures (README.md).

One vertex per distinct (position, texture coordinate) pair of the OBJ (UV seams split, as an
exporter writes them), area-weighted normals, TEXCOORD_0, u16 indices, a material with an
embedded 4x4 PNG texture (checkerboard), one node with a translation. Deterministic: the same
OBJ gives the same bytes. Standard library only.
"""
import json, math, struct, sys, zlib
from pathlib import Path

here = Path(__file__).resolve().parent
v, vt, faces = [], [], []
for line in open(here / "spot.obj"):
    p = line.split()
    if not p:
        continue
    if p[0] == "v":
        v.append(tuple(float(x) for x in p[1:4]))
    elif p[0] == "vt":
        vt.append(tuple(float(x) for x in p[1:3]))
    elif p[0] == "f":
        faces.append([tuple(int(x) - 1 for x in c.split("/")[:2]) for c in p[1:4]])

index, verts, tris = {}, [], []
for f in faces:
    t = []
    for key in f:
        if key not in index:
            index[key] = len(verts)
            verts.append(key)
        t.append(index[key])
    tris.append(t)

# Area-weighted normals per OBJ position, shared by its UV copies.
acc = [[0.0, 0.0, 0.0] for _ in v]
for f in faces:
    a, b, c = (v[k[0]] for k in f)
    u = [b[i] - a[i] for i in range(3)]
    w = [c[i] - a[i] for i in range(3)]
    n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
    for k in f:
        for i in range(3):
            acc[k[0]][i] += n[i]
normals = []
for n in acc:
    l = math.sqrt(sum(x * x for x in n)) or 1.0
    normals.append([x / l for x in n])

pos = [v[p] for p, _ in verts]
nor = [normals[p] for p, _ in verts]
uv = [(vt[t][0], 1.0 - vt[t][1]) for _, t in verts]


def png(w, h, rows):
    raw = b"".join(b"\0" + bytes(r) for r in rows)
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


tex = png(4, 4, [[c for x in range(4) for c in ((230, 200, 40) if (x + y) % 2 else (40, 60, 200))]
                 for y in range(4)])

bin_ = bytearray()
views = []


def view(data, target=None):
    while len(bin_) % 4:
        bin_.append(0)
    views.append({"buffer": 0, "byteOffset": len(bin_), "byteLength": len(data)}
                 | ({"target": target} if target else {}))
    bin_.extend(data)
    return len(views) - 1


f32 = lambda rows: b"".join(struct.pack("<%df" % len(r), *r) for r in rows)
vp = view(f32(pos), 34962)
vn = view(f32(nor), 34962)
vu = view(f32(uv), 34962)
vi = view(b"".join(struct.pack("<3H", *t) for t in tris), 34963)
vtex = view(tex)
while len(bin_) % 4:
    bin_.append(0)
lo = [min(p[i] for p in pos) for i in range(3)]
hi = [max(p[i] for p in pos) for i in range(3)]
doc = {
    "asset": {"version": "2.0", "generator": "spectralmark data/meshes/make_spot_glb.py"},
    "scene": 0,
    "scenes": [{"nodes": [0]}],
    "nodes": [{"mesh": 0, "name": "spot", "translation": [0.25, 0.5, -0.125]}],
    "meshes": [{"name": "spot", "primitives": [{
        "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": 0}]}],
    "materials": [{"name": "checker", "pbrMetallicRoughness": {
        "baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 0.8}}],
    "textures": [{"source": 0, "sampler": 0}],
    "samplers": [{"magFilter": 9728, "minFilter": 9728}],
    "images": [{"bufferView": vtex, "mimeType": "image/png"}],
    "accessors": [
        {"bufferView": vp, "componentType": 5126, "count": len(pos), "type": "VEC3", "min": lo, "max": hi},
        {"bufferView": vn, "componentType": 5126, "count": len(pos), "type": "VEC3"},
        {"bufferView": vu, "componentType": 5126, "count": len(pos), "type": "VEC2"},
        {"bufferView": vi, "componentType": 5123, "count": 3 * len(tris), "type": "SCALAR"},
    ],
    "bufferViews": views,
    "buffers": [{"byteLength": len(bin_)}],
}
j = json.dumps(doc, separators=(",", ":")).encode()
j += b" " * (-len(j) % 4)
out = (struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(j) + 8 + len(bin_))
       + struct.pack("<II", len(j), 0x4E4F534A) + j + struct.pack("<II", len(bin_), 0x004E4942) + bytes(bin_))
(here / "spot.glb").write_bytes(out)
print(f"spot.glb: {len(pos)} vertices, {len(tris)} triangles, {len(out)} bytes", file=sys.stderr)
