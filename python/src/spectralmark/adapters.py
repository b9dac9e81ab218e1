"""Adapters for trimesh and pymeshlab objects (each imported only when its functions are used).

trimesh::

    marked = embed_trimesh(mesh, b"key", "c0ffee0123456789")     # a copy, mesh untouched
    detect_trimesh(marked, b"key", bits=64).payload

pymeshlab, as a MeshLab filter would (the current mesh of the MeshSet, in place)::

    ms = pymeshlab.MeshSet(); ms.load_new_mesh("bunny.obj")
    embed_meshset(ms, b"key", "c0ffee0123456789")
    ms.save_current_mesh("bunny-marked.obj")
    detect_meshset(ms, b"key", bits=64)

Keyword parameters are those of :func:`spectralmark.embed` / :func:`spectralmark.detect`:
``bits`` is the payload's length, and parameters need a named ``method``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional

import numpy as np

from ._core import Detection, EmbedReport, Key, Payload, detect, embed_with_report

if TYPE_CHECKING:  # pragma: no cover
    import pymeshlab
    import trimesh

__all__ = ["embed_trimesh", "detect_trimesh", "embed_meshset", "detect_meshset",
           "embed_pymeshlab_mesh", "detect_pymeshlab_mesh"]

# Per-vertex scalar attributes through which positions (and the original normals) enter
# pymeshlab's own muparser filters; pymeshlab has no call to remove them, so they stay on the
# mesh (MeshLab's savers do not write custom attributes unless asked to).
_ATTR = "spectralmark_"


def embed_trimesh(mesh: "trimesh.Trimesh", key: Key, payload: Payload,
                  **params: Any) -> "trimesh.Trimesh":
    """A watermarked copy of a :class:`trimesh.Trimesh`.

    The copy keeps the input's faces, visual (vertex/face colours, UV and material), metadata
    and vertex order; only ``vertices`` move (cached normals are recomputed from them by
    trimesh). ``mesh`` itself is not modified.
    """
    import trimesh  # noqa: F401  (imported only when used)

    result = embed_with_report(mesh.vertices.view(np.ndarray), mesh.faces.view(np.ndarray), key,
                               payload, **params)
    out = mesh.copy()
    out.vertices = result.vertices
    return out


def detect_trimesh(mesh: "trimesh.Trimesh", key: Key, bits: Optional[int] = None,
                   **params: Any) -> Detection:
    """Blind detection on a :class:`trimesh.Trimesh` (see :func:`spectralmark.detect`: with
    only the key, the library's defaults are read, ``bits`` their payload's length if known;
    a named ``method``, with its parameters, reads exactly that)."""
    return detect(mesh.vertices.view(np.ndarray), mesh.faces.view(np.ndarray), key, bits=bits,
                  **params)


def _pml_arrays(mesh: "pymeshlab.Mesh"):
    if not mesh.is_compact():
        mesh.compact()
    return mesh.vertex_matrix(), mesh.face_matrix()


def _add_attributes(mesh: "pymeshlab.Mesh", kind: str, values: np.ndarray) -> list:
    """Adds the 3 columns of ``values`` as per-vertex custom scalar attributes and returns
    their names: ``spectralmark_<kind>x`` etc., or with a numeric suffix when the mesh already
    has them from an earlier call (pymeshlab can neither overwrite nor remove them)."""
    import pymeshlab

    for suffix in [""] + [f"_{i}" for i in range(2, 10000)]:
        names = [f"{_ATTR}{kind}{axis}{suffix}" for axis in "xyz"]
        try:
            for name, k in zip(names, range(3)):
                mesh.add_vertex_custom_scalar_attribute(np.ascontiguousarray(values[:, k]),
                                                        name)
            return names
        except pymeshlab.PyMeshLabException:
            if name != names[0]:  # a partial set: should not happen, but be explicit
                raise
    raise RuntimeError("no free custom attribute name")


def embed_meshset(ms: "pymeshlab.MeshSet", key: Key, payload: Payload,
                  keep_normals: bool = True, mesh_id: Optional[int] = None,
                  **params: Any) -> EmbedReport:
    """Watermarks the current mesh of a :class:`pymeshlab.MeshSet` in place, in one call, as a
    MeshLab filter would (``mesh_id``: make that mesh current first).

    The new positions enter through pymeshlab's own ``compute_coord_by_function`` filter
    (reading them from per-vertex custom scalar attributes ``spectralmark_x/y/z``, which stay
    on the mesh: pymeshlab cannot remove them, and MeshLab's savers do not write them unless
    asked to; a second embedding adds ``spectralmark_x_2`` etc.), so the
    mesh keeps its id, label, transform, connectivity, vertex and face colours, wedge and
    vertex texture coordinates, textures, selection, quality and custom attributes. With
    ``keep_normals`` (the default) the original per-vertex normals are put back afterwards
    (through ``spectralmark_nx/ny/nz``), where MeshLab would recompute them from the moved
    vertices. Returns the :class:`~spectralmark.EmbedReport`.

    pymeshlab may merge or drop (unreferenced) vertices when it loads a file: embed and detect
    both through pymeshlab (or both through the same loader).
    """
    if mesh_id is not None:
        ms.set_current_mesh(mesh_id)
    mesh = ms.current_mesh()
    vertices, faces = _pml_arrays(mesh)
    result = embed_with_report(vertices, faces, key, payload, **params)
    marked = result.vertices
    normals = mesh.vertex_normal_matrix() if keep_normals else None
    names = _add_attributes(mesh, "", marked)
    ms.compute_coord_by_function(x=names[0], y=names[1], z=names[2], onselected=False)
    if normals is not None and normals.shape == marked.shape:
        names = _add_attributes(mesh, "n", normals)
        ms.compute_normal_by_function_per_vertex(x=names[0], y=names[1], z=names[2],
                                                 onselected=False)
    return result.report


def embed_pymeshlab_mesh(mesh: "pymeshlab.Mesh", key: Key, payload: Payload,
                         **params: Any) -> "pymeshlab.Mesh":
    """A new, watermarked :class:`pymeshlab.Mesh` built from a standalone one (not in a
    MeshSet): moved vertices, same faces, and the vertex normals, face normals, vertex and
    face colours, vertex and wedge texture coordinates and quality of ``mesh`` when present
    (through the ``pymeshlab.Mesh`` constructor, which may still recompute some vertex
    normals; textures and custom attributes are not carried over: use :func:`embed_meshset`
    to keep everything)."""
    import pymeshlab

    vertices, faces = _pml_arrays(mesh)
    marked = embed_with_report(vertices, faces, key, payload, **params).vertices
    kw: dict = {"v_normals_matrix": mesh.vertex_normal_matrix(),
                "f_normals_matrix": mesh.face_normal_matrix()}
    if mesh.has_vertex_color():
        kw["v_color_matrix"] = mesh.vertex_color_matrix()
    if mesh.has_face_color():
        kw["f_color_matrix"] = mesh.face_color_matrix()
    if mesh.has_vertex_tex_coord():
        kw["v_tex_coords_matrix"] = mesh.vertex_tex_coord_matrix()
    if mesh.has_wedge_tex_coord():
        kw["w_tex_coords_matrix"] = mesh.wedge_tex_coord_matrix()
    if mesh.has_vertex_scalar():
        kw["v_scalar_array"] = mesh.vertex_scalar_array()
    if mesh.has_face_scalar():
        kw["f_scalar_array"] = mesh.face_scalar_array()
    return pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(marked, dtype=np.float64),
                          face_matrix=faces, **kw)


def detect_pymeshlab_mesh(mesh: "pymeshlab.Mesh", key: Key, bits: Optional[int] = None,
                          **params: Any) -> Detection:
    """Blind detection on a :class:`pymeshlab.Mesh` (compacted first if needed)."""
    vertices, faces = _pml_arrays(mesh)
    return detect(vertices, faces, key, bits=bits, **params)


def detect_meshset(ms: "pymeshlab.MeshSet", key: Key, bits: Optional[int] = None,
                   mesh_id: Optional[int] = None, **params: Any) -> Detection:
    """Blind detection on the current mesh of ``ms`` (or the mesh with id ``mesh_id``)."""
    mesh = ms.current_mesh() if mesh_id is None else ms.mesh(mesh_id)
    return detect_pymeshlab_mesh(mesh, key, bits=bits, **params)
