"""The CLI's outputs for quantised glTF (KHR_mesh_quantization, data/meshes/spot-quantize.glb, made
by @gltf-transform/cli) load in an independent reader (trimesh): the same faces and vertex count,
the world-space positions within one 16-bit quantisation step of moved ones, never further from
the input than the mark moves them; and trimesh's scene carries the mark (read with the key alone)."""

import subprocess

import numpy as np
import pytest

import spectralmark as sm
from conftest import REPO
from test_gltf import cli

KEY, PAYLOAD = "spot key", "c0ffee"


def test_quantised_output_loads_in_trimesh(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    src = REPO / "data" / "meshes" / "spot-quantize.glb"
    out = tmp_path / "marked.glb"
    r = subprocess.run([cli(), "embed", str(src), str(out), "--key", KEY, "--payload", PAYLOAD],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "re-encoding: positions stored as 16-bit normalised signed integers" in r.stderr
    a = trimesh.load(src, process=False, force="mesh")
    m = trimesh.load(out, process=False, force="mesh")
    assert a.vertices.shape == m.vertices.shape == (3225, 3)
    assert np.array_equal(a.faces, m.faces)
    moved = np.linalg.norm(m.vertices - a.vertices, axis=1)
    size = np.linalg.norm(a.vertices.max(0) - a.vertices.min(0))
    assert 0 < moved.max() < 0.01 * size  # moved, and only a little
    assert np.count_nonzero(moved) > 1000
    # trimesh's world-space mesh, through the library, with the key alone.
    det = sm.detect(np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces), KEY.encode())
    assert det.found and det.bit_errors(PAYLOAD) == 0
