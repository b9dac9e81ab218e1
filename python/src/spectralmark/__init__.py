"""spectralmark: blind, robust watermarking of triangle meshes, over the C library's ABI.

The library's defaults first: it chooses the method and adds a 32-bit check value, and
detection needs only the key::

    import numpy as np, spectralmark as sm
    marked = sm.embed(vertices, faces, b"secret", "5a17c0ffee20")    # 48 bits as hex
    found = sm.detect(marked, faces, b"secret")
    found.found, found.payload, found.method, found.p_false, found.readings

The paper's reproduction names the method (its preset: 64 bits, raw mode, no verdict)::

    marked = sm.embed(vertices, faces, b"secret", "c0ffee0123456789", method="spectral")
    read = sm.detect(marked, faces, b"secret", bits=64, method="spectral")

numpy in and out (float32 or float64, strided rows without a copy), one exception class per
library status (:mod:`spectralmark.errors`), the GIL released during every library call.
Adapters for trimesh and pymeshlab are in :mod:`spectralmark.adapters`.
"""

from ._core import (
    DEFAULT_CHECK_BITS,
    MAX_DEFAULT_PAYLOAD_BITS,
    METHODS,
    PARAM_NAMES,
    Detection,
    EmbedReport,
    EmbedResult,
    Moments,
    bits_to_hex,
    default_params,
    detect,
    embed,
    embed_with_report,
    payload_bits,
    version,
    volume_moments,
)
from ._lib import LibraryNotFoundError, library_path
from .errors import (
    ERRORS_BY_STATUS,
    BadCountError,
    BufferTooSmallError,
    CapacityError,
    DegenerateError,
    EigenFailureError,
    EmptyKeyError,
    EmptyMeshError,
    IndexOutOfRangeError,
    InvalidParameterError,
    NoVolumeError,
    NonFiniteError,
    NullPointerError,
    PanicError,
    PayloadLengthError,
    SpectralmarkError,
    TooFewVerticesError,
    UnstableError,
    MeshTooLargeError,
    MemoryBudgetError,
    PerceptualBudgetError,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_CHECK_BITS", "MAX_DEFAULT_PAYLOAD_BITS", "METHODS", "PARAM_NAMES", "Detection", "EmbedReport", "EmbedResult", "Moments",
    "bits_to_hex", "default_params", "detect", "embed", "embed_with_report", "payload_bits",
    "version", "volume_moments", "LibraryNotFoundError", "library_path", "ERRORS_BY_STATUS",
    "SpectralmarkError", "BadCountError", "BufferTooSmallError", "CapacityError",
    "DegenerateError", "EigenFailureError", "EmptyKeyError", "EmptyMeshError",
    "IndexOutOfRangeError", "InvalidParameterError", "NoVolumeError", "NonFiniteError",
    "NullPointerError", "PanicError", "PayloadLengthError", "TooFewVerticesError",
    "UnstableError", "MeshTooLargeError", "MemoryBudgetError", "PerceptualBudgetError",
]
