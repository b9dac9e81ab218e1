"""Blender add-on: embed and detect spectralmark watermarks on the active mesh object.

Properties > Object > Watermark: "Embed watermark" moves the mesh's vertices (positions only:
UV layers, vertex groups, custom normals, shape keys other than the reference one,
modifiers, materials and attributes are kept), undoable; "Detect watermark" reads the mark back with the key, optionally from
the evaluated mesh (modifiers applied). In the interface both run in a worker thread with
progress in the status bar; Esc cancels. In background mode (``blender -b``) and from scripts
(``bpy.ops.object.spectralmark_embed()``) they run to completion in the calling thread.

Defaults as the command line's: with no method the library chooses (``sm_embed_recommended``;
``sm_detect_any`` reads it back with only the key); naming a method embeds that one with 32
check bits in 64, 80 or 96 carriers and detection reads it at those carrier counts.

The library: the add-on imports the ``spectralmark`` Python package (python/ in the
repository) from its own ``vendor/`` folder, where plugins/blender/build.sh puts the package
with libspectralmark.so bundled, else from Blender's Python path (a package installed with
pip into the Python Blender runs). ``SPECTRALMARK_LIB`` overrides the library's path.
"""

bl_info = {
    "name": "spectralmark watermark",
    "author": "spectralmark",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Object > Watermark",
    "description": "Embed and detect invisible, robust watermarks in mesh objects",
    "category": "Mesh",
}

import ctypes as C
import os
import sys
import threading

import bpy
import numpy as np

_VENDOR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "vendor")

# The carrier counts of the library's defaults; a named method's payload of L bits goes in the
# smallest that holds L + 32 check bits (the CLI's carriers_for).
_CARRIERS = (64, 80, 96)
_CHECK_BITS = 32
_METHOD_SURFACE = 4  # SM_METHOD_SURFACE, the CLI's Method::RECOMMENDED
_METHOD_SPECTRAL = 0
_METHOD_SURFACE_SYNC = 5
_CANCELLED = 19  # SM_ERR_CANCELLED


def spectralmark():
    """The spectralmark package: the vendored copy first (it matches this add-on), else one on
    Blender's Python path."""
    if os.path.isdir(os.path.join(_VENDOR, "spectralmark")) and _VENDOR not in sys.path:
        sys.path.insert(0, _VENDOR)
    import spectralmark as sm  # noqa: raises ImportError with the paths tried
    return sm


class SmProgress(C.Structure):
    _fields_ = [("stage", C.c_int), ("round", C.c_uint32), ("level", C.c_uint32),
                ("done", C.c_uint64), ("total", C.c_uint64)]


SmProgressFn = C.CFUNCTYPE(C.c_int, C.c_void_p, C.POINTER(SmProgress))


def _methods():
    """(name, SmMethod value) of the library's table, in the command line's order."""
    try:
        sm = spectralmark()
        return list(sm.METHODS.items())
    except Exception:  # the library is missing: the panel says so
        return []


def _method_items(self, context):
    items = [("DEFAULT", "Default", "The library chooses the most robust method that carries "
              "the payload on this mesh (detection: every method is read)", 0)]
    for i, (name, value) in enumerate(_methods()):
        items.append((name, name, f"Only the {name} method (SmMethod {value})", i + 1))
    _method_items.cache = items  # Blender needs the strings kept alive
    return items


class SpectralMarkSettings(bpy.types.PropertyGroup):
    key: bpy.props.StringProperty(name="Key", subtype="PASSWORD",
                                  description="The secret key; detection needs the same key")
    payload: bpy.props.StringProperty(
        name="Payload", description="What to embed: hex digits (4 bits each), or text with "
        "the format Text (8 bits per byte). Up to 64 bits are read back with only the key")
    payload_format: bpy.props.EnumProperty(
        name="Format", items=[("HEX", "Hex", "Hex digits, 4 bits each"),
                              ("TEXT", "Text", "Text, 8 bits per UTF-8 byte")])
    method: bpy.props.EnumProperty(name="Method", items=_method_items)
    strength: bpy.props.FloatProperty(
        name="Strength", default=0.0, min=0.0, precision=6,
        description="0: the method's default. The spectral method's K (15) or the surface "
        "methods' margin over the object's size (surface 3.2e-5, surface-sync 3.3e-6); "
        "without a method: surface-sync's")
    use_evaluated: bpy.props.BoolProperty(
        name="Evaluated mesh", default=False,
        description="Detect on the mesh with its modifiers applied (as exported or rendered)")
    result: bpy.props.StringProperty(name="Result", default="")


# ---------------------------------------------------------------------------------------------
# mesh <-> arrays (main thread only)


def mesh_arrays(mesh):
    """(n, 3) float32 positions and (m, 3) uint32 triangles (polygons fanned by Blender's
    loop triangulation, for the analysis only)."""
    n = len(mesh.vertices)
    v = np.empty(n * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", v)
    mesh.calc_loop_triangles()
    t = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", t)
    return v.reshape(n, 3), t.astype(np.uint32).reshape(-1, 3)


def payload_bits(text, fmt):
    sm = spectralmark()
    if fmt == "TEXT":
        if not text:
            raise ValueError("empty payload: give a text")
        return sm.payload_bits(text.encode("utf-8"))
    if not text.strip():
        raise ValueError("empty payload: give hex digits, or choose the format Text")
    return sm.payload_bits(text)


def _bits_text(bits):
    if len(bits) == 0 or len(bits) % 8:
        return None
    b = np.packbits(np.asarray(bits, dtype=np.uint8)).tobytes()
    return b.decode("ascii") if all(0x20 <= c <= 0x7e for c in b) else None


# ---------------------------------------------------------------------------------------------
# the library calls (any thread: no bpy in here)


class Job:
    """One library call with progress and cancellation through SmParams.progress."""

    def __init__(self):
        self.fraction = 0.0
        self.stage = ""
        self.cancel = False
        self.result = None
        self.error = None
        self.thread = None

    def _callback(self):
        def report(_user, p):
            p = p.contents
            if p.total:
                self.fraction = float(p.done) / float(p.total)
            self.stage = ("segmenting" if p.stage == 0 else "patches") + (
                f", round {p.round}" if p.round else "")
            return 0 if self.cancel else 1
        return SmProgressFn(report)

    def _named_params(self, lib, method, bits, strength, cb):
        sm_lib = sys.modules["spectralmark._lib"]
        p = sm_lib.default_params_struct(lib)
        p.method = method
        p.bits = bits
        p.check_bits = _CHECK_BITS
        if strength:
            if method == _METHOD_SPECTRAL:
                p.strength = strength
            elif method == _METHOD_SURFACE:
                p.surface_margin = strength
            elif method == _METHOD_SURFACE_SYNC:
                p.sync_margin = strength
        p.cho_bins = max(p.cho_bins, bits)
        p.progress = C.cast(cb, C.c_void_p).value
        return p

    def embed(self, v, t, key, bits, method, strength):
        sm = spectralmark()
        if method is None:
            # sm_embed_recommended has no progress callback: no progress, and Esc can only
            # drop the result once the call returns.
            r = sm.embed_with_report(v, t, key, bits)
            return r.vertices, r.method, r.params["bits"]
        lib = sys.modules["spectralmark._lib"].load()
        carriers = next((m for m in _CARRIERS if len(bits) + _CHECK_BITS <= m),
                        len(bits) + _CHECK_BITS)
        cb = self._callback()
        p = self._named_params(lib, method, carriers, strength, cb)
        out = np.empty_like(v)
        rep = sys.modules["spectralmark._lib"].SmEmbedReport()
        kb = key.encode("utf-8")
        kbuf = C.create_string_buffer(kb, len(kb))
        bits = np.ascontiguousarray(bits, dtype=np.uint8)
        status = lib.sm_embed_f32(v.ctypes.data, v.shape[0], 12, t.ctypes.data, t.shape[0],
                                  C.addressof(kbuf), len(kb), bits.ctypes.data, bits.size,
                                  C.byref(p), out.ctypes.data, C.byref(rep))
        _raise(lib, status)
        return out, _method_name(method), carriers

    def detect(self, v, t, key, method, strength):
        sm = spectralmark()
        if method is None:
            d = sm.detect(v, t, key)
            return d.found, d.payload, d.bits, d.p_false, d.method, d.readings
        lib = sys.modules["spectralmark._lib"].load()
        cb = self._callback()
        kb = key.encode("utf-8")
        kbuf = C.create_string_buffer(kb, len(kb))
        best, readings = None, 0
        for m in _CARRIERS:
            p = self._named_params(lib, method, m, strength, cb)
            d = sys.modules["spectralmark._lib"].SmDetection()
            out = np.zeros(m, dtype=np.uint8)
            status = lib.sm_detect_verdict_f32(v.ctypes.data, v.shape[0], 12, t.ctypes.data,
                                               t.shape[0], C.addressof(kbuf), len(kb),
                                               C.byref(p), m, out.ctypes.data, None,
                                               C.byref(d))
            if status != 0:
                if readings == 0 or status == _CANCELLED:
                    _raise(lib, status)
                break  # a mesh too small for more carriers: keep the earlier reading
            readings += 1
            bits = out[:d.payload_bits]
            best = (d.verdict == 1, sm.bits_to_hex(bits), bits, d.p_false,
                    _method_name(method), readings)
            if d.verdict == 1:
                break
        return best

    def start(self, fn, *args):
        def run():
            try:
                self.result = fn(*args)
            except Exception as e:  # reported by the operator
                self.error = e
        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()


def _method_name(value):
    return next((n for n, v in _methods() if v == value), str(value))


def _raise(lib, status):
    if status != 0:
        msg = lib.sm_status_message(status)
        msg = msg.decode() if isinstance(msg, bytes) else str(msg)
        if status == _CANCELLED:
            raise InterruptedError("cancelled: the mesh is unchanged")
        raise RuntimeError(f"{msg} (status {status})")


def _method_value(settings):
    if settings.method != "DEFAULT":
        return dict(_methods())[settings.method]
    return _METHOD_SURFACE if settings.strength else None


# ---------------------------------------------------------------------------------------------
# operators


class _Modal:
    """invoke: the call in a worker thread, progress in the status bar, Esc cancels;
    execute: the call in this thread (background mode, scripts)."""

    _timer = None

    @classmethod
    def poll(cls, context):
        ob = context.active_object
        return ob is not None and ob.type == "MESH" and ob.mode == "OBJECT"

    def execute(self, context):
        try:
            work = self.prepare(context)
        except Exception as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.job = Job()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            result = work(self.job)
        except Exception as e:
            self.report({"ERROR"}, f"{self.bl_label}: {e}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        return self.finish(context, result)

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        try:
            work = self.prepare(context)
        except Exception as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.job = Job()
        self.job.start(work, self.job)
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        job = self.job
        if event.type == "ESC":
            job.cancel = True  # the library stops at its next progress report
            self._end(context)
            self.report({"WARNING"}, f"{self.bl_label}: cancelled, nothing changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if job.thread.is_alive():
            pct = int(100 * job.fraction)
            context.window_manager.progress_update(pct)
            context.workspace.status_text_set(
                f"{self.bl_label}: {job.stage or 'working'} {pct} % (Esc to cancel)")
            return {"RUNNING_MODAL"}
        self._end(context)
        if job.error is not None:
            self.report({"ERROR"}, f"{self.bl_label}: {job.error}")
            return {"CANCELLED"}
        return self.finish(context, job.result)


class OBJECT_OT_spectralmark_embed(_Modal, bpy.types.Operator):
    """Embed a watermark into the active mesh (moves vertex positions only)"""

    bl_idname = "object.spectralmark_embed"
    bl_label = "Embed watermark"
    bl_options = {"REGISTER", "UNDO"}

    def prepare(self, context):
        s = context.scene.spectralmark
        if not s.key:
            raise ValueError("the key is empty: give the secret key detection will need")
        bits = payload_bits(s.payload, s.payload_format)
        ob = context.active_object
        self.object_name = ob.name
        v, t = mesh_arrays(ob.data)
        method, strength, key = _method_value(s), s.strength, s.key
        return lambda job: job.embed(v, t, key, bits, method, strength)

    def finish(self, context, result):
        out, method, carriers = result
        ob = bpy.data.objects[self.object_name]
        write_positions(ob.data, out)
        msg = f"watermark embedded: method {method}, {carriers} carriers"
        context.scene.spectralmark.result = msg
        self.report({"INFO"}, msg)
        return {"FINISHED"}


def write_positions(mesh, positions):
    """Moves the vertices to `positions`, changing no other data. With shape keys the
    reference key holds the rest shape Blender restores on entering edit mode, so it gets the
    same positions; every other key keeps its own. Custom normals are kept as stored: Blender
    stores them relative to each corner's fan of faces, so the normals it shows follow the
    (slightly) moved faces, as after any vertex edit (on the bunny: median 1.3 degrees, where
    Blender's own vertex normals turn 0.8)."""
    flat = np.ascontiguousarray(positions, dtype=np.float32).ravel()
    mesh.vertices.foreach_set("co", flat)
    if mesh.shape_keys is not None:
        mesh.shape_keys.reference_key.data.foreach_set("co", flat)
    mesh.update()


class OBJECT_OT_spectralmark_detect(_Modal, bpy.types.Operator):
    """Detect a watermark in the active mesh with the key (the mesh is not changed)"""

    bl_idname = "object.spectralmark_detect"
    bl_label = "Detect watermark"
    bl_options = {"REGISTER"}

    def prepare(self, context):
        s = context.scene.spectralmark
        if not s.key:
            raise ValueError("the key is empty: give the key the mark was embedded with")
        ob = context.active_object
        if s.use_evaluated:
            ev = ob.evaluated_get(context.evaluated_depsgraph_get())
            mesh = ev.to_mesh()
            try:
                v, t = mesh_arrays(mesh)
            finally:
                ev.to_mesh_clear()
        else:
            v, t = mesh_arrays(ob.data)
        method, strength, key = _method_value(s), s.strength, s.key
        return lambda job: job.detect(v, t, key, method, strength)

    def finish(self, context, result):
        found, hexes, bits, p_false, method, readings = result
        if found:
            text = _bits_text(bits)
            msg = (f"watermark found: method {method}, {len(bits)} payload bits, payload "
                   f"{hexes}" + (f' ("{text}")' if text else "") +
                   f", p_false {p_false:.2g} ({readings} readings)")
        else:
            msg = f"no watermark of this key found ({readings} readings)"
        context.scene.spectralmark.result = msg
        self.report({"INFO"}, msg)
        return {"FINISHED"}


class OBJECT_PT_spectralmark(bpy.types.Panel):
    bl_label = "Watermark"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH"

    def draw(self, context):
        s = context.scene.spectralmark
        col = self.layout.column()
        try:
            col.label(text=f"spectralmark {spectralmark().version()}")
        except Exception as e:
            col.label(text=f"library not found: {e}", icon="ERROR")
            return
        col.prop(s, "key")
        col.prop(s, "method")
        col.prop(s, "strength")
        box = col.box()
        box.prop(s, "payload")
        box.prop(s, "payload_format", expand=True)
        box.operator(OBJECT_OT_spectralmark_embed.bl_idname)
        box = col.box()
        box.prop(s, "use_evaluated")
        box.operator(OBJECT_OT_spectralmark_detect.bl_idname)
        if s.result:
            col.label(text=s.result)


_CLASSES = (SpectralMarkSettings, OBJECT_OT_spectralmark_embed, OBJECT_OT_spectralmark_detect,
            OBJECT_PT_spectralmark)


def register():
    for c in _CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.spectralmark = bpy.props.PointerProperty(type=SpectralMarkSettings)


def unregister():
    del bpy.types.Scene.spectralmark
    for c in reversed(_CLASSES):
        bpy.utils.unregister_class(c)
