#!/usr/bin/env python3
"""Writes the seed corpora of the parser targets from the bundled meshes (data/meshes): a connected piece of
each mesh (the faces around its first face, at most MAX_FACES), as OBJ (with the original
header, and for spot its texture coordinates), OFF, PLY ASCII and binary (float and double,
little and big endian) and STL ASCII and binary. Small on purpose (the whole corpus < 1 MB).

    python3 fuzz/make_seeds.py [data/meshes]
"""
import os, struct, sys

MAX_FACES = 120
here = os.path.dirname(os.path.abspath(__file__))
src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "data", "meshes")
out = os.path.join(here, "corpus")


def piece(path):
    header, vs, vts, faces = [], [], [], []
    for line in open(path):
        t = line.split()
        if not t:
            continue
        if t[0] == "#" and not vs:
            header.append(line.rstrip("\n"))
        elif t[0] == "v":
            vs.append(tuple(float(x) for x in t[1:4]))
        elif t[0] == "vt":
            vts.append(line.rstrip("\n"))
        elif t[0] == "f":
            faces.append([int(x.split("/")[0]) - 1 for x in t[1:]])
    # grow from the first face through shared vertices
    chosen, seen = [faces[0]], set(faces[0])
    for f in faces[1:]:
        if len(chosen) >= MAX_FACES:
            break
        if seen & set(f):
            chosen.append(f)
            seen |= set(f)
    order = sorted(seen)
    remap = {v: i for i, v in enumerate(order)}
    return header, [vs[v] for v in order], [[remap[v] for v in f] for f in chosen], vts[:8]


def write(target, name, data):
    d = os.path.join(out, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "seed-" + name), "wb") as fh:
        fh.write(data)


def normal(a, b, c):
    u = [b[i] - a[i] for i in range(3)]
    v = [c[i] - a[i] for i in range(3)]
    n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
    l = sum(x * x for x in n) ** 0.5 or 1.0
    return [x / l for x in n]


for fname in sorted(os.listdir(src)):
    if not fname.endswith(".obj"):
        continue
    base = fname[:-4]
    header, vs, fs, vts = piece(os.path.join(src, fname))
    obj = "\n".join(header) + "\n" + "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in vs)
    if vts:
        obj += "\n".join(vts) + "\n" + "".join("f " + " ".join(f"{i + 1}/{k % len(vts) + 1}" for k, i in enumerate(f)) + "\n" for f in fs)
    else:
        obj += "".join("f " + " ".join(str(i + 1) for i in f) + "\n" for f in fs)
    write("parse_obj", base + ".obj", obj.encode())
    off = f"OFF\n# {base}\n{len(vs)} {len(fs)} 0\n" + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in vs)
    off += "".join(f"{len(f)} " + " ".join(map(str, f)) + "\n" for f in fs)
    write("parse_off", base + ".off", off.encode())
    head = lambda fmt, ty: (f"ply\nformat {fmt} 1.0\ncomment {base}\nelement vertex {len(vs)}\n"
                            f"property {ty} x\nproperty {ty} y\nproperty {ty} z\n"
                            f"element face {len(fs)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    ply = head("ascii", "float") + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in vs).encode()
    ply += "".join(f"{len(f)} " + " ".join(map(str, f)) + "\n" for f in fs).encode()
    write("parse_ply", base + "-ascii.ply", ply)
    for fmt, e in (("binary_little_endian", "<"), ("binary_big_endian", ">")):
        for ty, c in (("float", "f"), ("double", "d")):
            b = head(fmt, ty) + b"".join(struct.pack(e + c * 3, *v) for v in vs)
            b += b"".join(struct.pack(e + "B" + "i" * len(f), len(f), *f) for f in fs)
            write("parse_ply", f"{base}-{fmt[7:]}-{ty}.ply", b)
    tris = [(f[0], f[k], f[k + 1]) for f in fs for k in range(1, len(f) - 1)]
    stl = f"solid {base}\n"
    for t in tris:
        n = normal(*[vs[i] for i in t])
        stl += f"  facet normal {n[0]!r} {n[1]!r} {n[2]!r}\n    outer loop\n"
        stl += "".join(f"      vertex {vs[i][0]!r} {vs[i][1]!r} {vs[i][2]!r}\n" for i in t)
        stl += "    endloop\n  endfacet\n"
    stl += f"endsolid {base}\n"
    write("parse_stl", base + "-ascii.stl", stl.encode())
    b = (base.encode() + b" binary").ljust(80, b" ") + struct.pack("<I", len(tris))
    for t in tris:
        b += struct.pack("<3f", *normal(*[vs[i] for i in t]))
        b += b"".join(struct.pack("<3f", *vs[i]) for i in t) + b"\0\0"
    write("parse_stl", base + "-binary.stl", b)
