#!/usr/bin/env python3
"""Watermark a mesh with the library's defaults, then with the paper's preset.

1. Defaults: embed a 48-bit payload without naming a method (the library chooses, and adds a
   32-bit check value), then read it back with only the key: the verdict, the method, the
   payload with its length, and p_false.
2. The paper's reproduction: the spectral method at the paper's preset (64 bits, raw mode),
   named on both sides; raw mode gives the bits, unverified.

Exits 1 if a payload does not read back.

    pip install ./python            # after `cargo build --release --lib --no-default-features`
    python3 examples/python/embed_detect.py [MESH.obj]     # default: the bundled bunny
"""

import os
import sys

import numpy as np

import spectralmark as sm

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def read_obj(path):
    """(n, 3) float64 vertices and (m, 3) triangles of an OBJ file (polygons fanned)."""
    vertices, faces = [], []
    with open(path) as f:
        for line in f:
            t = line.split()
            if t and t[0] == "v":
                vertices.append([float(x) for x in t[1:4]])
            elif t and t[0] == "f":
                i = [int(x.split("/")[0]) for x in t[1:]]
                i = [k - 1 if k > 0 else len(vertices) + k for k in i]
                faces += [(i[0], i[k], i[k + 1]) for k in range(1, len(i) - 1)]
    return np.array(vertices), np.array(faces)


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "data", "meshes", "bunny.obj")
    vertices, faces = read_obj(path)
    key = b"example key"
    print(f"spectralmark {sm.version()}, {path}: {len(vertices)} vertices")

    # 1. The defaults.
    payload = "5a17c0ffee20"  # 48 bits as hex
    res = sm.embed_with_report(vertices, faces, key, payload)  # sm.embed(...) for the array only
    print(f"defaults: embedded {payload} with method {res.method} (chosen by the library) in "
          f"{res.report.bits} carriers")
    found = sm.detect(res.vertices, faces, key)  # blind, with only the key
    print(f"defaults: {found.verdict}, method {found.method}, {found.bits.size} payload bits "
          f"{found.payload}, p_false {found.p_false:.1e} over {found.readings} readings")
    ok = found.found and found.payload == payload

    # 2. The paper's reproduction: name the method, and the same parameters on both sides.
    paper_payload = "5a17c0ffee2009d2"  # 64 bits
    marked = sm.embed(vertices, faces, key, paper_payload, method="spectral")
    read = sm.detect(marked, faces, key, bits=64, method="spectral")
    errors = read.bit_errors(paper_payload)
    print(f"paper (spectral preset): embedded {paper_payload}, read {read.payload} "
          f"({errors} bit errors; verdict {read.verdict}: raw mode has no check value)")
    return 0 if ok and errors == 0 else 1

if __name__ == "__main__":
    sys.exit(main())
