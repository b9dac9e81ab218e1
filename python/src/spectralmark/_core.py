"""numpy in, numpy out: embedding, blind detection and moments over the C ABI."""

from __future__ import annotations

import ctypes as C
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, Mapping, Optional, Sequence, Union

import numpy as np

from . import _lib
from .errors import IndexOutOfRangeError, error_for

ArrayLike = Any
#: A payload: ``bytes`` (8 bits per byte, most significant first), a hex ``str`` (4 bits per
#: digit, most significant first, optional ``0x``; the CLI's ``--payload``), or a sequence /
#: 1-D array of 0/1 bits (ints or bools).
Payload = Union[bytes, bytearray, memoryview, str, Sequence[int], np.ndarray]
#: A key: ``bytes``-like, or ``str`` (encoded as UTF-8, as the CLI's ``--key``).
Key = Union[bytes, bytearray, memoryview, str]



class _Methods(Mapping[str, int]):
    """The library's table of methods, name -> ``SmParams.method`` value, read from the library
    (``sm_method_count``, ``sm_method_info``) when first used, so that this package names
    exactly the methods of the library it loads."""

    def __init__(self) -> None:
        self._table: Optional[Dict[str, int]] = None

    def _load(self) -> Dict[str, int]:
        if self._table is None:
            lib = _lib.load()
            table = {}
            for i in range(lib.sm_method_count()):
                info = _lib.SmMethodInfo()
                _check(lib.sm_method_info(i, C.byref(info)))
                table[info.name.decode("ascii")] = int(info.method)
            self._table = table
        return self._table

    def __getitem__(self, name: str) -> int:
        return self._load()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._load())

    def __len__(self) -> int:
        return len(self._load())

    def __repr__(self) -> str:
        return repr(self._load())


#: The methods, name -> ``SmParams.method`` value, e.g. ``METHODS["surface"] == 4``.
METHODS: Mapping[str, int] = _Methods()
_SIZE_FIELDS = ("patches", "layers", "bits", "max_iterations", "min_patch_vertices",
                "segment_smoothing", "cho_bins", "memory_budget", "check_bits",
                "repeats")
_FLOAT_FIELDS = ("strength", "threshold", "high_band", "alpha", "min_piece_fraction",
                 "cho_strength", "surface_wavelength", "surface_filter", "surface_margin",
                 "sync_wavelength", "sync_filter", "sync_margin")
# The progress callback fields are not parameters of the method (left NULL from Python), nor
# are the struct's own size and reserved word.
PARAM_NAMES = tuple(name for name, _ in _lib.SmParams._fields_
                    if not name.startswith("progress") and name not in ("struct_size", "reserved"))
_SIZE_MAX = 2 ** (8 * C.sizeof(C.c_size_t)) - 1
#: Check bits of the library's defaults (``SM_DEFAULT_CHECK_BITS``): a 32-bit check value
#: follows the payload, so that detection tells this key's mark from anything else.
DEFAULT_CHECK_BITS = 32
#: Most payload bits key-only detection reads (``SM_DETECT_ANY_MAX_PAYLOAD_BITS``: 96
#: carriers minus 32 check bits); :func:`embed` without a method takes up to this many.
MAX_DEFAULT_PAYLOAD_BITS = 64


# ---------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class EmbedReport:
    """What embedding did (``SmEmbedReport``)."""

    bits: int
    """Bits embedded."""
    patches_used: int
    """Patches modified, one per bit."""
    capacity: int
    """Usable patches found on the mesh: the capacity in bits."""
    iterations: int
    """Rounds of the closed embed-analyse loop."""
    min_margin: float
    """Smallest detection margin on the output; > 1 means every bit reads back."""
    converged: bool
    """The last round was an exact fixed point."""


@dataclass(frozen=True, eq=False)
class EmbedResult:
    """The watermarked vertices and the embedding report (see :func:`embed_with_report`)."""

    vertices: np.ndarray
    report: EmbedReport
    method: str = "spectral"
    """The method that embedded: the library's choice without ``method=`` (``"surface"``
    unless the mesh cannot carry it), else the named one."""
    params: Dict[str, Any] = field(default_factory=dict)
    """Every parameter used, as :func:`default_params` lists them: ``detect(..., **params)``
    reads the mark as a named method (:func:`detect` without them needs only the key)."""
    msdm2: Optional[float] = None
    """With ``max_msdm2=``: the MSDM2 of the output against the input (<= the budget)."""
    strength: Optional[float] = None
    """With ``max_msdm2=``: the strength used, as a fraction of the method's default."""


@dataclass(frozen=True, eq=False)
class Detection:
    """Result of blind detection, with the library's verdict.

    Attributes:
        bits: the payload read, one ``np.uint8`` (0 or 1) per bit (without the check bits and
            padding): its length is the payload's, found by the check value (key-only
            detection needs no length).
        payload: the bits as hex (4 per digit, most significant first; the last digit padded
            with zeros), as printed by ``spectralmark detect``.
        ratios: per carried bit (payload, check bits, padding) the soft value (the patch's
            λ1/λ3 for the spectral method), ``float64``; empty for key-only detection.
        min_margin: the smallest max(ratio/T, T/ratio): how close the weakest bit is to
            flipping (>= 1).
        verdict: ``"found"`` (this key's watermark), ``"not found"``, or ``"unverified"`` in
            raw mode (``check_bits=0``, the paper's: bits without a check value are never a
            verdict).
        score: fraction of the carriers whose soft value sits where embedding puts a 0 or 1.
        p_score: modelled probability that an unmarked mesh scores at least ``score``.
        p_false: probability that a mesh without this key's watermark is reported found
            (below 2^-(check_bits-1) per reading; key-only detection sums it over every
            reading, about 1e-5 over its 19 readings); 1 when not found.
        check: whether the check value matches, ``None`` in raw mode (``check_bits=0``).
        check_bits: the bits read after the payload (check value, then padding), ``np.uint8``;
            empty for key-only detection.
        method: the method whose reading this is (key-only detection: the one that found the
            mark, else the best guess's).
        readings: readings tried, all counted in ``p_false`` (1 with a named method).
    """

    bits: np.ndarray
    payload: str
    ratios: np.ndarray
    min_margin: float
    verdict: str
    score: float
    p_score: float
    p_false: float
    check: Optional[bool]
    check_bits: np.ndarray
    method: str = "spectral"
    readings: int = 1

    @property
    def found(self) -> bool:
        """This key's watermark: the calibrated verdict of the library."""
        return self.verdict == "found"

    @property
    def payload_bytes(self) -> bytes:
        """The bits packed 8 per byte, most significant first (inverse of a bytes payload)."""
        return np.packbits(self.bits).tobytes()

    def bit_errors(self, expected: Payload) -> int:
        """Number of bits that differ from ``expected`` (any payload form, same length)."""
        exp = payload_bits(expected)
        if exp.shape != self.bits.shape:
            raise ValueError(f"expected has {exp.size} bits, the detection {self.bits.size}")
        return int(np.count_nonzero(exp != self.bits))


@dataclass(frozen=True, eq=False)
class Moments:
    """Volume moments and the aligned frame (``SmMoments``), in the mesh's units."""

    volume: float
    """Enclosed volume (the area for ``basis == "surface"``)."""
    signed_volume: float
    """Volume as wound; negative when faces wind inwards."""
    centre: np.ndarray
    """Centre of mass, shape (3,)."""
    second: np.ndarray
    """Second-order central moments, (3, 3), symmetric."""
    axes: np.ndarray
    """Rows are the aligned frame's unit axes w1, w2, w3, (3, 3)."""
    eigenvalues: np.ndarray
    """Eigenvalues of ``second``, decreasing, (3,)."""
    basis: str
    """``"volume"`` or ``"surface"`` (a sheet: area moments)."""


# ---------------------------------------------------------------------------------------------
# argument conversion


def payload_bits(payload: Payload) -> np.ndarray:
    """Converts a payload to a 1-D ``np.uint8`` array of 0/1 bits.

    - ``bytes`` / ``bytearray`` / ``memoryview``: 8 bits per byte, most significant first
      (like the CLI's ``--message``);
    - ``str``: hex digits, 4 bits each, most significant first, optional ``0x`` (like the
      CLI's ``--payload``): ``"a5"`` is ``[1,0,1,0,0,1,0,1]``;
    - anything else: a sequence or 1-D array of 0/1 integers or bools, one per bit.
    """
    if isinstance(payload, str):
        text = payload.strip()
        if text[:2].lower() == "0x":
            text = text[2:]
        if not text:
            raise ValueError("empty hex payload")
        try:
            digits = [int(c, 16) for c in text]
        except ValueError:
            raise ValueError(f"payload {payload!r} is not a hex string") from None
        return np.array([(d >> b) & 1 for d in digits for b in (3, 2, 1, 0)], dtype=np.uint8)
    if isinstance(payload, (bytes, bytearray, memoryview)):
        return np.unpackbits(np.frombuffer(bytes(payload), dtype=np.uint8))
    arr = np.asarray(payload)
    if arr.dtype.kind not in "biu":
        raise TypeError(f"payload bits must be integers or bools, not {arr.dtype}")
    if arr.ndim != 1:
        raise ValueError(f"payload bits must be one-dimensional, not of shape {arr.shape}")
    if arr.size and (arr.min() < 0 or arr.max() > 1):
        raise ValueError("payload bits must each be 0 or 1")
    return np.ascontiguousarray(arr, dtype=np.uint8)


def bits_to_hex(bits: ArrayLike) -> str:
    """Hex of 0/1 bits, 4 per digit, most significant first, last digit zero-padded."""
    b = [int(x) for x in np.asarray(bits).ravel()]
    out = []
    for i in range(0, len(b), 4):
        chunk = b[i:i + 4]
        d = 0
        for x in chunk:
            d = (d << 1) | x
        out.append("%x" % (d << (4 - len(chunk))))
    return "".join(out)


def _key_bytes(key: Key) -> bytes:
    if isinstance(key, str):
        return key.encode("utf-8")
    if isinstance(key, (bytes, bytearray, memoryview)):
        return bytes(key)
    raise TypeError(f"key must be bytes or str, not {type(key).__name__}")


def _vertices(vertices: ArrayLike) -> np.ndarray:
    """An (n, 3) float32/float64 array in a layout the ABI reads directly (copy if needed)."""
    a = vertices if isinstance(vertices, np.ndarray) else np.asarray(vertices)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"vertices must be a real numeric array, not {a.dtype}")
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), not {a.shape}")
    if a.dtype == np.float32 or a.dtype == np.float64:
        if not a.dtype.isnative:
            a = a.astype(a.dtype.newbyteorder("="))
    else:  # integers, float16, long double: computed in double precision
        a = a.astype(np.float64)
    item = a.itemsize
    n = a.shape[0]
    if n and (a.strides[1] != item or (n > 1 and a.strides[0] < 3 * item)):
        a = np.ascontiguousarray(a)
    return a


def _row_stride(a: np.ndarray) -> int:
    return a.strides[0] if a.shape[0] > 1 else 3 * a.itemsize


def _faces(faces: ArrayLike) -> np.ndarray:
    """A C-contiguous (m, 3) uint32 array (copied only when needed), range-checked."""
    f = faces if isinstance(faces, np.ndarray) else np.asarray(faces)
    if f.dtype.kind not in "iu":
        raise TypeError(f"faces must be an integer array, not {f.dtype}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), not {f.shape}")
    if f.size and f.dtype != np.uint32:
        lo, hi = int(f.min()), int(f.max())
        if lo < 0 or hi > 0xFFFFFFFF:
            bad = lo if lo < 0 else hi
            raise error_for(3, _message(3), f"vertex index {bad} in faces")
    return np.ascontiguousarray(f, dtype=np.uint32)


def _size(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"parameter {name} must be an int, not {type(value).__name__}")
    v = int(value)
    if not 0 <= v <= _SIZE_MAX:
        raise ValueError(f"parameter {name} must be in [0, {_SIZE_MAX}], not {v}")
    return v


def _float(name: str, value: Any) -> float:
    if name == "alpha" and value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"parameter {name} must be a number, not {type(value).__name__}")
    return float(value)


def _method(value: Any) -> int:
    if isinstance(value, str):
        key = value.strip().lower().replace("_", "-")
        if key not in METHODS:
            raise ValueError(f"unknown method {value!r}; expected one of {sorted(METHODS)}")
        return METHODS[key]
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"method must be a str, not {type(value).__name__}")
    v = int(value)  # a raw SmMethod value: the library rejects unknown ones
    if not -2 ** 31 <= v < 2 ** 31:
        raise ValueError(f"method value {v} does not fit an int32")
    return v


def _params(params: Dict[str, Any], bits: Optional[int] = None) -> _lib.SmParams:
    lib = _lib.load()
    p = _lib.default_params_struct(lib)
    unknown = sorted(set(params) - set(PARAM_NAMES))
    if unknown:
        raise TypeError(f"unknown parameter(s) {', '.join(unknown)}; "
                        f"expected any of {', '.join(PARAM_NAMES)}")
    if bits is not None and "bits" not in params:
        p.bits = _size("bits", bits)
    for name, value in params.items():
        if name in _SIZE_FIELDS:
            setattr(p, name, _size(name, value))
        elif name in _FLOAT_FIELDS:
            setattr(p, name, _float(name, value))
        elif name == "method":
            p.method = _method(value)
    return p


def _named_only(call: str, params: Dict[str, Any]) -> str:
    """The error for parameter keywords without a method: they once selected the paper's
    preset silently; now a method is used only when it is named."""
    names = ", ".join(sorted(params))
    given = ", ".join(f"{k}={params[k]!r}" for k in sorted(params))
    if call == "embed":
        return (f"embed() got {names} without a method: parameters belong to a named method. "
                f"To use them over the paper's preset, name it: "
                f"embed(..., method=\"spectral\", {given}); or drop them for the library's "
                "defaults, which detect() then reads with the key alone")
    return (f"detect() got {names} without a method: parameters read a named method. Name "
            f"the method the mark was embedded with, e.g. detect(..., method=\"spectral\", "
            f"{given}) or detect(..., **embed_with_report(...).params); for a mark of the "
            "library's defaults give only the key (and bits=, the payload's length, if known)")


def _message(status: int) -> str:
    return _lib.load().sm_status_message(status).decode("utf-8", "replace")


def _check(status: int, detail: Optional[str] = None) -> None:
    if status != 0:
        raise error_for(status, _message(status), detail)


def _key_buffer(key: Key):
    k = _key_bytes(key)
    return C.create_string_buffer(k, max(len(k), 1)), len(k)


# ---------------------------------------------------------------------------------------------
# API


def default_params() -> Dict[str, Any]:
    """The paper's preset as a dict of every parameter (the keyword arguments of
    :func:`embed` and :func:`detect`): ``alpha`` is ``None`` (chosen by the key) and
    ``method`` a name (one of :data:`METHODS`: ``"spectral"``, ``"cho-mean"``, ``"cho-var"``
    or ``"surface"``)."""
    return _params_dict(_lib.default_params_struct(_lib.load()))


def _method_name(value: int) -> Any:
    names = {v: k for k, v in METHODS.items()}
    return names.get(value, value)


def _params_dict(p: _lib.SmParams) -> Dict[str, Any]:
    out: Dict[str, Any] = {name: getattr(p, name) for name in PARAM_NAMES}
    if math.isnan(out["alpha"]) or out["alpha"] < 0:
        out["alpha"] = None
    out["method"] = _method_name(out["method"])
    return out


def _verdict(d: _lib.SmDetection) -> str:
    if d.verdict == 1:
        return "found"
    return "unverified" if d.check < 0 else "not found"


def _need(lib: C.CDLL, name: str):
    if not hasattr(lib, name):
        raise _lib.LibraryNotFoundError(
            f"{_lib.library_path()} has no {name}: the library is older than this package; "
            "rebuild the library and reinstall the package together")
    return getattr(lib, name)


def version() -> str:
    """The shared library's version (``sm_version``), e.g. ``"0.1.0"``."""
    return _lib.load().sm_version().decode("ascii")


def embed_with_report(vertices: ArrayLike, faces: ArrayLike, key: Key, payload: Payload, *,
                      method: Optional[Any] = None, out: Optional[np.ndarray] = None,
                      max_msdm2: Optional[float] = None, **params: Any) -> EmbedResult:
    """Like :func:`embed`, also returning the :class:`EmbedReport`, the method used (the
    library's choice without ``method=``) and every parameter used (``.params``); with
    ``max_msdm2=`` also the MSDM2 reached (``.msdm2``) and the strength used
    (``.strength``)."""
    lib = _lib.load()
    v = _vertices(vertices)
    f = _faces(faces)
    bits = payload_bits(payload)
    if method is None and params:
        raise ValueError(_named_only("embed", params))
    library_chooses = method is None
    if max_msdm2 is not None:
        if not library_chooses:
            raise ValueError("max_msdm2 sets the strength of the library's choice of method; "
                             "it takes no method or parameters")
        budget = float(max_msdm2)
        if not (np.isfinite(budget) and budget > 0):
            raise ValueError(f"max_msdm2 must be a finite number > 0, not {max_msdm2!r}")
    if method is not None:
        params = dict(params, method=method)
    if library_chooses:
        p = _lib.default_params_struct(lib)  # receives the parameters used
    else:
        p = _params(params, bits=bits.size + _size("check_bits", params.get("check_bits", 0)))
    kbuf, klen = _key_buffer(key)
    n, stride, item = v.shape[0], _row_stride(v), v.itemsize

    if (out is not None and isinstance(out, np.ndarray) and out.dtype == v.dtype
            and out.shape == v.shape and out.flags.writeable
            and (n <= 1 or out.strides == (stride, item))):
        target = out  # the ABI writes straight into it (may alias the input)
    elif stride == 3 * item:
        target = np.empty((n, 3), dtype=v.dtype)
    else:  # same row stride as the input: the ABI writes in the input's layout
        raw = np.zeros(max(n * stride, 1), dtype=np.uint8)
        target = np.ndarray((n, 3), dtype=v.dtype, buffer=raw, strides=(stride, item))

    report = _lib.SmEmbedReport()
    reached, strength = None, None
    if max_msdm2 is not None:
        # The ABI takes double positions: a float32 input is widened, its result rounded back.
        v64 = np.ascontiguousarray(v, dtype=np.float64)
        t64 = np.empty((n, 3), dtype=np.float64)
        chosen, m, s = C.c_int32(-1), C.c_double(0.0), C.c_double(0.0)
        _check(_need(lib, "sm_embed_within_msdm2")(
            v64.ctypes.data, n, 24, f.ctypes.data, f.shape[0], C.addressof(kbuf), klen,
            bits.ctypes.data, bits.size, budget, t64.ctypes.data, C.byref(report),
            C.byref(m), C.byref(s), C.byref(chosen), C.byref(p)))
        target[...] = t64
        reached, strength = float(m.value), float(s.value)
    elif library_chooses:
        name = "sm_embed_recommended_f32" if v.dtype == np.float32 else "sm_embed_recommended"
        chosen, carriers = C.c_int32(-1), C.c_size_t(0)
        _check(_need(lib, name)(v.ctypes.data, n, stride, f.ctypes.data, f.shape[0],
                                C.addressof(kbuf), klen, bits.ctypes.data, bits.size,
                                target.ctypes.data, C.byref(report), C.byref(chosen),
                                C.byref(carriers), C.byref(p)))
    else:
        fn = lib.sm_embed_f32 if v.dtype == np.float32 else lib.sm_embed
        _check(fn(v.ctypes.data, n, stride, f.ctypes.data, f.shape[0], C.addressof(kbuf), klen,
                  bits.ctypes.data, bits.size, C.byref(p), target.ctypes.data,
                  C.byref(report)))
    if out is not None and target is not out:
        out[...] = target
        target = out
    rep = EmbedReport(report.bits, report.patches_used, report.capacity, report.iterations,
                      report.min_margin, bool(report.converged))
    used = _params_dict(p)
    return EmbedResult(target, rep, str(used["method"]), used, reached, strength)


def embed(vertices: ArrayLike, faces: ArrayLike, key: Key, payload: Payload, *,
          method: Optional[Any] = None, out: Optional[np.ndarray] = None,
          max_msdm2: Optional[float] = None, **params: Any) -> np.ndarray:
    """Embeds ``payload`` into a triangle mesh; returns the moved vertex positions.

    Defaults first: without ``method`` and parameters the library chooses
    (``sm_embed_recommended``): the surface method (the most robust at the lowest
    distortion; on a mesh it cannot carry the payload on, the next of cho-mean, spectral,
    cho-var that can, its output verified to read back, and on meshes of up to 300,000
    vertices strengthened 1.5 or 2 times where noise of 0.1 %, 9-bit quantisation or 5
    smoothing iterations would erase it, and below 10,000 vertices up to 3 times, then at a
    longer wavelength, where noise of 0.3 %, 8-bit quantisation, 10 smoothing iterations or
    simplification to half the faces would), with a 32-bit check value
    (:data:`DEFAULT_CHECK_BITS`) and zero padding in 64, 80 or 96 carriers (a 48-bit payload:
    80). :func:`detect` then needs only the key. The payload has 1 to 64 bits
    (:data:`MAX_DEFAULT_PAYLOAD_BITS`). :func:`embed_with_report` says which method was
    chosen (``.method``) and every parameter used (``.params``).

    To reproduce the paper, name the method: ``embed(..., method="spectral")`` is the paper's
    preset (:func:`default_params`: N = 70 patches, raw mode, as many carriers as payload
    bits), and detection then needs ``detect(..., bits=64, method="spectral")``. With a named
    method, parameter keywords (``patches``, ``check_bits``, ...) change its values over the
    paper's preset: raw mode unless ``check_bits`` is given, and raw mode's bits are never a
    verdict (``Detection.verdict == "unverified"``). Parameter keywords without ``method``
    raise ``ValueError`` (they used to select the paper's preset silently): name the method.

    Args:
        vertices: (n, 3) positions, ``float32`` or ``float64`` (other real dtypes are
            converted to ``float64``). Any row stride works without a copy as long as the 3
            coordinates of a row are adjacent, e.g. ``interleaved[:, :3]`` of an (n, 6)
            position+normal array; other layouts are copied first.
        faces: (m, 3) integer vertex indices; converted to contiguous ``uint32`` (no copy when
            already so).
        key: secret key, ``bytes`` or ``str`` (UTF-8). Detection needs the same key.
        payload: the bits to embed: ``bytes`` (8 bits per byte, MSB first), a hex ``str``
            (4 bits per digit, MSB first) or a sequence of 0/1. With a named method, its
            length plus ``check_bits`` sets ``bits`` unless ``bits`` is given (then, with
            check bits, the payload may be shorter: zero padding fills the carriers; in raw
            mode they must agree; else :class:`PayloadLengthError`).
        method: ``None`` (the library chooses, see above) or a name of :data:`METHODS`:
            ``"spectral"`` (the paper's), ``"cho-mean"``, ``"cho-var"``, ``"surface"``,
            ``"surface-sync"`` (survives cropping).
        out: optional array to write the result into (e.g. ``vertices`` itself, for in-place
            embedding into an interleaved buffer: only the 3 coordinates are written).
        max_msdm2: a perceptual budget (``sm_embed_within_msdm2``; only without ``method``
            and parameters): the library's choice of method at the strongest strength, at most
            its default, whose output is within this MSDM2 of the input (Lavoué 2011: 0 for
            no change, towards 1 very visible) and reads back, the surface method's moves
            masked by the surface's roughness (smooth regions move least); else
            :class:`PerceptualBudgetError` and nothing is written.
        **params: ``SmParams`` fields for the explicit path (see :func:`default_params`):
            ``patches``, ``layers``, ``bits``, ``strength``, ``threshold``, ``high_band``,
            ``alpha``, ``max_iterations``, ``min_patch_vertices``, ``min_piece_fraction``,
            ``segment_smoothing``, ``cho_strength``, ``cho_bins``, ``surface_wavelength``,
            ``surface_filter``, ``surface_margin``, ``sync_wavelength``, ``sync_filter``,
            ``sync_margin``, ``memory_budget`` (bytes),
            ``check_bits`` (c check bits after the payload: detection then tells this key's
            mark from any other with false-alarm probability below 2^-(c-1)). Detection
            needs the same values (``memory_budget`` aside).

    Returns:
        The watermarked positions, same dtype and shape as the (converted) input; for a
        strided input a view with the same row stride into a fresh buffer. Connectivity is
        unchanged.

    Raises:
        SpectralmarkError: a subclass per library status (``CapacityError``,
            ``NonFiniteError``, ``EmptyKeyError``, ...).
        TypeError, ValueError: arguments rejected before the call (unknown parameter, wrong
            shape or type, unknown method, bits not 0/1).

    The GIL is released during the computation (ctypes.CDLL), which may take seconds.
    """
    return embed_with_report(vertices, faces, key, payload, method=method, out=out,
                             max_msdm2=max_msdm2, **params).vertices


def detect(vertices: ArrayLike, faces: ArrayLike, key: Key, bits: Optional[int] = None, *,
           method: Optional[Any] = None, **params: Any) -> Detection:
    """Blind detection (without the original) of this key's watermark in a possibly edited
    copy, with the library's verdict.

    Defaults first: with only the key every method is read at each carrier count of the
    defaults (``sm_detect_any``), which finds a mark of :func:`embed` without a method, and of
    a method at its defaults with 32 check bits. ``bits=L``, the payload's length when known,
    restricts that key-only detection to the readings of an L-bit payload
    (``sm_detect_key``; the command line's ``detect --bits L``): fewer readings, a smaller
    ``p_false``. The result says which method found it (``.method``), the payload with its
    length (``.bits``, ``.payload``), the verdict, and ``p_false`` counted over every reading
    (``.readings``). No method is read unless it is named.

    A named method reads exactly that method, with the parameters given over the paper's
    preset (``sm_detect_verdict``): ``detect(..., bits=64, method="spectral")`` reads the
    paper's. There ``bits`` (default 64) is the method's carried bits (``SmParams.bits``: the
    payload, its check bits and padding; in raw mode the payload's length) and ``**params``
    must equal the embedding's (for a mark of the defaults:
    ``**embed_with_report(...).params``, which names its method). With ``check_bits=c``
    ``Detection.bits`` is the payload; in raw mode (``check_bits=0``, the paper's) the bits
    are reported with ``verdict == "unverified"``, never found. Parameter keywords without
    ``method`` raise ``ValueError`` (they used to select the paper's preset silently).

    Arguments and exceptions as in :func:`embed`. The GIL is released during the call.
    """
    lib = _lib.load()
    v = _vertices(vertices)
    f = _faces(faces)
    kbuf, klen = _key_buffer(key)
    d = _lib.SmDetection()
    if method is None and params:
        raise ValueError(_named_only("detect", params))
    if method is None:
        length = 0 if bits is None else _size("bits", bits)
        if bits is not None and length == 0:
            raise ValueError("bits is the payload's length, at least 1 (or None: any length)")
        cap = max(length, MAX_DEFAULT_PAYLOAD_BITS)
        found = np.zeros(cap, dtype=np.uint8)
        used, readings = C.c_int32(-1), C.c_size_t(0)
        mesh = (v.ctypes.data, v.shape[0], _row_stride(v), f.ctypes.data, f.shape[0],
                C.addressof(kbuf), klen)
        if length == 0:  # every length: sm_detect_any, which libraries before sm_detect_key have
            name = "sm_detect_any_f32" if v.dtype == np.float32 else "sm_detect_any"
            _check(_need(lib, name)(*mesh, cap, found.ctypes.data, C.byref(d), C.byref(used),
                                    C.byref(readings)))
        else:
            name = "sm_detect_key_f32" if v.dtype == np.float32 else "sm_detect_key"
            _check(_need(lib, name)(*mesh, length, cap, found.ctypes.data, C.byref(d),
                                    C.byref(used), C.byref(readings)))
        payload = found[:d.payload_bits]
        return Detection(payload, bits_to_hex(payload), np.zeros(0, dtype=np.float64),
                         d.min_margin, _verdict(d), d.score, d.p_score, d.p_false,
                         None if d.check < 0 else bool(d.check), np.zeros(0, dtype=np.uint8),
                         str(_method_name(used.value)), int(readings.value))
    if method is not None:
        params = dict(params, method=method)
    p = _params(params, bits=_size("bits", 64 if bits is None else bits))
    count = p.bits
    out_bits = np.zeros(max(count, 1), dtype=np.uint8)
    ratios = np.zeros(max(count, 1), dtype=np.float64)
    fn = lib.sm_detect_verdict_f32 if v.dtype == np.float32 else lib.sm_detect_verdict
    _check(fn(v.ctypes.data, v.shape[0], _row_stride(v), f.ctypes.data, f.shape[0],
              C.addressof(kbuf), klen, C.byref(p), count, out_bits.ctypes.data,
              ratios.ctypes.data, C.byref(d)))
    out_bits, ratios = out_bits[:count], ratios[:count]
    n = d.payload_bits
    return Detection(out_bits[:n], bits_to_hex(out_bits[:n]), ratios, d.min_margin,
                     _verdict(d), d.score, d.p_score, d.p_false,
                     None if d.check < 0 else bool(d.check), out_bits[n:],
                     str(_method_name(p.method)), 1)


def volume_moments(vertices: ArrayLike, faces: ArrayLike) -> Moments:
    """Volume moments and aligned frame of a mesh (``sm_volume_moments``): the alignment that
    embedding and detection use. Mesh arguments and exceptions as in :func:`embed`."""
    lib = _lib.load()
    v = _vertices(vertices)
    f = _faces(faces)
    m = _lib.SmMoments()
    fn = lib.sm_volume_moments_f32 if v.dtype == np.float32 else lib.sm_volume_moments
    _check(fn(v.ctypes.data, v.shape[0], _row_stride(v), f.ctypes.data, f.shape[0],
              C.byref(m)))
    return Moments(
        volume=m.volume,
        signed_volume=m.signed_volume,
        centre=np.array(m.centre[:], dtype=np.float64),
        second=np.array([row[:] for row in m.second], dtype=np.float64),
        axes=np.array([row[:] for row in m.axes], dtype=np.float64),
        eigenvalues=np.array(m.eigenvalues[:], dtype=np.float64),
        basis={0: "volume", 1: "surface"}.get(m.basis, str(m.basis)),
    )
