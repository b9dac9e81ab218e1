"""Round trips through trimesh and pymeshlab objects, keeping their other attributes."""

import numpy as np
import pytest

import spectralmark as sm
from conftest import BITS, FAST, KEY, PAYLOAD, mesh_path
from spectralmark import adapters


def test_adapters_import_lazily():
    import subprocess
    import sys

    code = ("import sys, spectralmark.adapters; "
            "assert 'trimesh' not in sys.modules and 'pymeshlab' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_trimesh_roundtrip_keeps_visual_and_metadata():
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.load(mesh_path("rocker-arm.obj"), force="mesh")
    rng = np.random.default_rng(1)
    colours = rng.integers(0, 255, size=(len(mesh.vertices), 4), dtype=np.uint8)
    mesh.visual.vertex_colors = colours
    mesh.metadata["asset"] = "rocker"
    before = mesh.vertices.copy()

    marked = adapters.embed_trimesh(mesh, KEY, PAYLOAD, **FAST)
    assert isinstance(marked, trimesh.Trimesh) and marked is not mesh
    assert np.array_equal(mesh.vertices, before)  # the input is untouched
    assert np.array_equal(marked.faces, mesh.faces)
    assert not np.array_equal(marked.vertices, before)
    assert np.array_equal(marked.visual.vertex_colors, colours)
    assert marked.metadata["asset"] == "rocker"
    d = adapters.detect_trimesh(marked, KEY, bits=BITS, **FAST)
    assert d.bit_errors(PAYLOAD) == 0


def test_trimesh_textured():
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.load(mesh_path("spot.obj"), force="mesh")
    uv = getattr(mesh.visual, "uv", None)
    marked = adapters.embed_trimesh(mesh, KEY, PAYLOAD, **FAST)
    if uv is not None:
        assert np.array_equal(marked.visual.uv, uv)
    assert adapters.detect_trimesh(marked, KEY, bits=BITS, **FAST).bit_errors(PAYLOAD) == 0


def _meshset(name):
    pymeshlab = pytest.importorskip("pymeshlab")
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(mesh_path(name)))
    return pymeshlab, ms


def test_meshset_in_place_keeps_attributes():
    pymeshlab, ms = _meshset("spot.obj")
    ms.compute_color_random_per_face()
    ms.compute_color_perlin_noise_per_vertex()
    m = ms.current_mesh()
    mesh_id, label = ms.current_mesh_id(), m.label()
    v0, f0 = m.vertex_matrix().copy(), m.face_matrix().copy()
    vn0, wtc0 = m.vertex_normal_matrix().copy(), m.wedge_tex_coord_matrix().copy()
    vc0, fc0 = m.vertex_color_matrix().copy(), m.face_color_matrix().copy()
    assert m.has_wedge_tex_coord() and m.has_face_color() and m.has_vertex_color()

    report = adapters.embed_meshset(ms, KEY, PAYLOAD, **FAST)
    assert report.bits == BITS and report.min_margin > 1
    assert ms.mesh_number() == 1 and ms.current_mesh_id() == mesh_id
    m = ms.current_mesh()
    assert m.label() == label
    assert np.array_equal(m.face_matrix(), f0)
    assert not np.array_equal(m.vertex_matrix(), v0)
    assert np.array_equal(m.vertex_normal_matrix(), vn0)
    assert np.array_equal(m.wedge_tex_coord_matrix(), wtc0)
    assert np.array_equal(m.vertex_color_matrix(), vc0)
    assert np.array_equal(m.face_color_matrix(), fc0)
    # exactly the numpy result: pymeshlab stores doubles
    ref = sm.embed(v0, f0, KEY, PAYLOAD, **FAST)
    assert np.array_equal(m.vertex_matrix(), ref)
    d = adapters.detect_meshset(ms, KEY, bits=BITS, **FAST)
    assert d.bit_errors(PAYLOAD) == 0

    # survives a save and reload through pymeshlab
    import tempfile, os
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "marked.ply")
        ms.save_current_mesh(path)
        ms2 = pymeshlab.MeshSet()
        ms2.load_new_mesh(path)
        assert adapters.detect_meshset(ms2, KEY, bits=BITS, **FAST).bit_errors(PAYLOAD) == 0


def test_meshset_mesh_id_and_second_embedding():
    pymeshlab, ms = _meshset("spot.obj")
    ms.load_new_mesh(str(mesh_path("rocker-arm.obj")))  # now current: id 1
    adapters.embed_meshset(ms, KEY, PAYLOAD, mesh_id=0, **FAST)
    assert ms.current_mesh_id() == 0
    assert adapters.detect_meshset(ms, KEY, bits=BITS, **FAST).bit_errors(PAYLOAD) == 0
    # embedding again reuses the helper attributes
    adapters.embed_meshset(ms, b"other", "ffff", **FAST)
    assert adapters.detect_meshset(ms, b"other", bits=BITS, **FAST).payload == "ffff"


def test_standalone_pymeshlab_mesh():
    pymeshlab, ms = _meshset("spot.obj")
    m = ms.current_mesh()
    marked = adapters.embed_pymeshlab_mesh(m, KEY, PAYLOAD, **FAST)
    assert isinstance(marked, pymeshlab.Mesh)
    assert np.array_equal(marked.face_matrix(), m.face_matrix())
    assert np.array_equal(marked.wedge_tex_coord_matrix(), m.wedge_tex_coord_matrix())
    assert np.array_equal(marked.face_color_matrix(), m.face_color_matrix())
    d = adapters.detect_pymeshlab_mesh(marked, KEY, bits=BITS, **FAST)
    assert d.bit_errors(PAYLOAD) == 0


def test_meshset_errors():
    pymeshlab = pytest.importorskip("pymeshlab")
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.random.default_rng(0).random((50, 3))))  # a point cloud
    with pytest.raises(sm.EmptyMeshError):
        adapters.embed_meshset(ms, KEY, PAYLOAD, **FAST)
