"""USD stages through spectralmark.usd: a stage of two meshes (fandisk, and spot with most of
its triangles paired into quads), UVs and a textured material, as a .usda file and as a .usdz
package, marked and read back with the key alone after usd-core exports the output to .usda;
every attribute but points identical; the package's other members byte-identical; and every
form of path that leaves the asset refused before the file it names is opened."""

import os
import stat
import subprocess
import sys
import threading
import zipfile

import numpy as np
import pytest

if os.environ.get("SM_EXPECT_USD"):  # .ci/python-tests.sh installs it: fail, never skip
    import pxr  # noqa: F401
else:
    pxr = pytest.importorskip("pxr", reason="usd-core is not installed (pip install usd-core)")
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt  # noqa: E402

import spectralmark as sm  # noqa: E402
from spectralmark import usd  # noqa: E402
from conftest import mesh_path, read_obj  # noqa: E402

KEY, PAYLOAD = "usd key", "5a17c0ffee20"  # the defaults: key-only detection, 48 bits
PNG = bytes.fromhex("89504e470d0a1a0a") + b"not really a picture, but bytes to keep" * 3


def quads(tris):
    """Pairs triangles sharing an edge into quads, greedily: (counts, indices) of a mesh with
    both quads and triangles on the same surface."""
    edge_owner, used, faces = {}, np.zeros(len(tris), bool), []
    for t, (a, b, c) in enumerate(tris):
        for u, v in ((a, b), (b, c), (c, a)):
            edge_owner[(u, v)] = t
    for t, (a, b, c) in enumerate(tris):
        if used[t]:
            continue
        used[t] = True
        for u, v, w in ((a, b, c), (b, c, a), (c, a, b)):
            o = edge_owner.get((v, u))
            if o is not None and not used[o]:
                x = [k for k in tris[o] if k != u and k != v][0]
                used[o] = True
                faces.append([w, u, x, v])  # w u (shared edge u-v) x v
                break
        else:
            faces.append([a, b, c])
    return np.array([len(f) for f in faces]), np.concatenate(faces)


@pytest.fixture(scope="module")
def meshes():
    part = read_obj(mesh_path("fandisk.obj"))
    spot_v, spot_t = read_obj(mesh_path("spot.obj"))
    counts, indices = quads(spot_t)
    assert (counts == 4).sum() > 1000 and (counts == 3).sum() > 0
    return part, (spot_v, counts, indices)


def define_part(stage, part):
    v, t = part
    m = UsdGeom.Mesh.Define(stage, "/World/Part")
    m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(v.astype(np.float32)))
    m.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(t), 3, np.int32)))
    m.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(t.reshape(-1).astype(np.int32)))
    m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    st = UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                              UsdGeom.Tokens.vertex)
    st.Set(Vt.Vec2fArray.FromNumpy((v[:, :2] * 3.0).astype(np.float32)))
    return m


def write_scene(path, meshes, part_here=True, sublayers=(), looks_here=True):
    """The scene: /World (rotated, translated) with /World/Part (moved and scaled; defined here or its
    transform an over on a sublayer's mesh) and /World/Spot (quads and triangles, faceVarying
    indexed UVs, a variant set "finish"), the material /World/Looks/Clay bound to both."""
    part, (sv, counts, indices) = meshes
    stage = Usd.Stage.CreateNew(str(path))
    stage.GetRootLayer().subLayerPaths = list(sublayers)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    world = UsdGeom.Xform.Define(stage, "/World")
    world.AddRotateYOp().Set(30.0)
    world.AddTranslateOp().Set(Gf.Vec3d(1.0, -2.0, 0.5))
    b = define_part(stage, part) if part_here else UsdGeom.Mesh(stage.OverridePrim("/World/Part"))
    b.AddTranslateOp().Set(Gf.Vec3d(-1.0, -6.0, 0.0))
    b.AddScaleOp().Set(Gf.Vec3f(0.4, 0.4, 0.4))  # about spot's size, beside it
    spot = UsdGeom.Mesh.Define(stage, "/World/Spot")
    spot.AddTranslateOp().Set(Gf.Vec3d(3.0, 0.0, 0.0))
    spot.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(sv.astype(np.float32)))
    spot.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
    spot.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32)))
    st = UsdGeom.PrimvarsAPI(spot).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                 UsdGeom.Tokens.faceVarying)
    st.Set(Vt.Vec2fArray.FromNumpy(np.linspace(0, 1, 2 * 64, dtype=np.float32).reshape(64, 2)))
    st.SetIndices(Vt.IntArray.FromNumpy((np.arange(indices.size) % 64).astype(np.int32)))
    vs = spot.GetPrim().GetVariantSets().AddVariantSet("finish")
    for name, colour in (("matte", (0.8, 0.7, 0.6)), ("gloss", (0.2, 0.3, 0.9))):
        vs.AddVariant(name)
        vs.SetVariantSelection(name)
        with vs.GetVariantEditContext():
            spot.CreateDisplayColorAttr([Gf.Vec3f(*colour)])
    vs.SetVariantSelection("matte")
    if looks_here:
        define_looks(stage)
    mat = UsdShade.Material(stage.OverridePrim("/World/Looks/Clay"))
    for prim in (b.GetPrim(), spot.GetPrim()):
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)
    stage.GetRootLayer().Save()


def define_looks(stage):
    mat = UsdShade.Material.Define(stage, "/World/Looks/Clay")
    surf = UsdShade.Shader.Define(stage, "/World/Looks/Clay/Surface")
    surf.CreateIdAttr("UsdPreviewSurface")
    surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.7)
    tex = UsdShade.Shader.Define(stage, "/World/Looks/Clay/Tex")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath("textures/clay.png"))
    reader = UsdShade.Shader.Define(stage, "/World/Looks/Clay/St")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        tex.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")


def norm(v):
    """A value in a form == compares exactly (arrays by dtype, shape and bytes)."""
    if isinstance(v, (str, bytes, int, float, bool)) or v is None:
        return v
    if isinstance(v, Sdf.AssetPath):
        # as authored, not resolved (the resolved path names the file itself); a flattened
        # package's paths are anchored to it ("/tmp/.../marked.usdz[textures/clay.png]"):
        # their member name
        return ("asset", v.path.rsplit("[", 1)[-1].rstrip("]") if v.path.endswith("]") else v.path)
    try:
        a = np.array(v)
        if a.dtype != object:
            return (a.dtype.str, a.shape, a.tobytes())
    except Exception:
        pass
    return repr(v)


def everything(stage, finish=None):
    """Every attribute of every prim (value at the default time and time samples), every
    relationship's targets, and every prim's type and applied schemas; with ``finish`` the
    variant selection of /World/Spot switched first."""
    if finish:  # in the session layer: the file's layers, shared in memory, stay as they are
        stage.SetEditTarget(stage.GetSessionLayer())
        stage.GetPrimAtPath("/World/Spot").GetVariantSet("finish").SetVariantSelection(finish)
    out = {}
    for prim in stage.TraverseAll():
        p = str(prim.GetPath())
        out[p] = (prim.GetTypeName(), tuple(prim.GetAppliedSchemas()), prim.GetSpecifier())
        for a in prim.GetAttributes():
            out[p + "." + a.GetName()] = (str(a.GetTypeName()), norm(a.Get()),
                                          tuple(a.GetTimeSamples()))
        for r in prim.GetRelationships():
            out[p + "." + r.GetName()] = tuple(str(t) for t in r.GetTargets())
    return out


def check_same_but_points(before, after):
    assert before.keys() == after.keys()
    pts = [k for k in before if k.endswith(".points")]
    assert sorted(pts) == ["/World/Part.points", "/World/Spot.points"]
    differ = [k for k in before if before[k] != after[k]]
    assert sorted(differ) == sorted(pts), differ
    assert len(before) > 40


def world_points(stage):
    out = []
    for path in ("/World/Part", "/World/Spot"):
        prim = stage.GetPrimAtPath(path)
        m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
        p = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), dtype=np.float64)
        out.append(p @ m[:3, :3] + m[3, :3])
    return out


def roundtrip(path, tmp_path):
    """The file as usd-core exports it to .usda and reads it back: a layer as it is, a
    package's stage flattened into one layer (its selected variants baked in)."""
    rt = tmp_path / ("rt-" + os.path.basename(path) + ".usda")
    if str(path).endswith(".usdz"):
        assert Usd.Stage.Open(str(path)).Export(str(rt))
    else:
        assert Sdf.Layer.FindOrOpen(str(path)).Export(str(rt))
    return rt


def test_usda_stage_marked_read_back_after_export(tmp_path, meshes):
    src, out = tmp_path / "scene.usda", tmp_path / "marked.usda"
    write_scene(src, meshes)
    r = usd.embed_file(str(src), str(out), KEY, PAYLOAD)
    assert r.meshes == ("/World/Part", "/World/Spot")
    assert r.vertices == 6475 + 2930 and 0 < r.moved <= r.vertices
    assert r.readback.found and r.readback.payload == PAYLOAD and r.layers == ("scene.usda",)

    rt = roundtrip(out, tmp_path)
    d = usd.detect_file(str(rt), KEY)
    assert d.found and d.payload == PAYLOAD and d.bit_errors(PAYLOAD) == 0
    # the same reading as the package's own detect on the world-space points and triangles
    # this test computes itself (its quads fanned w-u-x, w-x-v)
    part, (_, counts, indices) = meshes
    quad_tris, at = [], 0
    for c in counts:
        f = indices[at:at + c]
        quad_tris += [(f[0], f[k], f[k + 1]) for k in range(1, c - 1)]
        at += c
    faces = np.concatenate([part[1], np.array(quad_tris) + len(part[0])])
    mine = sm.detect(np.concatenate(world_points(Usd.Stage.Open(str(rt)))), faces, KEY)
    assert mine.found and mine.payload == PAYLOAD and mine.readings == d.readings
    assert mine.p_false == d.p_false and d.p_false < 1e-4

    a, b = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(rt))
    check_same_but_points(everything(a), everything(b))
    gloss = everything(a, "gloss")
    check_same_but_points(gloss, everything(b, "gloss"))
    assert gloss["/World/Spot.primvars:displayColor"] != everything(
        Usd.Stage.Open(str(src)))["/World/Spot.primvars:displayColor"]
    # the points moved a little, in world space, and only where the embedding moved them
    for p, q in zip(world_points(Usd.Stage.Open(str(src))), world_points(Usd.Stage.Open(str(rt)))):
        assert p.shape == q.shape
        extent = np.linalg.norm(p.max(0) - p.min(0))
        assert 0 < np.abs(q - p).max() < 0.01 * extent
    # the unmarked scene is not found
    clean = usd.detect_file(str(src), KEY)
    assert not clean.found


def write_package(path, files):
    """A .usdz by usd-core's own writer: the files in this order (the first is the root)."""
    w = Sdf.ZipFileWriter.CreateNew(str(path))
    for disk, name in files:
        w.AddFile(str(disk), name)
    assert w.Save()


def members(path):
    with zipfile.ZipFile(path) as z:
        return [(i.filename, z.read(i), i) for i in z.infolist()]


def test_usdz_marked_members_kept_read_back_after_export(tmp_path, meshes):
    d = tmp_path / "pkg"
    (d / "textures").mkdir(parents=True)
    (d / "textures" / "clay.png").write_bytes(PNG)
    geom = Usd.Stage.CreateNew(str(d / "geom.usdc"))
    define_part(geom, meshes[0])
    geom.GetRootLayer().Save()
    looks = Usd.Stage.CreateNew(str(d / "looks.usda"))
    define_looks(looks)
    looks.GetRootLayer().Save()
    write_scene(d / "scene.usda", meshes, part_here=False, looks_here=False,
                sublayers=["./looks.usda", "./geom.usdc"])
    src, out = tmp_path / "scene.usdz", tmp_path / "marked.usdz"
    write_package(src, [(d / "scene.usda", "scene.usda"), (d / "geom.usdc", "geom.usdc"),
                        (d / "looks.usda", "looks.usda"),
                        (d / "textures" / "clay.png", "textures/clay.png")])

    r = usd.embed_file(str(src), str(out), KEY, PAYLOAD)
    assert r.layers == ("geom.usdc", "scene.usda") and r.readback.payload == PAYLOAD

    before, after = members(src), members(out)
    assert [m[0] for m in after] == [m[0] for m in before]
    kept = {name for name, data, _ in before} - {"geom.usdc", "scene.usda"}
    assert kept == {"looks.usda", "textures/clay.png"}
    for (name, data, old), (_, data2, info) in zip(before, after):
        assert info.compress_type == zipfile.ZIP_STORED
        assert local_data_offset(out, info) % 64 == 0, name  # the USDZ alignment
        assert info.date_time == old.date_time, name  # each member's date kept
        if name in kept:
            assert data2 == data, name
        else:
            assert data2 != data, name
    # the same input and key give the same bytes
    again = tmp_path / "again.usdz"
    usd.embed_file(str(src), str(again), KEY, PAYLOAD)
    assert again.read_bytes() == out.read_bytes()
    # geom.usdc is still a crate file; scene.usda still text
    assert dict((n, d) for n, d, _ in after)["geom.usdc"][:8] == b"PXR-USDC"
    assert dict((n, d) for n, d, _ in after)["scene.usda"].startswith(b"#usda")

    assert usd.detect_file(str(out), KEY).payload == PAYLOAD
    rt = roundtrip(out, tmp_path)
    found = usd.detect_file(str(rt), KEY)
    assert found.found and found.payload == PAYLOAD
    a = everything(Usd.Stage.Open(str(src)))
    check_same_but_points(a, everything(Usd.Stage.Open(str(out))))
    check_same_but_points(a, everything(Usd.Stage.Open(str(rt))))
    # the unselected variant is kept in the package
    gloss = everything(Usd.Stage.Open(str(src)), "gloss")
    check_same_but_points(gloss, everything(Usd.Stage.Open(str(out)), "gloss"))
    assert gloss["/World/Spot.primvars:displayColor"] != a["/World/Spot.primvars:displayColor"]


def local_data_offset(path, info):
    with open(path, "rb") as f:
        f.seek(info.header_offset)
        h = f.read(30)
    n, e = int.from_bytes(h[26:28], "little"), int.from_bytes(h[28:30], "little")
    return info.header_offset + 30 + n + e


# ---------------------------------------------------------------------------------------------
# files from strangers

def small_layer(path, sublayer=None, reference=None, payload=None, clip=None):
    """A layer with one small mesh (a tetrahedron) and optionally a sublayer, a reference, a
    payload or a value clip, added through Sdf alone: a stage would open what they name."""
    stage = Usd.Stage.CreateNew(str(path))
    m = UsdGeom.Mesh.Define(stage, "/M")
    m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)])
    m.CreateFaceVertexCountsAttr([3, 3, 3, 3])
    m.CreateFaceVertexIndicesAttr([0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3])
    assert stage.GetRootLayer().Save()
    del stage, m
    layer = Sdf.Layer.FindOrOpen(str(path))
    if sublayer is not None:
        layer.subLayerPaths.append(sublayer)
    if reference is not None:
        Sdf.CreatePrimInLayer(layer, "/R").referenceList.Prepend(Sdf.Reference(reference))
    if payload is not None:
        Sdf.CreatePrimInLayer(layer, "/P").payloadList.Prepend(Sdf.Payload(payload))
    if clip is not None:
        layer.GetPrimAtPath("/M").SetInfo("clips", {"default": {
            "assetPaths": Sdf.AssetPathArray([Sdf.AssetPath(clip)]), "primPath": "/M",
            "active": Vt.Vec2dArray([Gf.Vec2d(0, 0)])}})
    assert layer.Save()


@pytest.fixture
def outside(tmp_path):
    """A FIFO outside the asset's directory: opening it for reading would block the call, so
    a call that returns has not opened it."""
    fifo = tmp_path / "outside.usda"
    os.mkfifo(fifo)
    (tmp_path / "asset").mkdir()
    return fifo


def refused_without_opening(fn, form, *args):
    """Runs fn(*args) in a thread: it must raise UnsafeAssetPathError naming exactly ``form``,
    and return at once (a call that opened the FIFO would still be blocked)."""
    box = {}

    def run():
        try:
            fn(*args)
            box["result"] = "no error"
        except BaseException as e:  # noqa: BLE001 - reported below
            box["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(20)
    assert not t.is_alive(), f"{form!r}: the call blocked: it opened the file outside"
    e = box.get("error")
    assert isinstance(e, usd.UnsafeAssetPathError), box
    assert e.path == form
    msg = str(e)
    # the path as written, and nothing else of the file system: no directory, no size
    rest = msg.replace(repr(form), "")
    assert repr(form) in msg and "outside" not in rest and "/" not in rest, msg
    return e


ESCAPES = ["../outside.usda", "..%2Foutside.usda", "%2e%2e/outside.usda", "..\\outside.usda",
           "sub/../../outside.usda"]


@pytest.mark.parametrize("form", ESCAPES + ["ABSOLUTE", "file:ABSOLUTE", "link.usda",
                                            "linkdir/outside.usda"])
@pytest.mark.parametrize("arc", ["sublayer", "reference", "payload", "clip"])
def test_escaping_asset_path_refused_before_reading(tmp_path, outside, form, arc):
    asset = tmp_path / "asset"
    form = form.replace("ABSOLUTE", str(outside))
    if form == "link.usda":
        os.symlink(outside, asset / "link.usda")
    if form == "linkdir/outside.usda":
        os.symlink(tmp_path, asset / "linkdir")
    small_layer(asset / "scene.usda", **{arc: form})
    refused_without_opening(usd.detect_file, form, str(asset / "scene.usda"), KEY)
    out = asset / "out.usda"
    refused_without_opening(usd.embed_file, form, str(asset / "scene.usda"), str(out), KEY, "c0de")
    assert not out.exists() and sorted(os.listdir(asset)) == sorted(
        ["scene.usda"] + [p for p in ("link.usda", "linkdir") if p in form])


def zip_with(path, names, symlink=None):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        for n in names:
            z.writestr(n, "#usda 1.0\n")
        if symlink:
            info = zipfile.ZipInfo(symlink)
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            z.writestr(info, "../outside.usda")


@pytest.mark.parametrize("member", ["../outside.usda", "/abs/outside.usda", "a\\..\\..\\x.usda",
                                    "%2e%2e/outside.usda", "C:/outside.usda", "SYMLINK"])
def test_escaping_usdz_member_refused(tmp_path, member):
    p = tmp_path / "evil.usdz"
    if member == "SYMLINK":
        member = "link.usda"
        zip_with(p, ["scene.usda"], symlink=member)
    else:
        zip_with(p, ["scene.usda", member])
    with pytest.raises(usd.UnsafeAssetPathError) as e:
        usd.detect_file(str(p), KEY)
    assert e.value.path == member
    out = tmp_path / "out.usdz"
    with pytest.raises(usd.UnsafeAssetPathError):
        usd.embed_file(str(p), str(out), KEY, "c0de")
    assert not out.exists()


def test_usdz_layer_naming_outside_the_package_refused(tmp_path, outside):
    asset = tmp_path / "asset"
    small_layer(asset / "scene.usda", sublayer="./beside.usda")
    small_layer(asset / "beside.usda")  # in the directory, but not in the package
    write_package(asset / "p.usdz", [(asset / "scene.usda", "scene.usda")])
    with pytest.raises(usd.UnsafeAssetPathError, match="no such member"):
        usd.detect_file(str(asset / "p.usdz"), KEY)
    small_layer(asset / "scene2.usda", sublayer="../outside.usda")
    write_package(asset / "q.usdz", [(asset / "scene2.usda", "scene.usda")])
    refused_without_opening(usd.detect_file, "../outside.usda", str(asset / "q.usdz"), KEY)


def test_cli_exit_codes_and_words(tmp_path, outside):
    asset = tmp_path / "asset"
    small_layer(asset / "scene.usda", sublayer="../outside.usda")
    run = [sys.executable, "-m", "spectralmark.usd"]
    p = subprocess.run(run + ["detect", str(asset / "scene.usda"), "--key", "k"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 3, p
    assert p.stderr.strip() == ("spectralmark-usd: error: asset path '../outside.usda' refused: "
                                "'..' segments are not followed")
    assert p.stdout == ""
    p = subprocess.run(run + ["embed", "x.usda", "--key", "k"], capture_output=True, text=True)
    assert p.returncode == 2 and "OUT" in p.stderr
    h = subprocess.run(run + ["--help"], capture_output=True, text=True)
    assert h.returncode == 0 and "exit codes" in h.stdout and "5 no watermark" in h.stdout
    script = os.path.join(os.path.dirname(sys.executable), "spectralmark-usd")
    if os.environ.get("SM_EXPECT_BUNDLED") or os.path.exists(script):  # the installed package
        h2 = subprocess.run([script, "--help"], capture_output=True, text=True)
        assert h2.returncode == 0 and h2.stdout == h.stdout


def test_animated_points_refused_nothing_written(tmp_path):
    src = tmp_path / "anim.usda"
    small_layer(src)
    stage = Usd.Stage.Open(str(src))
    UsdGeom.Mesh(stage.GetPrimAtPath("/M")).GetPointsAttr().Set(
        [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 2)], 1.0)
    stage.GetRootLayer().Save()
    out = tmp_path / "out.usda"
    with pytest.raises(usd.UsdFileError, match="time-sampled"):
        usd.embed_file(str(src), str(out), KEY, "c0de")
    assert not out.exists()


def test_points_in_a_sublayer_of_a_plain_file_refused(tmp_path):
    small_layer(tmp_path / "geom.usda")
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    stage.GetRootLayer().subLayerPaths.append("./geom.usda")
    stage.GetRootLayer().Save()
    out = tmp_path / "out.usda"
    with pytest.raises(usd.UsdFileError, match="authored in 'geom.usda'"):
        usd.embed_file(str(tmp_path / "scene.usda"), str(out), KEY, "c0de")
    assert not out.exists()


def test_bad_input_and_output_named_nothing_written(tmp_path):
    src = tmp_path / "scene.usda"
    small_layer(src)
    with pytest.raises(usd.OutputError, match="no such directory"):
        usd.embed_file(str(src), str(tmp_path / "nodir" / "o.usda"), KEY, "c0de")
    with pytest.raises(ValueError, match="o.usdz: a plain USD file is written as .usd, .usda or .usdc$"):
        usd.embed_file(str(src), str(tmp_path / "o.usdz"), KEY, "c0de")
    with pytest.raises(ValueError, match="96 bits: the library's defaults carry 1 to 64"):
        usd.embed_file(str(src), str(tmp_path / "o.usda"), KEY, "c0de" * 6)
    (tmp_path / "fake.usda").write_text("hello\n")
    with pytest.raises(usd.UsdFileError, match="^fake.usda: not a USD layer usd-core can read$"):
        usd.detect_file(str(tmp_path / "fake.usda"), KEY)
    with pytest.raises(usd.UsdFileError, match="not a USD file"):
        usd.detect_file(str(mesh_path("spot.obj")), KEY)
    with pytest.raises(FileNotFoundError):
        usd.detect_file(str(tmp_path / "absent.usda"), KEY)
    assert sorted(os.listdir(tmp_path)) == ["fake.usda", "scene.usda"]
    run = [sys.executable, "-m", "spectralmark.usd", "embed", str(src)]
    p = subprocess.run(run + [str(tmp_path / "nodir" / "o.usda"), "--key", "k", "--payload", "c0de"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "no such directory to write into" in p.stderr


@pytest.mark.parametrize("crate", [True, False])
def test_dot_usd_keeps_its_format_and_a_new_file_gets_the_usual_permissions(tmp_path, meshes, crate):
    sv, counts, indices = meshes[1]
    layer = tmp_path / ("spot.usdc" if crate else "spot.usda")
    stage = Usd.Stage.CreateNew(str(layer))
    m = UsdGeom.Mesh.Define(stage, "/Spot")
    m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(sv.astype(np.float32)))
    m.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
    m.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32)))
    stage.GetRootLayer().Save()
    del stage, m
    src, out = tmp_path / "spot.usd", tmp_path / "marked.usd"
    src.write_bytes(layer.read_bytes())
    usd.embed_file(str(src), str(out), KEY, "c0de")
    assert out.read_bytes()[:8] == (b"PXR-USDC" if crate else b"#usda 1.")
    assert usd.detect_file(str(out), KEY).payload == "c0de"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask


def test_usdz_whose_entries_disagree_with_its_directory_refused(tmp_path):
    """usd-core reads a package's entry headers, Python's zipfile its central directory: a
    package that names one member twice over, differently, is refused."""
    p = tmp_path / "two-faced.usdz"
    zip_with(p, ["scene.usda", "other.usda"])
    data = bytearray(p.read_bytes())
    at = data.index(b"other.usda", 30)  # the second entry's own header, not the directory's
    data[at:at + 10] = b"x/../a.usd"
    p.write_bytes(bytes(data))
    with pytest.raises(usd.UsdFileError, match="entries and its central directory disagree"):
        usd.detect_file(str(p), KEY)
