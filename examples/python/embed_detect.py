#!/usr/bin/env python3
"""Embed a 64-bit payload into a mesh with the default parameters (the paper's preset), read it
back blindly with the key, and print what was read. Exits 1 if the payload does not read back.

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
    key, payload = b"example key", "5a17c0ffee2009d2"  # 64 bits as hex
    marked = sm.embed(vertices, faces, key, payload)
    found = sm.detect(marked, faces, key, bits=64)  # blind: the marked positions only
    errors = found.bit_errors(payload)
    print(f"spectralmark {sm.version()}, {path}: {len(vertices)} vertices; embedded {payload}, "
          f"read {found.payload} ({errors} bit errors), verdict {found.verdict}")
    return 0 if errors == 0 and found.payload == payload else 1


if __name__ == "__main__":
    sys.exit(main())
