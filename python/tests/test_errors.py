"""Every error path raises the right exception and leaves outputs alone."""

import math

import numpy as np
import pytest

import spectralmark as sm
from conftest import FAST, KEY, PAYLOAD

TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)


def lib_error(exc_type, status, call, *args, **kw):
    with pytest.raises(exc_type) as info:
        call(*args, **kw)
    e = info.value
    assert isinstance(e, sm.SpectralmarkError)
    assert e.status == status and e.name == sm.errors.STATUS_NAMES[status]
    assert e.message == sm._core._message(status) and e.message in str(e)
    assert sm.ERRORS_BY_STATUS[status] is exc_type
    return e


def both(exc_type, status, v, f, **kw):
    """The same failure from embed, detect (where applicable) and moments."""
    lib_error(exc_type, status, sm.embed, v, f, KEY, PAYLOAD, **FAST, **kw)
    lib_error(exc_type, status, sm.detect, v, f, KEY, bits=16, **FAST, **kw)


def test_empty_arrays():
    v, f = np.empty((0, 3)), np.empty((0, 3), dtype=np.uint32)
    both(sm.EmptyMeshError, 14, v, f)
    lib_error(sm.EmptyMeshError, 14, sm.volume_moments, v, f)
    lib_error(sm.EmptyMeshError, 14, sm.embed, TETRA_V, f, KEY, PAYLOAD)
    lib_error(sm.EmptyMeshError, 14, sm.embed, v.astype(np.float32), TETRA_F, KEY, PAYLOAD)


def test_index_out_of_range(spot):
    v, f = spot
    bad = f.copy()
    bad[5, 1] = len(v)  # reported by the library
    both(sm.IndexOutOfRangeError, 3, v, bad)
    lib_error(sm.IndexOutOfRangeError, 3, sm.volume_moments, v, bad)
    bad[5, 1] = -1  # caught before conversion to uint32 (it would wrap)
    e = lib_error(sm.IndexOutOfRangeError, 3, sm.embed, v, bad, KEY, PAYLOAD)
    assert "-1" in str(e)
    bad[5, 1] = 2 ** 32 + 1
    lib_error(sm.IndexOutOfRangeError, 3, sm.detect, v, bad, KEY)


def test_non_finite(spot):
    v, f = spot
    for value in (math.nan, math.inf):
        bad = v.copy()
        bad[17, 2] = value
        both(sm.NonFiniteError, 4, bad, f)
        lib_error(sm.NonFiniteError, 4, sm.embed, bad.astype(np.float32), f, KEY, PAYLOAD)
        lib_error(sm.NonFiniteError, 4, sm.volume_moments, bad, f)


def test_degenerate():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [1, 2, 3]])
    lib_error(sm.DegenerateError, 5, sm.embed, v, f, KEY, PAYLOAD)
    lib_error(sm.DegenerateError, 5, sm.volume_moments, v, f)


def test_too_small_mesh():
    with pytest.raises((sm.TooFewVerticesError, sm.CapacityError)) as info:
        sm.embed(TETRA_V, TETRA_F, KEY, PAYLOAD)
    assert info.value.status in (7, 8)
    lib_error(sm.TooFewVerticesError, 7, sm.embed, TETRA_V, TETRA_F, KEY, "0123456789abcdef")


def test_capacity(spot):
    v, f = spot
    # 24 patches cannot carry 32 bits
    e = lib_error(sm.CapacityError, 8, sm.embed, v, f, KEY, "01234567", **FAST)
    assert "SM_ERR_CAPACITY" in str(e)
    lib_error(sm.CapacityError, 8, sm.detect, v, f, KEY, bits=32, **FAST)


def test_payload_length(spot):
    v, f = spot
    lib_error(sm.PayloadLengthError, 9, sm.embed, v, f, KEY, PAYLOAD, bits=20, **FAST)


def test_empty_key(spot):
    v, f = spot
    lib_error(sm.EmptyKeyError, 10, sm.embed, v, f, b"", PAYLOAD, **FAST)
    lib_error(sm.EmptyKeyError, 10, sm.detect, v, f, "", bits=16, **FAST)


@pytest.mark.parametrize("bad", [
    {"threshold": 20.0},            # T must be < K
    {"strength": 1.0},
    {"layers": 0},
    {"layers": 100},                # > patches
    {"high_band": 1.5},
    {"alpha": 0.7},
    {"max_iterations": 0},
    {"min_patch_vertices": 2},
    {"min_piece_fraction": 2.0},
    {"segment_smoothing": 5000},
    {"method": 7},                  # a raw SmMethod value the library does not know
    {"method": 3},                  # reserved: the removed decoupled method's value
    {"strength": math.nan},
])
def test_bad_params(spot, bad):
    v, f = spot
    params = {**FAST, **bad}
    lib_error(sm.InvalidParameterError, 11, sm.embed, v, f, KEY, PAYLOAD, **params)
    lib_error(sm.InvalidParameterError, 11, sm.detect, v, f, KEY, bits=16, **params)


def test_unknown_method(spot):
    v, f = spot
    with pytest.raises(ValueError, match="unknown method"):
        sm.embed(v, f, KEY, PAYLOAD, method="wavelet")
    with pytest.raises(ValueError, match="unknown method"):
        sm.detect(v, f, KEY, method="cho")
    with pytest.raises(ValueError, match="unknown method"):
        sm.detect(v, f, KEY, method="decoupled")
    with pytest.raises(TypeError):
        sm.detect(v, f, KEY, method=1.5)


def test_python_level_argument_errors(spot):
    v, f = spot
    with pytest.raises(TypeError, match="unknown parameter"):
        sm.embed(v, f, KEY, PAYLOAD, patchez=24, method="spectral")
    with pytest.raises(TypeError, match="unknown parameter"):
        sm.detect(v, f, KEY, strenght=3.0, method="spectral")
    with pytest.raises(TypeError):
        sm.detect(v, f, KEY, patches="24", method="spectral")
    with pytest.raises(TypeError):
        sm.detect(v, f, KEY, patches=24.0, method="spectral")
    with pytest.raises(TypeError):
        sm.detect(v, f, KEY, strength="big", method="spectral")
    with pytest.raises(TypeError):
        sm.detect(v, f, KEY, patches=True, method="spectral")
    with pytest.raises(ValueError):
        sm.detect(v, f, KEY, patches=-1, method="spectral")
    with pytest.raises(ValueError):
        sm.detect(v, f, KEY, bits=-3)
    with pytest.raises(ValueError, match="payload's length"):
        sm.detect(v, f, KEY, bits=0)


def test_parameters_without_a_method_are_refused_with_the_fix(spot):
    # They used to select the paper's preset silently; the message names the call to make.
    v, f = spot
    with pytest.raises(ValueError, match=r'embed\(\.\.\., method="spectral", patches=24\)'):
        sm.embed(v, f, KEY, PAYLOAD, patches=24)
    with pytest.raises(ValueError, match=r'method="spectral", check_bits=32, patches=24'):
        sm.detect(v, f, KEY, bits=16, patches=24, check_bits=32)
    with pytest.raises(ValueError, match="without a method"):
        sm.embed(v, f, KEY, PAYLOAD, bits=16)
    with pytest.raises(TypeError):
        sm.embed(v, f, 12345, PAYLOAD)
    with pytest.raises(TypeError):
        sm.embed(v.astype(str), f, KEY, PAYLOAD)
    with pytest.raises(TypeError):
        sm.embed(v, f.astype(np.float64), KEY, PAYLOAD)
    with pytest.raises(ValueError):
        sm.embed(v[:, :2], f, KEY, PAYLOAD)
    with pytest.raises(ValueError):
        sm.embed(v.ravel(), f, KEY, PAYLOAD)
    with pytest.raises(ValueError):
        sm.embed(v, f.ravel(), KEY, PAYLOAD)
    with pytest.raises(ValueError):
        sm.embed(v, f, KEY, "xyz")        # not hex
    with pytest.raises(ValueError):
        sm.embed(v, f, KEY, "")
    with pytest.raises(ValueError):
        sm.embed(v, f, KEY, [0, 1, 2])    # bits must be 0/1
    with pytest.raises(TypeError):
        sm.embed(v, f, KEY, [0.5, 1.0])


def test_outputs_untouched_on_error(spot):
    v, f = spot
    out = np.full_like(v, 3.0)
    with pytest.raises(sm.EmptyKeyError):
        sm.embed(v, f, b"", PAYLOAD, out=out, **FAST)
    assert np.all(out == 3.0)


def test_status_messages_and_unknown_status():
    for status, cls in sm.ERRORS_BY_STATUS.items():
        e = sm.errors.error_for(status, sm._core._message(status))
        assert type(e) is cls and e.message and e.message != "unknown status"
    e = sm.errors.error_for(999, sm._core._message(999))
    assert type(e) is sm.SpectralmarkError and e.name == "SM_ERR_UNKNOWN_999"


def test_perceptual_budget(rocker):
    # The library's choice within an MSDM2 budget (sm_embed_within_msdm2): an impossible
    # budget is PerceptualBudgetError with nothing written; a loose one keeps the default
    # strength, with the surface method's moves masked by the surface's roughness (so not
    # the unmasked default's output), deterministically, and reads back with only the key.
    v, f = rocker
    out = np.full_like(v, 3.0)
    with pytest.raises(sm.PerceptualBudgetError):
        sm.embed(v, f, KEY, PAYLOAD, max_msdm2=1e-6, out=out)
    assert np.all(out == 3.0)
    with pytest.raises(ValueError):
        sm.embed(v, f, KEY, PAYLOAD, max_msdm2=0.1, method="surface")
    with pytest.raises(ValueError):
        sm.embed(v, f, KEY, PAYLOAD, max_msdm2=-1.0)
    r = sm.embed_with_report(v, f, KEY, PAYLOAD, max_msdm2=0.9)
    assert r.msdm2 is not None and 0 < r.msdm2 <= 0.9 and r.strength == 1.0
    assert not np.array_equal(r.vertices, sm.embed(v, f, KEY, PAYLOAD))
    again = sm.embed_with_report(v, f, KEY, PAYLOAD, max_msdm2=0.9)
    assert np.array_equal(r.vertices, again.vertices) and again.msdm2 == r.msdm2
    d = sm.detect(r.vertices, f, KEY)
    assert d.verdict == "found" and d.payload == PAYLOAD
