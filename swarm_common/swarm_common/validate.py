"""Argument normalisers shared by the ROS-free core.

Array convention (used everywhere in the core): one row per agent, one column per
component, i.e. an ``N x d`` float64 array. Weight / Laplacian matrices are ``N x N``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

__all__ = [
    "CoreValueError",
    "as_array",
    "as_square",
    "as_symmetric",
    "check_nonnegative",
    "check_positive",
]

FloatArray = npt.NDArray[np.float64]
_F64 = np.dtype(np.float64)
_SUM = np.add.reduce  # ndarray.sum without its Python wrapper (as_array runs in every control cycle)


class CoreValueError(ValueError):
    """Invalid argument to a core function; the message names the argument."""


def as_array(
    name: str,
    value: object,
    *,
    ndim: int | None = None,
    shape: Sequence[int | None] | None = None,
    finite: bool = True,
) -> FloatArray:
    """Convert ``value`` to a float64 array and check its shape.

    Args:
        name: argument name used in error messages.
        value: anything ``np.asarray`` accepts.
        ndim: required number of dimensions, if any.
        shape: required shape; ``None`` entries match any length.
        finite: reject NaN and infinities.

    Raises:
        CoreValueError: naming ``name``, the expected and the actual value.
    """
    if type(value) is np.ndarray and (value.dtype is _F64 or value.dtype == np.float64):
        arr: FloatArray = value  # the common case in the per-cycle code: nothing to convert
    else:
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise CoreValueError(f"{name}: expected an array of numbers, got {value!r}") from exc
    if ndim is not None and arr.ndim != ndim:
        raise CoreValueError(f"{name}: expected {ndim} dimensions, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:  # equal tuples: the common case, checked at once
        want = tuple(shape)
        mismatch = arr.ndim != len(want)
        if not mismatch:
            for w, a in zip(want, arr.shape, strict=True):
                if w is not None and w != a:
                    mismatch = True
                    break
        if mismatch:
            pretty = "(" + ", ".join("any" if w is None else str(w) for w in want) + ")"
            raise CoreValueError(f"{name}: expected shape {pretty}, got {arr.shape}")
    # a finite sum means finite entries (NaN and inf propagate); only a huge sum needs the full check
    if finite and not math.isfinite(_SUM(arr, None)) and not np.isfinite(arr).all():
        raise CoreValueError(f"{name}: expected finite values, got NaN or inf in {arr!r}")
    return arr


def as_square(name: str, value: object, n: int | None = None) -> FloatArray:
    """A finite ``n x n`` float64 matrix (any ``n`` if not given)."""
    arr = as_array(name, value, ndim=2)
    if arr.shape[0] != arr.shape[1] or (n is not None and arr.shape[0] != n):
        want = f"({n}, {n})" if n is not None else "a square matrix"
        raise CoreValueError(f"{name}: expected {want}, got shape {arr.shape}")
    return arr


def as_symmetric(name: str, value: object, n: int | None = None, *, atol: float = 1e-9) -> FloatArray:
    """A square matrix equal to its transpose within ``atol`` (relative to its scale)."""
    arr = as_square(name, value, n)
    scale = max(1.0, float(np.max(np.abs(arr)))) if arr.size else 1.0
    dev = float(np.max(np.abs(arr - arr.T))) if arr.size else 0.0
    if dev > atol * scale:
        raise CoreValueError(
            f"{name}: expected a symmetric matrix (a_ij == a_ji), got max |a_ij - a_ji| = {dev:.3g}"
        )
    return arr


def check_nonnegative(name: str, value: float) -> float:
    """A finite float >= 0."""
    v = float(value)
    if not np.isfinite(v) or v < 0.0:
        raise CoreValueError(f"{name}: expected a finite value >= 0, got {value!r}")
    return v


def check_positive(name: str, value: float) -> float:
    """A finite float > 0."""
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise CoreValueError(f"{name}: expected a finite value > 0, got {value!r}")
    return v
