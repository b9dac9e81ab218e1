"""ctypes declarations mirroring include/spectralmark.h, and the search for the shared library.

The library is looked up, in order:

1. ``$SPECTRALMARK_LIB`` (a path to ``libspectralmark.so``);
2. a copy bundled in the installed package (``spectralmark/libspectralmark.so``);
3. ``<repo>/target/release/libspectralmark.so`` (and ``$CARGO_TARGET_DIR/release/...``) when
   the package is used from the source tree;
4. the system loader (``ctypes.util.find_library("spectralmark")``, e.g. after the CMake
   install).

Functions are called through :class:`ctypes.CDLL`, which releases the GIL for the duration of
every foreign call, so concurrent Python threads run their embeddings in parallel.
"""

from __future__ import annotations

import ctypes as C
import ctypes.util
import os
import threading
from pathlib import Path
from typing import Optional

LIB_NAME = "libspectralmark.so"


class SmParams(C.Structure):
    # struct_size and reserved first: the library reads struct_size bytes (this declaration's
    # size), so a newer library accepts this package's struct and gives any field it lacks
    # its default. Filled by ``default_params_struct``.
    _fields_ = [
        ("struct_size", C.c_uint32),
        ("reserved", C.c_uint32),
        ("patches", C.c_size_t),
        ("layers", C.c_size_t),
        ("bits", C.c_size_t),
        ("strength", C.c_double),
        ("threshold", C.c_double),
        ("high_band", C.c_double),
        ("alpha", C.c_double),
        ("max_iterations", C.c_size_t),
        ("min_patch_vertices", C.c_size_t),
        ("min_piece_fraction", C.c_double),
        ("segment_smoothing", C.c_size_t),
        ("method", C.c_int32),
        ("cho_strength", C.c_double),
        ("cho_bins", C.c_size_t),
        ("surface_wavelength", C.c_double),
        ("surface_filter", C.c_double),
        ("surface_margin", C.c_double),
        ("memory_budget", C.c_size_t),
        ("check_bits", C.c_size_t),
        ("repeats", C.c_size_t),
        ("progress", C.c_void_p),  # SmProgressFn, NULL here
        ("progress_user_data", C.c_void_p),
        ("sync_wavelength", C.c_double),
        ("sync_filter", C.c_double),
        ("sync_margin", C.c_double),
    ]


class SmMethodInfo(C.Structure):
    _fields_ = [
        ("name", C.c_char_p),
        ("method", C.c_int32),
        ("description", C.c_char_p),
        ("auto_preset", C.c_uint8),
        ("repeats", C.c_uint8),
        ("check_bits", C.c_uint8),
    ]


class SmEmbedReport(C.Structure):
    _fields_ = [
        ("bits", C.c_size_t),
        ("patches_used", C.c_size_t),
        ("capacity", C.c_size_t),
        ("iterations", C.c_size_t),
        ("min_margin", C.c_double),
        ("converged", C.c_uint8),
    ]


class SmDetection(C.Structure):
    _fields_ = [
        ("verdict", C.c_int),  # enum SmVerdict: 0 not found, 1 found
        ("check", C.c_int32),  # 1 matches, 0 does not, -1 raw mode
        ("score", C.c_double),
        ("p_score", C.c_double),
        ("p_false", C.c_double),
        ("min_margin", C.c_double),
        ("payload_bits", C.c_size_t),
    ]


class SmMoments(C.Structure):
    _fields_ = [
        ("volume", C.c_double),
        ("signed_volume", C.c_double),
        ("centre", C.c_double * 3),
        ("second", (C.c_double * 3) * 3),
        ("axes", (C.c_double * 3) * 3),
        ("eigenvalues", C.c_double * 3),
        ("basis", C.c_int),  # enum SmMomentBasis
    ]


class LibraryNotFoundError(ImportError):
    """The shared library ``libspectralmark.so`` could not be found or loaded."""


_vp = C.c_void_p  # positions: double* or float*, passed as raw addresses
_u32p = C.c_void_p
_u8p = C.c_void_p
_MESH = [_vp, C.c_size_t, C.c_size_t, _u32p, C.c_size_t]

_lock = threading.Lock()
_lib: Optional[C.CDLL] = None
_lib_path: Optional[str] = None


def _candidates() -> list[Path]:
    out: list[Path] = []
    env = os.environ.get("SPECTRALMARK_LIB")
    if env:
        out.append(Path(env))
        return out  # an explicit choice is never silently replaced by another library
    here = Path(__file__).resolve().parent
    out.append(here / LIB_NAME)
    if os.environ.get("CARGO_TARGET_DIR"):
        out.append(Path(os.environ["CARGO_TARGET_DIR"]) / "release" / LIB_NAME)
    # python/src/spectralmark/_lib.py -> repository root is three levels up
    out.append(here.parents[2] / "target" / "release" / LIB_NAME)
    return out


def _declare(lib: C.CDLL) -> None:
    lib.sm_version.restype = C.c_char_p
    lib.sm_version.argtypes = []
    lib.sm_status_message.restype = C.c_char_p
    lib.sm_status_message.argtypes = [C.c_int]
    # sm_params_default is a macro of the C header: sm_params_default_sized(out, sizeof).
    lib.sm_params_default_sized.restype = C.c_int
    lib.sm_params_default_sized.argtypes = [C.c_void_p, C.c_size_t]
    lib.sm_method_count.restype = C.c_size_t
    lib.sm_method_count.argtypes = []
    lib.sm_method_info.restype = C.c_int
    lib.sm_method_info.argtypes = [C.c_size_t, C.POINTER(SmMethodInfo)]
    for name in ("sm_embed", "sm_embed_f32"):
        f = getattr(lib, name)
        f.restype = C.c_int
        f.argtypes = _MESH + [_u8p, C.c_size_t, _u8p, C.c_size_t, C.POINTER(SmParams), _vp,
                              C.POINTER(SmEmbedReport)]
    for name in ("sm_detect", "sm_detect_f32"):
        f = getattr(lib, name)
        f.restype = C.c_int
        f.argtypes = _MESH + [_u8p, C.c_size_t, C.POINTER(SmParams), C.c_size_t, _u8p, _vp, _vp]
    for name in ("sm_detect_verdict", "sm_detect_verdict_f32"):
        f = getattr(lib, name)
        f.restype = C.c_int
        f.argtypes = _MESH + [_u8p, C.c_size_t, C.POINTER(SmParams), C.c_size_t, _u8p, _vp,
                              C.POINTER(SmDetection)]
    # The library's defaults (issue 21); absent from libraries older than this package, which
    # then fail only when the defaults are used.
    for name in ("sm_embed_recommended", "sm_embed_recommended_f32"):
        if hasattr(lib, name):
            f = getattr(lib, name)
            f.restype = C.c_int
            f.argtypes = _MESH + [_u8p, C.c_size_t, _u8p, C.c_size_t, _vp,
                                  C.POINTER(SmEmbedReport), C.POINTER(C.c_int32),
                                  C.POINTER(C.c_size_t), C.POINTER(SmParams)]
    # The perceptual budget (issue 22); absent from older libraries (then only
    # ``max_msdm2=`` fails).
    if hasattr(lib, "sm_embed_within_msdm2"):
        f = lib.sm_embed_within_msdm2
        f.restype = C.c_int
        f.argtypes = _MESH + [_u8p, C.c_size_t, _u8p, C.c_size_t, C.c_double, _vp,
                              C.POINTER(SmEmbedReport), C.POINTER(C.c_double),
                              C.POINTER(C.c_double), C.POINTER(C.c_int32), C.POINTER(SmParams)]
    for name in ("sm_detect_any", "sm_detect_any_f32"):
        if hasattr(lib, name):
            f = getattr(lib, name)
            f.restype = C.c_int
            f.argtypes = _MESH + [_u8p, C.c_size_t, C.c_size_t, _u8p, C.POINTER(SmDetection),
                                  C.POINTER(C.c_int32), C.POINTER(C.c_size_t)]
    # Key-only detection of a known payload length (ABI major 1).
    for name in ("sm_detect_key", "sm_detect_key_f32"):
        if hasattr(lib, name):
            f = getattr(lib, name)
            f.restype = C.c_int
            f.argtypes = _MESH + [_u8p, C.c_size_t, C.c_size_t, C.c_size_t, _u8p,
                                  C.POINTER(SmDetection), C.POINTER(C.c_int32),
                                  C.POINTER(C.c_size_t)]
    for name in ("sm_volume_moments", "sm_volume_moments_f32"):
        f = getattr(lib, name)
        f.restype = C.c_int
        f.argtypes = _MESH + [C.POINTER(SmMoments)]


def default_params_struct(lib: C.CDLL) -> SmParams:
    """The library's defaults in this package's SmParams (``sm_params_default``)."""
    p = SmParams()
    status = lib.sm_params_default_sized(C.byref(p), C.sizeof(SmParams))
    if status != 0:
        raise LibraryNotFoundError(
            f"{_lib_path}: sm_params_default: status {status} "
            f"({lib.sm_status_message(status).decode('utf-8', 'replace')})")
    return p


def _check_params_layout(lib: C.CDLL) -> None:
    """Refuses a library that does not know this package's SmParams layout.

    The library writes exactly the size it is given (this package's) and refuses a size it
    does not know, i.e. a package newer than the library (SM_ERR_PARAMS_STRUCT); a guard
    region after the struct must stay untouched.
    """
    size = C.sizeof(SmParams)
    guard = 256
    buf = (C.c_uint8 * (size + guard))(*([0xA5] * (size + guard)))
    status = lib.sm_params_default_sized(C.addressof(buf), size)
    if status != 0 or any(b != 0xA5 for b in buf[size:]):
        raise LibraryNotFoundError(
            f"{_lib_path}: its SmParams does not match this Python package "
            f"(status {status}); the library is older than the package: rebuild the library "
            "and reinstall the package together")


def load() -> C.CDLL:
    """Loads (once, thread safe) and returns the declared shared library."""
    global _lib, _lib_path
    if _lib is not None:
        return _lib
    with _lock:
        if _lib is not None:
            return _lib
        tried = []
        for path in _candidates():
            tried.append(str(path))
            if path.is_file():
                lib = C.CDLL(str(path))
                _lib_path = str(path)
                break
        else:
            found = None if os.environ.get("SPECTRALMARK_LIB") else ctypes.util.find_library(
                "spectralmark")
            if found is None:
                raise LibraryNotFoundError(
                    "libspectralmark.so not found (tried: " + ", ".join(tried) +
                    ", and the system loader). Build it with `cargo build --release --lib "
                    "--no-default-features` and set SPECTRALMARK_LIB to its path, or reinstall "
                    "the package after building so that it bundles the library.")
            lib = C.CDLL(found)
            _lib_path = found
        _declare(lib)
        _check_params_layout(lib)
        _lib = lib
        return lib


def library_path() -> str:
    """Path of the shared library in use (loading it if needed)."""
    load()
    assert _lib_path is not None
    return _lib_path
