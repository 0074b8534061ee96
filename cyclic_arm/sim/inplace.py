r"""Bounds tests and row views that allocate nothing, for the per-tick paths (the servo, the limit bookkeeping).

A 1 kHz loop in Python pays for every numpy call (about 0.5 µs each, whatever the size of a
few joints) and for every temporary. numpy's reductions (``np.all``, ``np.max``) cost 1.5–3 µs
each on arrays of a few entries, more than the work they check. :class:`Within` tests
lo ≤ x ≤ hi on every entry of a buffer with one ufunc pass and a comparison of two persistent
memoryviews (C code, no Python objects made): it clips x into a scratch buffer and asks whether
the clipped copy equals x. NaN never equals itself, so a NaN entry is never within.
:class:`RowViews` keeps the rows of an array as views made once: ``a[j]`` makes a new view
object at every call.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RowViews", "Within", "clip"]

try:  # numpy's clip ufunc: one pass for both bounds (the np.clip wrapper costs more than the work)
    from numpy._core.umath import clip
except ImportError:  # pragma: no cover - numpy < 2
    try:
        from numpy.core.umath import clip
    except ImportError:
        def clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, out: np.ndarray) -> np.ndarray:
            """min(max(x, lo), hi) into ``out``."""
            np.maximum(x, lo, out=out)
            return np.minimum(out, hi, out=out)


class Within:
    """Whether every entry of the buffer ``x`` lies in [lo, hi] (not NaN), without allocating.

    ``x`` is the caller's own float buffer, filled before each call; ``lo`` and ``hi`` are arrays
    that broadcast to it, which the caller may change in place between calls, or floats.

    Args:
        x: the float64 buffer tested at each call (C-contiguous).
        lo, hi: the bounds, inclusive.
    """

    def __init__(self, x: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float) -> None:
        if x.dtype != np.float64 or not x.flags.c_contiguous:
            raise TypeError("Within tests a C-contiguous float64 buffer")
        # a float bound becomes an array once: the ufunc would convert it at every call, allocating
        self.x, self.lo, self.hi = x, _array(lo, x.shape), _array(hi, x.shape)
        self._clipped = np.zeros_like(x)
        self._x_view, self._clipped_view = memoryview(x), memoryview(self._clipped)

    def __call__(self) -> bool:
        """lo ≤ x ≤ hi on every entry (False on any NaN)."""
        clip(self.x, self.lo, self.hi, out=self._clipped)
        return self._x_view == self._clipped_view


def _array(bound: np.ndarray | float, shape: tuple[int, ...]) -> np.ndarray:
    """A bound as an array: itself when it is a float64 array, else filled to ``shape``."""
    if isinstance(bound, np.ndarray) and bound.dtype == np.float64:
        return bound
    return np.full(shape, float(bound))


class RowViews:
    """The rows of an array as views, made once (``array[j]`` makes a new view object at every call).

    Making them costs about 0.1 µs a row, once; a caller keeps the RowViews of an array it meets again.

    Args:
        array: the array whose rows are handed out.
        owner: the buffer the rows live in, by which a caller may recognise the same rows again
            (default ``array``).

    Attributes:
        rows: the views, ``rows[j]`` is ``array[j]``.
    """

    __slots__ = ("array", "owner", "rows", "shape")

    def __init__(self, array: np.ndarray, owner: np.ndarray | None = None) -> None:
        self.array, self.owner, self.shape = array, array if owner is None else owner, array.shape
        self.rows: list[np.ndarray] = list(array)
