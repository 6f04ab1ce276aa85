"""Named checks on user input: shapes, finiteness and ranges.

Public functions validate with these; private fast paths do not. No
``assert`` is used on user input.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt.errors import DesignConstantError, NonFiniteError, PinadaptTypeError, ShapeError

FloatArray = NDArray[np.float64]
_FLOAT64 = np.dtype(np.float64)

#: The sane ranges of a run's loop rate [Hz] and steady-state bound [deg], the same in the
#: library (:func:`pinadapt.setup`) and on the command line: a loop slower than 1 Hz cannot hold an
#: arm, one above 1 MHz is beyond any drive; a bound of a full turn or of a micro-degree is no spec.
RATE_RANGE_HZ = (1.0, 1e6)
BOUND_RANGE_DEG = (1e-6, 360.0)  # numpy's float64 descriptor (a singleton): an identity test is the fast path


def as_array(value: ArrayLike, shape: tuple[int, ...], name: str, *, finite: bool = True) -> FloatArray:
    """Return ``value`` as a float64 array of exactly ``shape``.

    Raises:
        ShapeError: the shape differs (message names ``name`` and both shapes).
        NonFiniteError: ``finite`` and the array holds NaN or inf.
        PinadaptTypeError: the value is not numeric (None, text, bools, complex
            numbers and objects are not numbers here, even where numpy would convert them).
    """
    arr = numeric_array(value, name, shape)
    if arr.shape != shape:
        raise ShapeError(name, tuple(arr.shape), shape)
    if finite and not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name}: expected finite values, got {arr.tolist()}")
    return arr


def numeric_array(value: ArrayLike, name: str, shape: tuple[int, ...] | None = None) -> FloatArray:
    """``value`` as a float64 array if it holds real numbers (ints or floats), else PinadaptTypeError."""
    expected = "a numeric array" + ("" if shape is None else f" of shape {shape}")
    if value is None or isinstance(value, (str, bytes)):
        raise PinadaptTypeError(f"{name}: expected {expected}, got {type(value).__name__} {value!r}")
    if type(value) is np.ndarray and value.dtype is _FLOAT64:
        return value
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise PinadaptTypeError(f"{name}: expected {expected}: {exc}") from None
    if raw.dtype.kind not in "iuf":
        raise PinadaptTypeError(f"{name}: expected {expected}, got values of dtype {raw.dtype}")
    return raw.astype(np.float64, copy=False)


def positive(value: float, name: str) -> float:
    """Return ``value`` as float, raising DesignConstantError unless finite and > 0."""
    v = _as_float(value, name)
    if not (math.isfinite(v) and v > 0.0):
        raise DesignConstantError(name, value, "> 0")
    return v


def nonnegative(value: float, name: str) -> float:
    """Return ``value`` as float, raising DesignConstantError unless finite and >= 0."""
    v = _as_float(value, name)
    if not (math.isfinite(v) and v >= 0.0):
        raise DesignConstantError(name, value, ">= 0")
    return v


def positive_vector(value: float | Sequence[float] | FloatArray, size: int, name: str) -> FloatArray:
    """Broadcast a scalar or a length-``size`` sequence to a positive vector of shape (size,)."""
    arr = numeric_array(value, name)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ShapeError(name, tuple(arr.shape), (size,))
    for i, v in enumerate(arr):
        if not (math.isfinite(v) and v > 0.0):
            raise DesignConstantError(f"{name}[{i}]", float(v), "> 0")
    return arr


def in_range(value: float, name: str, low: float, high: float, unit: str) -> float:
    """Return ``value`` as float, raising DesignConstantError unless finite and in [low, high] ``unit``."""
    v = _as_float(value, name)
    if not (math.isfinite(v) and low <= v <= high):
        raise DesignConstantError(name, value, f"in [{low:g}, {high:g}] {unit}")
    return v


def whole(value: object, name: str, least: int = 0) -> int:
    """Return ``value`` as int, raising a PinadaptError unless it is a whole number >= ``least``."""
    if isinstance(value, (bool, str, bytes)) or not isinstance(value, (int, np.integer, float, np.floating)):
        raise PinadaptTypeError(f"{name}: expected a whole number, got {type(value).__name__} {value!r}")
    if not (math.isfinite(float(value)) and float(value) == int(value)) or int(value) < least:
        raise DesignConstantError(name, value, f"a whole number >= {least}")
    return int(value)


def as_time(value: object, name: str = "t") -> float:
    """A time [s] as float: a real number (not bool or text), else PinadaptTypeError naming ``name``."""
    if isinstance(value, (bool, str, bytes)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise PinadaptTypeError(f"{name}: expected a time in s (a number), got {type(value).__name__} {value!r}")
    return float(value)


def _as_float(value: object, name: str) -> float:
    if isinstance(value, bool):
        raise PinadaptTypeError(f"{name}: expected a number, got bool {value!r}")
    if isinstance(value, (str, bytes)):
        raise PinadaptTypeError(f"{name}: expected a number, got text {value!r}")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise PinadaptTypeError(f"{name}: expected a number, got {value!r}") from None
