#!/usr/bin/env python3
"""Binary PLY helpers for the MeshLab plugin's test (plugins/meshlab/test.sh); stdlib only.

  ply_tool.py make IN.obj OUT.ply         OBJ positions and triangles -> binary PLY with
                                          per-vertex colour, quality and texture coordinates
                                          and per-face colour, all derived from the index
  ply_tool.py tiny OUT.ply                a tetrahedron (too small for any watermark)
  ply_tool.py compare INPUT REF MARKED    REF: INPUT through MeshLab without the embed filter;
                                          MARKED: with it. Checks every property but x, y, z
                                          and every face is byte-identical between REF and
                                          MARKED, that REF kept INPUT's attributes, and that
                                          the positions moved (but only slightly)

Why: MeshLab 2020.09's OBJ importer aborts on the shared OBJ files (an assertion in vcglib's
import_obj.h) while binary PLY loads and saves fine, and PLY carries every attribute the
filter must keep.
"""
import math
import struct
import sys

TYPES = {"char": "b", "uchar": "B", "int8": "b", "uint8": "B", "short": "h", "ushort": "H",
         "int16": "h", "uint16": "H", "int": "i", "uint": "I", "int32": "i", "uint32": "I",
         "float": "f", "float32": "f", "double": "d", "float64": "d"}


def read_obj(path):
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            t = line.split()
            if not t:
                continue
            if t[0] == "v":
                v.append(tuple(float(x) for x in t[1:4]))
            elif t[0] == "f":
                idx = [int(x.split("/")[0]) - 1 for x in t[1:]]
                for k in range(1, len(idx) - 1):  # fan, as the library reads polygons
                    f.append((idx[0], idx[k], idx[k + 1]))
    return v, f


def attributes(i):
    """Deterministic per-vertex colour, quality and texture coordinate of vertex i."""
    return ((i * 37) % 256, (i * 101) % 256, (i * 7) % 256, 255, float(i % 1000) / 7.0,
            (i % 317) / 317.0, (i % 211) / 211.0)


def write_ply(path, v, f, with_attributes=True):
    head = ["ply", "format binary_little_endian 1.0", f"element vertex {len(v)}",
            "property float x", "property float y", "property float z"]
    if with_attributes:
        head += ["property uchar red", "property uchar green", "property uchar blue",
                 "property uchar alpha", "property float quality", "property float texture_u",
                 "property float texture_v"]
    head += [f"element face {len(f)}", "property list uchar int vertex_indices"]
    if with_attributes:
        head += ["property uchar red", "property uchar green", "property uchar blue",
                 "property uchar alpha"]
    head.append("end_header")
    out = bytearray(("\n".join(head) + "\n").encode("ascii"))
    for i, p in enumerate(v):
        out += struct.pack("<3f", *p)
        if with_attributes:
            out += struct.pack("<4B3f", *attributes(i))
    for j, t in enumerate(f):
        out += struct.pack("<B3i", 3, *t)
        if with_attributes:
            out += struct.pack("<4B", (j * 13) % 256, (j * 29) % 256, (j * 53) % 256, 255)
    with open(path, "wb") as fh:
        fh.write(out)


def read_ply(path):
    """Binary little-endian PLY: {element: (properties, rows)}, each row a dict of raw bytes
    per property (lists as their whole bytes), in file order."""
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    elements = []
    for line in data[:end].decode("ascii").splitlines():
        t = line.split()
        if t[0] == "format" and t[1] != "binary_little_endian":
            raise SystemExit(f"{path}: {t[1]}, expected binary_little_endian")
        if t[0] == "element":
            elements.append((t[1], int(t[2]), []))
        elif t[0] == "property":
            elements[-1][2].append(t[1:])
    pos, out = end, {}
    for name, count, props in elements:
        rows = []
        for _ in range(count):
            row = {}
            for p in props:
                if p[0] == "list":
                    n_fmt, i_fmt = TYPES[p[1]], TYPES[p[2]]
                    (n,) = struct.unpack_from("<" + n_fmt, data, pos)
                    size = struct.calcsize(n_fmt) + n * struct.calcsize(i_fmt)
                    row[p[3]] = data[pos:pos + size]
                else:
                    size = struct.calcsize(TYPES[p[0]])
                    row[p[1]] = data[pos:pos + size]
                pos += size
            rows.append(row)
        out[name] = ([p[-1] for p in props], rows)
    if pos != len(data):
        raise SystemExit(f"{path}: {len(data) - pos} trailing bytes")
    return out


def value(raw, fmt):
    return struct.unpack("<" + fmt, raw)[0]


def compare(input_path, ref_path, marked_path):
    inp, ref, marked = read_ply(input_path), read_ply(ref_path), read_ply(marked_path)
    rv, mv = ref["vertex"], marked["vertex"]
    rf, mf = ref["face"], marked["face"]
    assert rv[0] == mv[0] and rf[0] == mf[0], f"properties differ: {rv[0]} / {mv[0]}"
    assert len(rv[1]) == len(mv[1]) == len(inp["vertex"][1]), "vertex counts differ"
    assert len(rf[1]) == len(mf[1]) == len(inp["face"][1]), "face counts differ"
    kept = [p for p in rv[0] if p not in ("x", "y", "z")]
    # The reference kept the input's attributes, so the comparison below is about them.
    for need in ("red", "green", "blue", "alpha", "quality", "texture_u", "texture_v"):
        assert need in kept, f"MeshLab did not save vertex property {need}: {rv[0]}"
    for i in range(0, len(rv[1]), 997):
        r, g, b, a, q, u, v = attributes(i)
        row = rv[1][i]
        assert (value(row["red"], "B"), value(row["green"], "B"), value(row["blue"], "B")) == (r, g, b)
        assert value(row["quality"], "f") == struct.unpack("<f", struct.pack("<f", q))[0]
        assert value(row["texture_u"], "f") == struct.unpack("<f", struct.pack("<f", u))[0]
    # Selection (vcg's SELECTED bit, 0x20, in the saved vertex flags): the test selects the
    # vertices with x > 0 before embedding; the reference must show that selection.
    assert "flags" in kept, f"MeshLab did not save vertex flags: {rv[0]}"
    selected = sum(value(r["flags"], "i") & 0x20 != 0 for r in rv[1])
    expect = sum(value(r["x"], "f") > 0 for r in inp["vertex"][1])
    assert selected == expect, f"{selected} vertices selected in the reference, {expect} have x > 0"
    changed = [p for p in kept if any(a[p] != b[p] for a, b in zip(rv[1], mv[1]))]
    assert not changed, f"the embed filter changed vertex properties {changed}"
    assert rf[1] == mf[1], "the embed filter changed faces (indices or face attributes)"
    moved, largest = 0, 0.0
    for a, b in zip(rv[1], mv[1]):
        pa = [value(a[c], "f") for c in "xyz"]
        pb = [value(b[c], "f") for c in "xyz"]
        d = math.dist(pa, pb)
        moved += d > 0
        largest = max(largest, d)
    lo = [min(value(r[c], "f") for r in rv[1]) for c in "xyz"]
    hi = [max(value(r[c], "f") for r in rv[1]) for c in "xyz"]
    diag = math.dist(lo, hi)
    assert moved > len(rv[1]) // 10, f"only {moved} vertices moved"
    assert largest < 0.01 * diag, f"a vertex moved {largest}, over 1 % of the diagonal {diag}"
    print(f"compare: {len(kept)} vertex properties {kept} and {len(rf[1])} faces ({rf[0]}) "
          f"byte-identical ({selected} selected); {moved} / {len(rv[1])} vertices moved, at most "
          f"{largest / diag:.2e} of the bounding-box diagonal")


def main(argv):
    if argv[:1] == ["make"] and len(argv) == 3:
        v, f = read_obj(argv[1])
        write_ply(argv[2], v, f)
    elif argv[:1] == ["tiny"] and len(argv) == 2:
        write_ply(argv[1], [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)],
                  [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)])
    elif argv[:1] == ["compare"] and len(argv) == 4:
        compare(*argv[1:])
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
