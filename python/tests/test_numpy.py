"""Round trips through numpy arrays: float64, float32, strided views, in place, bunny."""

import ctypes
import threading
import time

import numpy as np
import pytest

import spectralmark as sm
from conftest import BITS, FAST, KEY, PAYLOAD, mesh_path, read_obj


def test_version_and_defaults():
    assert sm.version() == sm.__version__
    p = sm.default_params()
    assert p["patches"] == 70 and p["bits"] == 64 and p["layers"] == 2
    assert p["strength"] == 15.0 and p["threshold"] == 2.25 and p["high_band"] == 0.7
    assert p["alpha"] is None and p["method"] == "spectral"
    assert set(p) == set(sm.PARAM_NAMES)
    # every key of default_params is accepted back as a keyword
    sm._core._params(p)


def test_payload_forms():
    assert sm.payload_bits("a5").tolist() == [1, 0, 1, 0, 0, 1, 0, 1]
    assert sm.payload_bits("0xA5").tolist() == [1, 0, 1, 0, 0, 1, 0, 1]
    assert sm.payload_bits(b"\xa5").tolist() == [1, 0, 1, 0, 0, 1, 0, 1]
    assert sm.payload_bits([True, False, 1]).tolist() == [1, 0, 1]
    assert sm.bits_to_hex([1, 0, 1, 0, 0, 1]) == "a4"


def test_roundtrip_float64(rocker, marked_rocker):
    v, f = rocker
    out, rep = marked_rocker.vertices, marked_rocker.report
    assert out.dtype == np.float64 and out.shape == v.shape
    assert out.flags.c_contiguous
    assert rep.bits == BITS and rep.patches_used == BITS and rep.capacity >= BITS
    assert rep.min_margin > 1
    moved = np.abs(out - v).max()
    assert 0 < moved < 0.05 * np.ptp(v, axis=0).max()
    d = sm.detect(out, f, KEY, bits=BITS, **FAST)
    # raw mode (the paper's, no check value): the bits, never a verdict
    assert d.bit_errors(PAYLOAD) == 0 and d.payload == PAYLOAD
    assert not d.found and d.verdict == "unverified" and d.check is None
    assert d.method == "spectral" and d.readings == 1
    assert d.bits.dtype == np.uint8 and d.ratios.dtype == np.float64 and d.ratios.shape == (BITS,)
    assert d.min_margin > 1
    # the input was not touched
    assert np.array_equal(v, read_obj(mesh_path("rocker-arm.obj"))[0])


def test_wrong_key_reads_other_bits(rocker, marked_rocker):
    _, f = rocker
    d = sm.detect(marked_rocker.vertices, f, b"another key", bits=BITS, **FAST)
    assert d.bits.shape == (BITS,)
    assert d.bit_errors(PAYLOAD) > 0 or not d.found


def test_roundtrip_float32(spot):
    v, f = spot
    v32 = v.astype(np.float32)
    out = sm.embed(v32, f.astype(np.int32), KEY, b"\x5a\x3c", **FAST)
    assert out.dtype == np.float32 and out.shape == v32.shape
    d = sm.detect(out, f, KEY, bits=16, **FAST)
    assert d.bit_errors(b"\x5a\x3c") == 0
    assert d.payload_bytes == b"\x5a\x3c"


def test_bits_as_list_and_bytes_payloads(spot):
    v, f = spot
    bits = [1, 0, 0, 1, 1, 1, 0, 1, 0, 0, 1, 0, 1, 1, 0, 0]
    out = sm.embed(v, f, "text key", bits, **FAST)  # str key: UTF-8
    d = sm.detect(out, f, "text key".encode(), bits=16, **FAST)
    assert d.bits.tolist() == bits


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_strided_view_without_copy(spot, dtype, monkeypatch):
    v, f = spot
    n = len(v)
    inter = np.zeros((n, 6), dtype=dtype)
    inter[:, :3] = v
    inter[:, 3:] = 7.0  # e.g. normals: never read nor written
    view = inter[:, :3]
    assert not view.flags.c_contiguous
    seen = []
    real = np.ascontiguousarray

    def spy(a, *args, **kw):  # any copy of the vertices would go through here
        if a is view:
            seen.append(a)
        return real(a, *args, **kw)

    monkeypatch.setattr(sm._core.np, "ascontiguousarray", spy)
    assert sm._core._vertices(view) is view
    out = sm.embed(view, f, KEY, PAYLOAD, **FAST)
    monkeypatch.undo()
    assert not seen
    assert out.dtype == dtype and out.shape == (n, 3) and out.strides == view.strides
    assert np.array_equal(inter[:, :3], v.astype(dtype))  # input untouched
    ref = sm.embed(real(view), f, KEY, PAYLOAD, **FAST)
    assert np.array_equal(out, ref)  # same result as the contiguous copy
    assert sm.detect(out, f, KEY, bits=BITS, **FAST).bit_errors(PAYLOAD) == 0

    # in place into the interleaved buffer: only xyz of each record are written
    res = sm.embed(view, f, KEY, PAYLOAD, out=view, **FAST)
    assert res is view
    assert np.array_equal(inter[:, :3], ref) and np.all(inter[:, 3:] == 7.0)


def test_column_strided_input_is_copied(spot):
    v, f = spot
    fortran = np.asfortranarray(v)  # columns not adjacent: needs a copy
    assert sm._core._vertices(fortran) is not fortran
    out = sm.embed(fortran, f, KEY, PAYLOAD, **FAST)
    assert sm.detect(out, f, KEY, bits=BITS, **FAST).bit_errors(PAYLOAD) == 0


def test_faces_not_copied_when_uint32(spot):
    _, f = spot
    f32 = np.ascontiguousarray(f, dtype=np.uint32)
    assert sm._core._faces(f32) is f32


def test_out_with_other_layout(spot):
    v, f = spot
    ref = sm.embed(v, f, KEY, PAYLOAD, **FAST)
    out = np.zeros((len(v), 3), dtype=np.float32)  # another dtype: filled after the call
    assert sm.embed(v, f, KEY, PAYLOAD, out=out, **FAST) is out
    assert np.allclose(out, ref, atol=1e-6)


def test_volume_moments(rocker):
    v, f = rocker
    m = sm.volume_moments(v, f)
    m32 = sm.volume_moments(v.astype(np.float32), f)
    assert m.volume > 0 and m.basis == "volume" and m.signed_volume == pytest.approx(m.volume)
    assert m.centre.shape == (3,) and m.second.shape == (3, 3) and m.axes.shape == (3, 3)
    assert np.allclose(m.second, m.second.T)
    assert np.allclose(m.axes @ m.axes.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(m.axes) == pytest.approx(1.0)
    assert list(m.eigenvalues) == sorted(m.eigenvalues, reverse=True)
    assert m32.volume == pytest.approx(m.volume, rel=1e-5)
    # inward winding flips only the signed volume
    inv = sm.volume_moments(v, f[:, ::-1])
    assert inv.signed_volume == pytest.approx(-m.volume) and inv.volume == pytest.approx(m.volume)


def test_cho_method(spot):
    v, f = spot
    out = sm.embed(v, f, KEY, PAYLOAD, method="cho-mean", cho_bins=32)
    d = sm.detect(out, f, KEY, bits=16, method="cho-mean", cho_bins=32)
    assert d.bit_errors(PAYLOAD) == 0


def test_methods_are_the_librarys_table():
    """METHODS is read from the library (sm_method_info): its names and SmParams values."""
    lib = sm._lib.load()
    assert len(sm.METHODS) == lib.sm_method_count() > 0
    assert dict(sm.METHODS) == {"spectral": 0, "cho-mean": 1, "cho-var": 2, "surface": 4,
                                "surface-sync": 5}
    assert "decoupled" not in sm.METHODS
    info = sm._lib.SmMethodInfo()
    assert lib.sm_method_info(lib.sm_method_count(), ctypes.byref(info)) == 2  # BAD_COUNT


def test_gil_released_during_call(rocker):
    """ctypes.CDLL drops the GIL around foreign calls: Python keeps running meanwhile."""
    assert isinstance(sm._lib.load(), ctypes.CDLL) and not isinstance(sm._lib.load(), ctypes.PyDLL)
    v, f = rocker
    done = {}

    def work():
        # Calls until 0.6 s have passed, so the check stays meaningful however fast one is.
        start, done["seconds"] = time.perf_counter(), 0.0
        while time.perf_counter() - start < 0.6:
            t0 = time.perf_counter()
            done["out"] = sm.embed(v, f, b"gil", PAYLOAD, **FAST)
            done["seconds"] = max(done["seconds"], time.perf_counter() - t0)

    t = threading.Thread(target=work)
    ticks, last, worst = 0, time.perf_counter(), 0.0
    t.start()
    while t.is_alive():
        now = time.perf_counter()
        worst, last = max(worst, now - last), now
        ticks += 1
        time.sleep(0.001)
    t.join()
    # with the GIL held the loop would stall for a whole call (seconds, the longest one)
    assert done["seconds"] > 0.02
    assert ticks > 50 and worst < done["seconds"] / 2, (ticks, worst, done["seconds"])


def test_bunny_roundtrip_defaults():
    # the library's defaults: surface-sync, 64 payload bits + 32 check bits in 96 carriers, read
    # back with only the key
    v, f = read_obj(mesh_path("bunny.obj"))
    payload = "0123456789abcdef"
    res = sm.embed_with_report(v, f, KEY, payload)
    assert res.method == "surface-sync" and res.params["bits"] == 96
    assert res.params["check_bits"] == sm.DEFAULT_CHECK_BITS
    d = sm.detect(res.vertices, f, KEY)
    assert d.found and d.payload == payload and d.bit_errors(payload) == 0
    assert d.method == "surface-sync" and d.readings >= 12 and d.p_false < 3e-5


def test_bunny_roundtrip_paper_preset():
    # the paper's reproduction: the spectral method at its preset, 64 bits in raw mode
    v, f = read_obj(mesh_path("bunny.obj"))
    payload = "0123456789abcdef"
    res = sm.embed_with_report(v, f, KEY, payload, method="spectral")
    assert res.method == "spectral" and res.params == dict(sm.default_params(), bits=64)
    d = sm.detect(res.vertices, f, KEY, bits=64, method="spectral")
    assert d.bit_errors(payload) == 0 and d.payload == payload
    assert d.verdict == "unverified" and d.method == "spectral"


def test_library_lookup():
    import os
    from pathlib import Path

    path = Path(sm.library_path())
    assert path.name == "libspectralmark.so" and path.is_file()
    if os.environ.get("SPECTRALMARK_LIB"):
        assert path == Path(os.environ["SPECTRALMARK_LIB"])
    elif os.environ.get("SM_EXPECT_BUNDLED"):  # set by .ci/python-tests.sh: the wheel's copy
        assert path.parent == Path(sm.__file__).resolve().parent


def test_check_bits_verdict(spot):
    v, f = spot
    out = sm.embed(v, f, b"right", "a5", check_bits=8, **FAST)  # M = 8 + 8 bits
    d = sm.detect(out, f, b"right", bits=16, check_bits=8, **FAST)
    assert d.found and d.verdict == "found" and d.check is True
    assert d.payload == "a5" and d.bits.shape == (8,) and d.check_bits.shape == (8,)
    # every payload length 1..8 is a hypothesis: 2^-8 + ... + 2^-15 < 2^-7
    assert 2.0 ** -8 < d.p_false < 2.0 ** -7 and d.p_score <= 1e-4 and d.ratios.shape == (16,)
    w = sm.detect(out, f, b"wrong", bits=16, check_bits=8, **FAST)
    assert not w.found and w.check is False and w.p_false == 1.0
    u = sm.detect(v, f, b"right", bits=16, check_bits=8, **FAST)
    assert u.verdict == "not found"
    with pytest.raises(sm.InvalidParameterError):
        sm.detect(out, f, b"right", bits=16, check_bits=16, **FAST)


def test_defaults_key_only(rocker):
    # 48 bits with the defaults: surface-sync in 80 carriers; key-only detection finds method and
    # length; the parameters used read it as a named method; another key finds nothing
    v, f = rocker
    payload = "5a17c0ffee20"  # 48 bits
    res = sm.embed_with_report(v, f, KEY, payload)
    assert res.method == "surface-sync" and res.report.bits == 80 and res.params["bits"] == 80
    assert np.array_equal(sm.embed(v, f, KEY, payload), res.vertices)
    d = sm.detect(res.vertices, f, KEY)
    assert d.found and d.verdict == "found" and d.check is True
    assert d.payload == payload and d.bits.shape == (48,) and d.method == "surface-sync"
    assert 0 < d.p_false < 3e-5 and d.readings >= 12
    # bits: the payload's length, still key-only: only the readings of a 48-bit payload
    d48 = sm.detect(res.vertices, f, KEY, bits=48)
    assert d48.found and d48.payload == payload and d48.method == "surface-sync"
    assert d48.bits.shape == (48,) and d48.readings < d.readings and d48.p_false < d.p_false
    d48_32 = sm.detect(res.vertices.astype(np.float32), f, KEY, bits=48)
    assert d48_32.found and d48_32.payload == payload
    # another length has other carriers (64 bits: 96), where this mark is not
    d64 = sm.detect(res.vertices, f, KEY, bits=64)
    assert not d64.found and d64.p_false == 1.0
    named = sm.detect(res.vertices, f, KEY, **res.params)
    assert named.found and named.payload == payload and named.readings == 1
    assert named.check_bits.shape == (32,)  # the check value; no padding at 48 + 32 = 80
    d32 = sm.detect(res.vertices.astype(np.float32), f, KEY)
    assert d32.found and d32.payload == payload
    w = sm.detect(res.vertices, f, b"another key")
    assert not w.found and w.verdict == "not found" and w.p_false == 1.0
    # a named method keeps its keywords and the paper preset's defaults
    e = sm.embed_with_report(v, f, KEY, payload, method="surface-sync", check_bits=32, bits=80)
    assert e.method == "surface-sync" and np.array_equal(e.vertices, res.vertices)


def test_defaults_bad_calls(rocker):
    v, f = rocker
    with pytest.raises(sm.PayloadLengthError):
        sm.embed(v, f, KEY, np.zeros(0, dtype=np.uint8))
    with pytest.raises(sm.EmptyKeyError):
        sm.embed(v, f, b"", "a5")
    with pytest.raises(sm.EmptyKeyError):
        sm.detect(v, f, b"")
    with pytest.raises(sm.TooFewVerticesError):
        sm.detect(np.eye(3, 3).tolist() + [[0, 0, 0]], [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
                  KEY)
