"""Shared fixtures: the bundled meshes of data/meshes (inside the repository), read by a tiny OBJ
parser, and the parameters that keep the suite fast (16 bits over 24 patches)."""

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
MESHES = Path(os.environ.get("SM_MESH_DIR", REPO / "data" / "meshes"))
FAST = {"method": "spectral", "patches": 24}  # the paper's method, named: parameters need one
BITS = 16
KEY = b"python tests key"
PAYLOAD = "a5c3"  # 16 bits


def read_obj(path):
    """(float64 (n,3) vertices, int64 (m,3) triangles) of an OBJ file; polygons fanned."""
    verts, tris = [], []
    with open(path) as f:
        for line in f:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                verts.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                idx = [int(p.split("/")[0]) for p in parts[1:]]
                idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                for k in range(1, len(idx) - 1):
                    tris.append((idx[0], idx[k], idx[k + 1]))
    return np.array(verts, dtype=np.float64), np.array(tris, dtype=np.int64)


def mesh_path(name):
    p = MESHES / name
    if not p.is_file():
        pytest.fail(f"test mesh {p} not found (data/meshes, or SM_MESH_DIR)")
    return p


@pytest.fixture(scope="session")
def rocker():
    return read_obj(mesh_path("rocker-arm.obj"))


@pytest.fixture(scope="session")
def spot():
    return read_obj(mesh_path("spot.obj"))


@pytest.fixture(scope="session")
def marked_rocker(rocker):
    import spectralmark as sm

    v, f = rocker
    return sm.embed_with_report(v, f, KEY, PAYLOAD, **FAST)
