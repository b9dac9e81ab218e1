"""USD stages (``.usd``, ``.usda``, ``.usdc``, ``.usdz``) over usd-core (``pxr``)::

    from spectralmark import usd
    res = usd.embed_file("shot.usda", "shot-marked.usda", "key", "5a17c0ffee20")
    usd.detect_file("shot-marked.usda", "key").payload        # '5a17c0ffee20'

or from a shell: ``spectralmark-usd embed IN OUT --key K --payload HEX`` /
``spectralmark-usd detect IN --key K`` (also ``python -m spectralmark.usd``).

What is read: every ``UsdGeomMesh`` of the composed stage (active prims, instance proxies
included; any purpose or visibility), its ``points`` in world space (the prim's
``ComputeLocalToWorldTransform`` at the default time) and its faces fan-triangulated from
``faceVertexCounts``/``faceVertexIndices`` for the analysis only (faces listed in
``holeIndices`` and faces of fewer than 3 vertices left out; a ``leftHanded`` mesh or a
mirroring transform has its triangles turned so that they face outwards as displayed). All
meshes are one object, as the groups of an OBJ file are: their points one after the other in
traversal order (the library welds exactly coincident points and moves them together). A
``points`` value that several prims share (instancing, or two references to one mesh) is
analysed once, in the world frame of the first prim that shows it.

What is written: only the ``points`` values, each in the layer and at the spec where its
strongest opinion at the default time is authored, in its mesh's local frame (the inverse
world transform; refused when singular) as ``float3``; a point the embedding did not move
keeps its exact value. Every other prim, attribute, relationship, metadata, variant (the
unselected ones too, whose points stay as they are) and layer is kept as usd-core reads and
writes it (a rewritten ``.usda`` is written by usd-core's own writer, so its comments and
formatting are usd-core's, not the original's). The output is written to a temporary file
beside it and renamed into place only when complete: an error leaves no output.

- A plain file (``.usd``/``.usda``/``.usdc``) is written in the format of the output's
  extension (``.usd``: the input's, text or crate); points must be
  authored in that file (points authored in a sublayer or referenced file are refused: mark
  that file, or package the stage as ``.usdz``). A file whose stage names other files is
  written only into the input's directory, where those relative paths still resolve.
- A ``.usdz`` package is rewritten member for member in the same order: the layers whose
  points changed rewritten in their own format, every other member (textures, other layers)
  byte-identical, each member's data 64-byte aligned and stored, as the USDZ specification
  requires (usd-core's ``Sdf.ZipFileWriter``).
- Time-sampled ``points``, ``faceVertexCounts`` or ``faceVertexIndices`` (animated meshes)
  are refused by :func:`embed_file` (marking the default value alone would leave every frame
  unmarked). :func:`detect_file` reads the default value, else the earliest sample.
- Before the output is written the mark is read back from the stored ``float3`` points in
  world space as :func:`detect_file` will read it (with the key alone when the library chose
  the method, else with the embedding's parameters); if it does not read back exactly,
  :class:`ReadBackError` and nothing is written.

Files from strangers: every sublayer, reference, payload and value-clip path of every layer,
and every member of a package, must resolve inside the file's directory or package; the
rules are in :mod:`spectralmark._usdpaths` and docs/usd.md. A path that breaks them raises
:class:`UnsafeAssetPathError` before the file it names is opened.

Requires ``usd-core`` (``pip install usd-core``); importing this module without it raises
``ImportError`` saying so.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

try:
    from pxr import Sdf, Tf, Usd, UsdGeom, Vt
except ImportError as e:  # pragma: no cover - exercised only without usd-core
    raise ImportError("spectralmark.usd needs usd-core: pip install usd-core") from e

from . import errors as _errors
from ._core import (MAX_DEFAULT_PAYLOAD_BITS, Detection, EmbedReport, detect, embed_with_report,
                    payload_bits)
from ._usdpaths import (UnsafeAssetPathError, package_members, resolve_in_directory,
                        resolve_in_package)

__all__ = ["embed_file", "detect_file", "load_meshes", "UsdFileError", "UnsafeAssetPathError",
           "ReadBackError", "OutputError", "UsdEmbedResult", "main"]

_DEFAULT = Usd.TimeCode.Default()
_EXTENSIONS = (".usd", ".usda", ".usdc", ".usdz")


class UsdFileError(ValueError):
    """The stage cannot be marked or read as asked (no mesh, inconsistent topology, animated
    points, points authored outside the file, an unreadable layer)."""


class OutputError(OSError):
    """The output cannot be written where asked."""


class ReadBackError(RuntimeError):
    """The mark did not read back from the points as they would be stored (``float3``, in
    each mesh's local frame), as :func:`detect_file` would read it (with the key alone when the
    library chose the method): nothing was written."""


# --------------------------------------------------------------------------------------------
# where the layers are: a plain file and the files it names, or a package and its members


class _Asset:
    """The file given and the rule its layers' paths are checked against."""

    def __init__(self, path: str) -> None:
        self.path = os.path.abspath(path)
        if not os.path.isfile(self.path):
            raise FileNotFoundError(f"{path}: no such file")
        if os.path.splitext(self.path)[1].lower() not in _EXTENSIONS:
            raise UsdFileError(f"{path}: not a USD file (.usd, .usda, .usdc or .usdz)")
        self.dir = os.path.realpath(os.path.dirname(self.path))
        self.package = self.path.lower().endswith(".usdz")
        self.members: Dict[str, zipfile.ZipInfo] = {}
        self.order: List[str] = []
        if self.package:
            infos = package_members(self.path)
            self.members = {i.filename: i for i in infos}
            self.order = [i.filename for i in infos]
            # usd-core reads the entries' own headers, Python's zipfile the central directory:
            # a package on which the two disagree is refused
            try:
                seen_by_usd = [n for n in Sdf.ZipFile.Open(self.path).GetFileNames()
                               if not n.endswith("/")]  # directory entries hold nothing
            except Tf.ErrorException:
                seen_by_usd = None
            if seen_by_usd != self.order:
                raise UsdFileError(f"{os.path.basename(path)}: the package's entries and its "
                                   "central directory disagree (not a USDZ usd-core reads as "
                                   "listed)")
            root = self.order[0]
            if os.path.splitext(root)[1].lower() not in (".usd", ".usda", ".usdc"):
                raise UsdFileError(f"{os.path.basename(path)}: the package's first member "
                                   f"{root!r} is not a USD layer")
        # identifier of every layer checked, -> member name (package) or absolute path (file)
        self.checked: Dict[str, str] = {}
        # the layers checked, held open so that the stage composes exactly these (the
        # registry gives an open layer back) and nothing read again from disk
        self.layers: List["Sdf.Layer"] = []

    def root_identifier(self) -> str:
        return self.path

    def identifier(self, where: str) -> str:
        """The layer identifier usd-core gives the layer at ``where`` (member or path)."""
        if self.package:
            return self.path if where == self.order[0] else f"{self.path}[{where}]"
        return where

    def resolve(self, asset_path: str, anchor: str) -> str:
        if self.package:
            return resolve_in_package(asset_path, anchor, self.members)
        return resolve_in_directory(asset_path, os.path.dirname(anchor), self.dir)

    def relative(self, where: str) -> str:
        """How to name a layer in a message: its member name, or its path from the file's
        directory."""
        if self.package:
            return where
        return os.path.relpath(where, os.path.dirname(self.path))


def _layer_key(identifier: str) -> str:
    """One name per layer whatever route reached it: a package member's identifier as
    usd-core writes it, a file's real path."""
    return identifier if identifier.endswith("]") else os.path.realpath(identifier)


def _clip_paths(layer: "Sdf.Layer") -> List[str]:
    """The asset paths of the value clips authored in ``layer`` (clips are layers the stage
    opens)."""
    found: List[str] = []

    def visit(path):
        if not path.IsPrimPath() and not path.IsPrimVariantSelectionPath():
            return
        spec = layer.GetPrimAtPath(path)
        if spec is None or not spec.HasInfo("clips"):
            return
        for clip_set in dict(spec.GetInfo("clips")).values():
            clip_set = dict(clip_set)
            for a in clip_set.get("assetPaths", []) or []:
                found.append(a.path if hasattr(a, "path") else str(a))
            for k in ("manifestAssetPath",):
                a = clip_set.get(k)
                if a is not None:
                    found.append(a.path if hasattr(a, "path") else str(a))
            t = clip_set.get("templateAssetPath")
            if t:
                found.append(str(t).replace("#", "0"))

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return [p for p in found if p]


def _check_layers(asset: _Asset) -> None:
    """Opens the file's layers one by one, from the root, each only after the path that names
    it has been checked (the policy of :mod:`spectralmark._usdpaths`)."""
    start = asset.order[0] if asset.package else asset.path
    if asset.package:  # the first member is also reachable by its own name
        asset.checked[f"{asset.path}[{start}]"] = start
    todo = [start]
    while todo:
        where = todo.pop()
        ident = asset.identifier(where)
        if _layer_key(ident) in asset.checked:
            continue
        layer = Sdf.Layer.Find(ident)
        if layer is not None and layer.dirty:
            raise UsdFileError(f"{asset.relative(where)} is open in this process with unsaved "
                               "changes: save it first (the file is what is read)")
        try:
            layer = Sdf.Layer.FindOrOpen(ident)
        except Tf.ErrorException:
            layer = None
        if layer is None:
            raise UsdFileError(f"{asset.relative(where)}: not a USD layer usd-core can read")
        asset.checked[_layer_key(ident)] = where
        asset.layers.append(layer)
        names = list(layer.GetCompositionAssetDependencies()) + _clip_paths(layer)
        for name in names:
            if not name:
                continue
            target = asset.resolve(name, where)
            if not asset.package and target.lower().endswith(".usdz"):
                raise UnsafeAssetPathError(name, "packages referenced from a plain file are "
                                                 "not followed")
            todo.append(target)


def _open_stage(asset: _Asset) -> "Usd.Stage":
    _check_layers(asset)
    try:
        stage = Usd.Stage.Open(asset.root_identifier(), Usd.Stage.LoadAll)
    except Tf.ErrorException:
        stage = None
    if stage is None:
        raise UsdFileError(f"{os.path.basename(asset.path)}: usd-core cannot open the stage")
    session = stage.GetSessionLayer()
    for layer in stage.GetUsedLayers():
        if layer == session or layer.anonymous:
            continue
        if _layer_key(layer.identifier) not in asset.checked:
            # usd-core found a layer by a route the check did not take (a search path): keep
            # nothing of it
            raise UnsafeAssetPathError(layer.identifier.rsplit("/", 1)[-1],
                                       "the stage opened a layer outside the checked set")
    return stage


# --------------------------------------------------------------------------------------------
# the meshes


@dataclass
class _Mesh:
    prim_path: str
    points: np.ndarray       # (n, 3) float32, the local values as stored
    world: np.ndarray        # (n, 3) float64
    triangles: np.ndarray    # (m, 3) int64, local indices
    linear: np.ndarray       # (3, 3) row-vector linear part of local-to-world
    translation: np.ndarray  # (3,)
    layer: Optional[str]     # identifier of the layer of the strongest default opinion
    spec_path: Optional[str]


def _matrix(prim) -> Tuple[np.ndarray, np.ndarray]:
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(_DEFAULT), dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise UsdFileError(f"{prim.GetPath()}: its world transform is not finite")
    return m[:3, :3].copy(), m[3, :3].copy()


def _value(attr, for_embed: bool):
    if attr.GetNumTimeSamples() > 0:
        if for_embed:
            raise UsdFileError(f"{attr.GetPath()} is time-sampled ({attr.GetNumTimeSamples()} "
                               "samples): animated meshes are not marked (every frame would "
                               "need the mark)")
        v = attr.Get(_DEFAULT)
        return v if v is not None else attr.Get(Usd.TimeCode.EarliestTime())
    return attr.Get(_DEFAULT)


def _fan(counts: np.ndarray, indices: np.ndarray, holes: np.ndarray, n: int, where: str) -> np.ndarray:
    if counts.size and counts.min() < 0:
        raise UsdFileError(f"{where}: a negative faceVertexCounts entry")
    if int(counts.sum()) != indices.size:
        raise UsdFileError(f"{where}: faceVertexCounts add up to {int(counts.sum())}, "
                           f"faceVertexIndices has {indices.size}")
    if indices.size and (indices.min() < 0 or indices.max() >= n):
        raise UsdFileError(f"{where}: a faceVertexIndices entry outside its {n} points")
    starts = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)
    keep = counts >= 3
    if holes.size:
        if holes.min() < 0 or holes.max() >= counts.size:
            raise UsdFileError(f"{where}: a holeIndices entry outside its {counts.size} faces")
        keep[holes] = False
    per = np.where(keep, counts - 2, 0).astype(np.int64)
    total = int(per.sum())
    face = np.repeat(np.arange(counts.size, dtype=np.int64), per)
    first = np.concatenate(([0], np.cumsum(per)[:-1])).astype(np.int64)
    k = np.arange(total, dtype=np.int64) - np.repeat(first, per) + 1
    base = starts[face]
    return np.stack([indices[base], indices[base + k], indices[base + k + 1]], axis=1)


def _strongest_spec(attr):
    for spec in attr.GetPropertyStack(_DEFAULT):
        if spec.HasDefaultValue():
            return spec
    return None


def load_meshes(stage: "Usd.Stage", for_embed: bool = False) -> List[_Mesh]:
    """The stage's meshes as the analysis sees them (see the module's text), in traversal
    order; a points value shown by several prims once."""
    meshes: List[_Mesh] = []
    seen = set()
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        where = str(prim.GetPath())
        pattr = mesh.GetPointsAttr()
        pts = _value(pattr, for_embed)
        counts = _value(mesh.GetFaceVertexCountsAttr(), for_embed)
        indices = _value(mesh.GetFaceVertexIndicesAttr(), for_embed)
        if pts is None or len(pts) == 0 or counts is None or indices is None:
            continue  # no geometry here
        spec = _strongest_spec(pattr)
        if spec is not None:
            ident = (_layer_key(spec.layer.identifier), str(spec.path))
        else:  # points from value clips (detection only): one per prim
            ident = (None, where)
        if ident in seen:
            continue
        seen.add(ident)
        points = np.array(pts, dtype=np.float32).reshape(-1, 3)
        tris = _fan(np.array(counts, dtype=np.int64).reshape(-1),
                    np.array(indices, dtype=np.int64).reshape(-1),
                    np.array(mesh.GetHoleIndicesAttr().Get(_DEFAULT) or [], dtype=np.int64),
                    points.shape[0], where)
        linear, translation = _matrix(prim)
        flip = np.linalg.det(linear) < 0
        if mesh.GetOrientationAttr().Get(_DEFAULT) == UsdGeom.Tokens.leftHanded:
            flip = not flip
        if flip:
            tris = tris[:, [0, 2, 1]]
        world = points.astype(np.float64) @ linear + translation
        meshes.append(_Mesh(where, points, world, tris, linear, translation,
                            ident[0], ident[1] if spec is not None else None))
    if not meshes:
        raise UsdFileError("the stage has no UsdGeomMesh with points and faces")
    return meshes


def _object(meshes: Sequence[_Mesh]) -> Tuple[np.ndarray, np.ndarray]:
    """All meshes as one object: points one after the other, faces offset."""
    verts = np.concatenate([m.world for m in meshes])
    faces, at = [], 0
    for m in meshes:
        faces.append(m.triangles + at)
        at += m.points.shape[0]
    f = np.concatenate(faces) if faces else np.zeros((0, 3), dtype=np.int64)
    if verts.shape[0] >= 2 ** 32:
        raise UsdFileError(f"{verts.shape[0]} points: more than the library's 32-bit indices")
    return verts, f.astype(np.uint32)


# --------------------------------------------------------------------------------------------
# writing


def _tmp_beside(target: str, suffix: str) -> str:
    d = os.path.dirname(os.path.abspath(target))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(target) + ".sm-tmp-",
                               suffix=suffix, dir=d)
    os.close(fd)
    return tmp


def _export(layer: "Sdf.Layer", path: str, fmt: str) -> None:
    args = {"format": fmt} if path.lower().endswith(".usd") else {}
    if not layer.Export(path, "", args):
        raise OSError(f"{path}: usd-core could not write the layer")


def _layer_copy(ident: str, edits: List[Tuple[str, np.ndarray]]) -> Tuple["Sdf.Layer", str]:
    """An anonymous copy of the layer ``ident`` with the points of ``edits`` (spec path,
    float32 values) replaced; the input's layer itself is left as it is. Returns the copy and
    the source's format id (``usda`` / ``usdc``)."""
    src = Sdf.Layer.FindOrOpen(ident)
    fmt = src.GetFileFormat().formatId
    if fmt == "usd":  # a .usd is text or crate: keep the one it is
        fmt = str(Sdf.UsdFileFormat.GetUnderlyingFormatForLayer(src))
    if fmt not in ("usda", "usdc"):
        raise UsdFileError(f"a layer in format {fmt!r}: only usda and usdc layers are rewritten")
    copy = Sdf.Layer.CreateAnonymous("sm." + fmt)
    copy.TransferContent(src)
    for spec_path, values in edits:
        spec = copy.GetAttributeAtPath(spec_path)
        if spec is None:
            raise UsdFileError(f"{spec_path}: not found in its layer's copy")
        spec.default = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(values, dtype=np.float32))
    return copy, fmt


def _replace(tmp: str, output: str) -> None:
    """Renames the complete ``tmp`` over ``output``, with the replaced file's permissions, or
    for a new file those of any new file (0666 less the umask: not the temporary's 0600)."""
    try:
        mode = os.stat(output).st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    os.chmod(tmp, mode)
    os.replace(tmp, output)


def _write_plain(asset: _Asset, output: str, by_layer: Dict[str, List[Tuple[str, np.ndarray]]]) -> List[str]:
    (_, edits), = by_layer.items()
    copy, fmt = _layer_copy(asset.path, edits)
    ext = os.path.splitext(output)[1].lower()
    if ext not in (".usd", ".usda", ".usdc"):
        raise UsdFileError(f"{output}: a plain USD file is written as .usd, .usda or .usdc")
    tmp = _tmp_beside(output, ext)
    try:
        _export(copy, tmp, fmt)
        _replace(tmp, output)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return [os.path.basename(asset.path)]


def _write_package(asset: _Asset, output: str, by_layer: Dict[str, List[Tuple[str, np.ndarray]]]) -> List[str]:
    if not output.lower().endswith(".usdz"):
        raise UsdFileError(f"{output}: a .usdz package is written as a .usdz")
    changed = {asset.checked[key]: key for key in by_layer}
    work = tempfile.mkdtemp(prefix=".sm-usdz-", dir=os.path.dirname(os.path.abspath(output)))
    tmp = _tmp_beside(output, ".usdz")
    try:
        with zipfile.ZipFile(asset.path) as z:
            files = []
            for i, name in enumerate(asset.order):
                disk = os.path.join(work, str(i), os.path.basename(name))
                os.makedirs(os.path.dirname(disk))
                if name in changed:
                    copy, fmt = _layer_copy(f"{asset.path}[{name}]", by_layer[changed[name]])
                    _export(copy, disk, fmt)
                else:
                    with z.open(asset.members[name]) as src, open(disk, "wb") as dst:
                        shutil.copyfileobj(src, dst)
                # the member's own date: usd-core's writer takes it from the file, and the same
                # input must give the same bytes
                when = time.mktime(tuple(asset.members[name].date_time) + (0, 0, -1))
                os.utime(disk, (when, when))
                files.append((disk, name))
        os.unlink(tmp)  # the writer creates its file itself
        writer = Sdf.ZipFileWriter.CreateNew(tmp)
        for disk, name in files:
            if not writer.AddFile(disk, name):
                raise OSError(f"{output}: usd-core could not add {name!r} to the package")
        if not writer.Save():
            raise OSError(f"{output}: usd-core could not write the package")
        _replace(tmp, output)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return sorted(changed)


# --------------------------------------------------------------------------------------------
# the API


@dataclass(frozen=True, eq=False)
class UsdEmbedResult:
    """What :func:`embed_file` did."""

    output: str
    method: str
    """The method that embedded (the library's choice without ``method=``)."""
    params: Dict[str, Any]
    """Every parameter used: ``detect_file(out, key, **params)`` reads it as a named method."""
    report: EmbedReport
    meshes: Tuple[str, ...]
    """Prim paths of the meshes analysed, in order."""
    vertices: int
    """Points analysed (all meshes)."""
    moved: int
    """Points whose stored value changed."""
    layers: Tuple[str, ...]
    """The layers rewritten: the file itself, or the package's member names."""
    readback: Detection
    """The mark as read back from the stored points before writing."""
    kept: int = 0
    """A package's members written byte for byte as they were."""
    msdm2: Optional[float] = None
    strength: Optional[float] = None


def embed_file(input: str, output: str, key: Any, payload: Any, *, method: Optional[str] = None,
               max_msdm2: Optional[float] = None, **params: Any) -> UsdEmbedResult:
    """Embeds ``payload`` into every mesh of the USD file ``input`` (one object) with ``key``
    and writes ``output`` (same kind: a plain file in its format, a ``.usdz`` as a package);
    ``output`` may be ``input``. ``key``, ``payload``, ``method``, ``max_msdm2`` and
    ``**params`` mean what they mean for :func:`spectralmark.embed`; without ``method`` and
    parameters the library chooses and :func:`detect_file` needs only the key.

    Raises :class:`UnsafeAssetPathError` (a path leaving the asset), :class:`UsdFileError`
    (nothing to mark, or not as asked), :class:`ReadBackError`, the library's
    :class:`spectralmark.SpectralmarkError` subclasses (e.g. ``CapacityError``), ``OSError``;
    on any of them no output is written."""
    asset = _Asset(input)
    out_dir = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(out_dir):
        raise OutputError(f"{output}: no such directory to write into")
    want_ext = (".usdz",) if asset.package else (".usd", ".usda", ".usdc")
    if os.path.splitext(output)[1].lower() not in want_ext:
        raise ValueError(f"{output}: a {'.usdz package' if asset.package else 'plain USD file'}"
                           f" is written as {want_ext[0] if len(want_ext) == 1 else '.usd, .usda or .usdc'}")
    if method is None and not params and payload_bits(payload).size > MAX_DEFAULT_PAYLOAD_BITS:
        raise ValueError(f"a payload of {payload_bits(payload).size} bits: the library's "
                         f"defaults carry 1 to {MAX_DEFAULT_PAYLOAD_BITS} (name a method and its "
                         "bits for more)")
    stage = _open_stage(asset)
    meshes = load_meshes(stage, for_embed=True)
    writable = ({_layer_key(asset.identifier(m)) for m in asset.order} if asset.package
                else {_layer_key(asset.path)})
    for m in meshes:
        if m.layer is None or m.spec_path is None:
            raise UsdFileError(f"{m.prim_path}.points has no default value to rewrite")
        if m.layer not in writable:
            where = asset.checked.get(m.layer)
            name = asset.relative(where) if where else m.layer
            raise UsdFileError(f"{m.prim_path}.points is authored in {name!r}, not in "
                               f"{os.path.basename(asset.path)}: mark that file, or package "
                               "the stage as .usdz")
    if not asset.package and len(asset.checked) > 1:
        if os.path.realpath(os.path.dirname(os.path.abspath(output))) != asset.dir:
            raise UsdFileError(f"{os.path.basename(asset.path)} names other files by relative "
                               "paths: write the output into its directory")
    for m in meshes:
        if abs(np.linalg.det(m.linear)) == 0.0 or not np.all(np.isfinite(np.linalg.inv(m.linear))):
            raise UsdFileError(f"{m.prim_path}: its world transform is singular")

    verts, faces = _object(meshes)
    r = embed_with_report(verts, faces, key, payload, method=method, max_msdm2=max_msdm2, **params)
    moved_world = np.asarray(r.vertices, dtype=np.float64)

    by_layer: Dict[str, List[Tuple[str, np.ndarray]]] = {}
    stored_world, at, moved = [], 0, 0
    for m in meshes:
        n = m.points.shape[0]
        new = moved_world[at:at + n]
        at += n
        changed = np.any(new != m.world, axis=1)
        pts = m.points.copy()
        if changed.any():
            local = (new[changed] - m.translation) @ np.linalg.inv(m.linear)
            pts[changed] = local.astype(np.float32)
        changed = np.any(pts != m.points, axis=1)
        moved += int(changed.sum())
        stored_world.append(pts.astype(np.float64) @ m.linear + m.translation)
        if changed.any():
            by_layer.setdefault(m.layer, []).append((m.spec_path, pts))

    # the mark as a reader of the output will see it: float3 points through the transforms,
    # read as detect_file will read it (the key alone for the library's choice)
    stored = np.concatenate(stored_world)
    if method is None and not params:
        check, how = detect(stored, faces, key), "with the key alone"
    else:
        check, how = detect(stored, faces, key, **r.params), "with the embedding's parameters"
    want = payload_bits(payload)
    if not (check.bits.size == want.size and np.array_equal(check.bits, want)
            and check.verdict != "not found"):
        raise ReadBackError(f"the mark does not read back {how} from the points as they would "
                            "be stored (float3 in each mesh's frame): nothing written")
    if not by_layer:
        raise ReadBackError("the embedding moved no stored point: nothing written")
    if asset.package:
        layers = _write_package(asset, output, by_layer)
    else:
        layers = _write_plain(asset, output, by_layer)
    kept = len(asset.order) - len(layers) if asset.package else 0
    return UsdEmbedResult(output, r.method, r.params, r.report, tuple(m.prim_path for m in meshes),
                          int(verts.shape[0]), moved, tuple(layers), check, kept, r.msdm2,
                          r.strength)


def detect_file(input: str, key: Any, bits: Optional[int] = None, *, method: Optional[str] = None,
                **params: Any) -> Detection:
    """Blind detection of ``key``'s mark in the meshes of the USD file ``input`` (read as
    :func:`embed_file` reads them); arguments as for :func:`spectralmark.detect` (only the key
    for a mark of the defaults). Returns the :class:`spectralmark.Detection`. Raises as
    :func:`embed_file` does for the file."""
    asset = _Asset(input)
    stage = _open_stage(asset)
    verts, faces = _object(load_meshes(stage, for_embed=False))
    return detect(verts, faces, key, bits, method=method, **params)


# --------------------------------------------------------------------------------------------
# the command line

_EXIT_OK, _EXIT_OTHER, _EXIT_USAGE, _EXIT_INPUT, _EXIT_CAPACITY, _EXIT_NOT_FOUND = 0, 1, 2, 3, 4, 5

_HELP = """\
exit codes: 0 success (detect: this key's mark found); 1 other failure (e.g. cannot write);
2 usage (bad arguments, bad hex, unknown parameter); 3 input (unreadable or invalid file, a
path in it that leaves the asset's directory or package, animated or missing meshes);
4 capacity (the meshes cannot carry the payload, no mark within --max-msdm2, or the mark does
not read back from the stored float3 points); 5 no watermark of this key found (detect).
Nothing is written on any failure."""


def _param(text: str) -> Tuple[str, Any]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE")
    try:
        v: Any = int(value)
    except ValueError:
        try:
            v = float(value)
        except ValueError:
            v = value
    return name.replace("-", "_"), v


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="spectralmark-usd",
        description="Embed or detect a spectralmark watermark in the meshes of a USD file "
                    "(.usd, .usda, .usdc, .usdz): all UsdGeomMesh prims in world space as one "
                    "object; only their points change.",
        epilog=_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, metavar="{embed,detect}")
    e = sub.add_parser("embed", help="mark IN, write OUT (same kind of file)", epilog=_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("input", metavar="IN", help="the USD file to mark")
    e.add_argument("output", metavar="OUT",
                   help="where to write it: .usd/.usda/.usdc for a plain file (the extension "
                        "chooses the format), .usdz for a package; may be IN")
    e.add_argument("--payload", required=True, help="payload as hex, 1 to 64 bits by default")
    e.add_argument("--max-msdm2", type=float, default=None,
                   help="perceptual budget (without --method and --param)")
    d = sub.add_parser("detect", help="read KEY's mark in IN", epilog=_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    d.add_argument("input", metavar="IN", help="the USD file to read")
    d.add_argument("--bits", type=int, default=None,
                   help="carried bits of a named method's mark (not needed with the key alone)")
    for s, default in ((e, "the library chooses"),
                       (d, "every method is read, at the library's defaults")):
        s.add_argument("--key", required=True, help="the secret key (UTF-8)")
        s.add_argument("--method", default=None,
                       help=f"surface, spectral, cho-mean, cho-var, surface-sync (default: "
                            f"{default})")
        s.add_argument("--param", action="append", type=_param, default=[], metavar="NAME=VALUE",
                       help="a library parameter, e.g. patches=24 or check_bits=32 (repeatable)")
        s.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def _exit_for(e: BaseException) -> int:
    if isinstance(e, (_errors.CapacityError, _errors.PerceptualBudgetError, ReadBackError)):
        return _EXIT_CAPACITY
    if isinstance(e, (_errors.PayloadLengthError, _errors.EmptyKeyError,
                      _errors.InvalidParameterError, TypeError)):
        return _EXIT_USAGE
    if isinstance(e, (UsdFileError, UnsafeAssetPathError, FileNotFoundError, IsADirectoryError,
                      _errors.SpectralmarkError)):
        return _EXIT_INPUT
    if isinstance(e, ValueError):  # bad hex, unknown parameter or method
        return _EXIT_USAGE
    return _EXIT_OTHER


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = _parser().parse_args(argv)
    params = dict(args.param)
    try:
        if args.command == "embed":
            r = embed_file(args.input, args.output, args.key, args.payload, method=args.method,
                           max_msdm2=args.max_msdm2, **params)
            row = {"output": r.output, "method": r.method, "meshes": list(r.meshes),
                   "vertices": r.vertices, "moved": r.moved, "layers": list(r.layers),
                   "min_margin": float(r.report.min_margin), "msdm2": r.msdm2,
                   "strength": r.strength, "readback": r.readback.payload}
            if args.json:
                print(json.dumps(row))
            else:
                n = len(r.meshes)
                print(f"embedded {r.readback.payload} ({r.readback.bits.size} bits, method "
                      f"{r.method}) in {n} mesh{'es' if n != 1 else ''}, {r.vertices} points "
                      f"({r.moved} moved); read back from the stored points before writing")
                if r.output.lower().endswith(".usdz"):
                    print(f"wrote {r.output} (members rewritten: {', '.join(r.layers)}; "
                          f"{r.kept} other member{'s' if r.kept != 1 else ''} byte-identical)")
                else:
                    print(f"wrote {r.output}")
                if r.msdm2 is not None:
                    print(f"MSDM2 {r.msdm2:.4f} at strength {r.strength:.3f} of the default")
            return _EXIT_OK
        d = detect_file(args.input, args.key, args.bits, method=args.method, **params)
        if args.json:
            print(json.dumps({"verdict": d.verdict, "found": d.found, "payload": d.payload,
                              "bits": int(d.bits.size), "method": d.method,
                              "p_false": float(d.p_false), "readings": d.readings}))
        elif d.found:
            print(f"watermark found: this key's mark, method {d.method}, {d.bits.size} payload "
                  f"bits\npayload {d.payload}\np_false {d.p_false:.3g} ({d.readings} readings)")
        elif d.verdict == "unverified":
            print(f"raw mode (no check bits): {d.bits.size} bits read, unverified\n"
                  f"bits {d.payload}")
        else:
            print("no watermark of this key found")
        return _EXIT_OK if d.found else _EXIT_NOT_FOUND
    except KeyboardInterrupt:
        print("spectralmark-usd: interrupted: nothing written", file=sys.stderr)
        return 130
    except Exception as e:
        print(f"spectralmark-usd: error: {e}", file=sys.stderr)
        return _exit_for(e)


if __name__ == "__main__":
    sys.exit(main())
