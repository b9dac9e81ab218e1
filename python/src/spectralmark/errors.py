"""Exceptions carrying the library's ``SmStatus``.

Every failure reported by the C library raises a subclass of :class:`SpectralmarkError`, chosen
by status (for instance :class:`CapacityError` for ``SM_ERR_CAPACITY``), with ``.status`` (the
int), ``.name`` (``"SM_ERR_CAPACITY"``) and the library's own message (``sm_status_message``).
Arguments Python can reject before calling the library (wrong type, wrong shape, unknown
parameter name or method) raise :class:`TypeError` or :class:`ValueError` instead.
"""

from __future__ import annotations

from typing import Dict, Optional, Type

STATUS_NAMES: Dict[int, str] = {
    0: "SM_OK",
    1: "SM_ERR_NULL_POINTER",
    2: "SM_ERR_BAD_COUNT",
    3: "SM_ERR_INDEX_OUT_OF_RANGE",
    4: "SM_ERR_NON_FINITE",
    5: "SM_ERR_DEGENERATE",
    6: "SM_ERR_NO_VOLUME",
    7: "SM_ERR_TOO_FEW_VERTICES",
    8: "SM_ERR_CAPACITY",
    9: "SM_ERR_PAYLOAD_LENGTH",
    10: "SM_ERR_EMPTY_KEY",
    11: "SM_ERR_INVALID_PARAMETER",
    12: "SM_ERR_EIGEN_FAILURE",
    13: "SM_ERR_BUFFER_TOO_SMALL",
    14: "SM_ERR_EMPTY_MESH",
    15: "SM_ERR_PANIC",
    16: "SM_ERR_UNSTABLE",
    17: "SM_ERR_MESH_TOO_LARGE",
    18: "SM_ERR_MEMORY_BUDGET",
    19: "SM_ERR_CANCELLED",
    20: "SM_ERR_PARAMS_STRUCT",
    21: "SM_ERR_PERCEPTUAL_BUDGET",
}


class SpectralmarkError(Exception):
    """A failure reported by the spectralmark library.

    Attributes:
        status: the ``SmStatus`` value (an int, never 0).
        name: its C name, e.g. ``"SM_ERR_CAPACITY"`` (``"SM_ERR_UNKNOWN_<n>"`` for a status
            newer than this package).
        message: the library's description (``sm_status_message``).
        detail: optional context added by the Python layer.
    """

    status: int
    name: str
    message: str
    detail: Optional[str]

    def __init__(self, status: int, message: str, detail: Optional[str] = None) -> None:
        self.status = int(status)
        self.name = STATUS_NAMES.get(self.status, f"SM_ERR_UNKNOWN_{self.status}")
        self.message = message
        self.detail = detail
        text = f"{self.name} ({self.status}): {message}"
        if detail:
            text += f" [{detail}]"
        super().__init__(text)


class NullPointerError(SpectralmarkError):
    """SM_ERR_NULL_POINTER."""


class BadCountError(SpectralmarkError):
    """SM_ERR_BAD_COUNT: a count or stride is invalid."""


class IndexOutOfRangeError(SpectralmarkError):
    """SM_ERR_INDEX_OUT_OF_RANGE: a triangle refers to a vertex that does not exist."""


class NonFiniteError(SpectralmarkError):
    """SM_ERR_NON_FINITE: a coordinate is NaN or infinite."""


class DegenerateError(SpectralmarkError):
    """SM_ERR_DEGENERATE: every triangle has zero area."""


class NoVolumeError(SpectralmarkError):
    """SM_ERR_NO_VOLUME: no volume nor area to define the aligned frame."""


class TooFewVerticesError(SpectralmarkError):
    """SM_ERR_TOO_FEW_VERTICES: too few vertices for the requested bits."""


class CapacityError(SpectralmarkError):
    """SM_ERR_CAPACITY: fewer usable patches than requested bits."""


class PayloadLengthError(SpectralmarkError):
    """SM_ERR_PAYLOAD_LENGTH: the payload length differs from ``bits``."""


class EmptyKeyError(SpectralmarkError):
    """SM_ERR_EMPTY_KEY."""


class InvalidParameterError(SpectralmarkError):
    """SM_ERR_INVALID_PARAMETER: a parameter is out of range."""


class EigenFailureError(SpectralmarkError):
    """SM_ERR_EIGEN_FAILURE: a patch's spectral decomposition did not converge."""


class BufferTooSmallError(SpectralmarkError):
    """SM_ERR_BUFFER_TOO_SMALL."""


class EmptyMeshError(SpectralmarkError):
    """SM_ERR_EMPTY_MESH: no vertices or no triangles."""


class PanicError(SpectralmarkError):
    """SM_ERR_PANIC: an internal error of the library; please report it."""


class UnstableError(SpectralmarkError):
    """SM_ERR_UNSTABLE: the watermark would not read back; fewer bits or patches may work."""


class MeshTooLargeError(SpectralmarkError):
    """SM_ERR_MESH_TOO_LARGE: more than 2^26 vertices or 2^27 triangles."""


class MemoryBudgetError(SpectralmarkError):
    """SM_ERR_MEMORY_BUDGET: the call would need more memory than ``memory_budget``."""


class PerceptualBudgetError(SpectralmarkError):
    """SM_ERR_PERCEPTUAL_BUDGET: no strength carries the payload within ``max_msdm2``."""


ERRORS_BY_STATUS: Dict[int, Type[SpectralmarkError]] = {
    1: NullPointerError,
    2: BadCountError,
    3: IndexOutOfRangeError,
    4: NonFiniteError,
    5: DegenerateError,
    6: NoVolumeError,
    7: TooFewVerticesError,
    8: CapacityError,
    9: PayloadLengthError,
    10: EmptyKeyError,
    11: InvalidParameterError,
    12: EigenFailureError,
    13: BufferTooSmallError,
    14: EmptyMeshError,
    15: PanicError,
    16: UnstableError,
    17: MeshTooLargeError,
    18: MemoryBudgetError,
    21: PerceptualBudgetError,
}


def error_for(status: int, message: str, detail: Optional[str] = None) -> SpectralmarkError:
    """The exception instance for a failing status."""
    return ERRORS_BY_STATUS.get(int(status), SpectralmarkError)(status, message, detail)
