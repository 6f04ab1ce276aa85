"""Desired trajectories besides sinusoids: quintic point-to-point moves and user callables.

Both follow the :class:`~pinadapt.trajectories.base.Trajectory` protocol: ``sample(t)``
gives shape (m, order + 1), row i = [y_{d,i}, ẏ_{d,i}, ..., y_{d,i}^(order)]
(for an arm [q_d, q̇_d, q̈_d] in rad, rad/s, rad/s²).

* :class:`QuinticMoves`: rest-to-rest moves through waypoints q_0, q_1, ...,
  q_n; move k takes T_k seconds, q(t) = q_k + (q_{k+1} - q_k) s(τ),
  τ = (t - t_k)/T_k, with the quintic s(τ) = 10τ³ - 15τ⁴ + 6τ⁵ (zero velocity
  and acceleration at both ends, so y_d is C² and Assumption 2 holds). Before
  t = 0 and after the last move it holds the end point. Derivatives above the
  fifth are zero.
* :class:`CallableTrajectory`: a user function t -> array of shape (m, order + 1),
  checked at every sample (shape and finiteness), so a bad function is a
  :class:`~pinadapt.errors.TrajectoryError`, never a silent NaN in the loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, as_time, numeric_array, whole
from pinadapt.errors import PinadaptTypeError, TrajectoryError

FloatArray = NDArray[np.float64]

#: Coefficients of s(τ) = Σ c_k τ^k, k = 0..5 (the rest-to-rest quintic).
_QUINTIC = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])


def _quintic_derivatives(tau: float, order: int) -> FloatArray:
    """[s(τ), s'(τ), ..., s^(order)(τ)] for τ in [0, 1]."""
    out = np.zeros(order + 1)
    coeffs = _QUINTIC.copy()
    for k in range(order + 1):
        out[k] = float(np.polyval(coeffs[::-1], tau)) if coeffs.size else 0.0
        coeffs = coeffs[1:] * np.arange(1, coeffs.size)  # d/dτ
    return out


@dataclass(frozen=True)
class QuinticMoves:
    """Rest-to-rest quintic moves through ``waypoints`` (module docstring).

    Args:
        waypoints: q_0 .. q_n, shape (n + 1, m) [rad]; a shape (2, m) array is one move.
        durations: T_k of each move, shape (n,) or scalar [s], each > 0.
        order: highest derivative returned (2 for an arm).
    """

    waypoints: FloatArray
    durations: FloatArray | float
    order: int = 2
    _starts: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = numeric_array(self.waypoints, "waypoints")
        if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] < 1:
            raise TrajectoryError(f"waypoints: expected shape (n + 1, m) with n >= 1, got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise TrajectoryError(f"waypoints: expected finite values, got {pts.tolist()}")
        n = pts.shape[0] - 1
        dur_in = numeric_array(self.durations, "durations")
        if dur_in.ndim > 1 or dur_in.size not in (1, n):
            raise TrajectoryError(f"durations: expected a number or {n} values (one per move), got {dur_in.tolist()}")
        dur = np.broadcast_to(dur_in.ravel() if dur_in.ndim else dur_in, (n,)).copy()
        if not np.all(np.isfinite(dur)) or np.any(dur <= 0):
            raise TrajectoryError(f"durations: expected {n} finite values > 0 s, got {dur.tolist()}")
        whole(self.order, "order")
        object.__setattr__(self, "waypoints", pts)
        object.__setattr__(self, "durations", dur)
        object.__setattr__(self, "order", int(self.order))
        object.__setattr__(self, "_starts", np.concatenate([[0.0], np.cumsum(dur)]))

    @property
    def m(self) -> int:
        return int(self.waypoints.shape[1])

    @property
    def duration(self) -> float:
        """Total time of the moves [s] (the trajectory holds its end point afterwards)."""
        return float(self._starts[-1])

    def sample(self, t: float) -> FloatArray:
        if not isinstance(t, float):
            t = as_time(t)
        out = np.zeros((self.m, self.order + 1))
        if t <= 0.0 or t >= self.duration:
            out[:, 0] = self.waypoints[0] if t <= 0.0 else self.waypoints[-1]
            return out
        durations = np.asarray(self.durations)
        k = min(int(np.searchsorted(self._starts, t, side="right")) - 1, durations.size - 1)
        T = float(durations[k])
        s = _quintic_derivatives((t - self._starts[k]) / T, self.order)
        step = self.waypoints[k + 1] - self.waypoints[k]
        out[:] = step[:, None] * (s / T ** np.arange(self.order + 1))[None, :]
        out[:, 0] += self.waypoints[k]
        return out

    def describe(self) -> dict[str, object]:
        return {
            "kind": "quintic point-to-point moves",
            "formula": "q_k + (q_{k+1} - q_k)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t_k)/T_k; holds the ends",
            "waypoints_rad": self.waypoints.tolist(),
            "durations_s": np.asarray(self.durations).tolist(),
            "duration_s": self.duration,
        }

    def peak_rates(self) -> tuple[FloatArray, FloatArray]:
        """Closed-form peaks per joint: (max |q̇_d| [rad/s], max |q̈_d| [rad/s²]) = 15/8 Δ/T and 10/√3 Δ/T²."""
        step = np.abs(np.diff(self.waypoints, axis=0))
        T = np.asarray(self.durations)[:, None]
        return (15.0 / 8.0 * step / T).max(axis=0), (10.0 / math.sqrt(3.0) * step / T**2).max(axis=0)


def quintic_move(q_start: ArrayLike, q_goal: ArrayLike, duration: float, *, order: int = 2) -> QuinticMoves:
    """One rest-to-rest quintic move from ``q_start`` to ``q_goal`` (shape (m,) each, rad) in ``duration`` s.

    Raises:
        TrajectoryError, PinadaptTypeError, ShapeError: the ends are not two numeric vectors of one
            length, or ``duration`` is not a number > 0.
    """
    start = np.atleast_1d(numeric_array(q_start, "q_start"))
    goal = np.atleast_1d(numeric_array(q_goal, "q_goal"))
    if start.ndim != 1:
        raise TrajectoryError(f"q_start: expected shape (m,), got {start.shape}")
    as_array(goal, start.shape, "q_goal", finite=False)
    if isinstance(duration, (str, bytes, bool)) or np.ndim(duration) != 0:
        raise PinadaptTypeError(f"duration: expected a number > 0 [s], got {duration!r}")
    return QuinticMoves(np.vstack([start, goal]), duration, order=order)


@dataclass(frozen=True)
class CallableTrajectory:
    """y_d(t) from a user function, checked at every sample.

    Args:
        function: t [s] -> array of shape (m, order + 1): row i = [y_{d,i}, ẏ_{d,i}, ...]
            (rad, rad/s, rad/s² for an arm). The function must give exact derivatives;
            pinadapt does not differentiate numerically.
        m: number of outputs. order: highest derivative the function returns.
        period: its period [s], or None; duration: its length [s], or None. The
            default networks are placed over one period (or the duration).
        name: a label for summaries.
    """

    function: Callable[[float], ArrayLike]
    m: int
    order: int = 2
    period: float | None = None
    duration: float | None = None
    name: str = "user callable"

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise TrajectoryError(f"function: expected a callable t -> array (m, order + 1), got {self.function!r}")
        m, order = whole(self.m, "m", 1), whole(self.order, "order")
        for label in ("period", "duration"):
            value = getattr(self, label)
            if value is not None and not (math.isfinite(as_time(value, label)) and float(value) > 0):
                raise TrajectoryError(f"{label} must be a finite number > 0 s or None, got {value!r}")
        object.__setattr__(self, "m", m)
        object.__setattr__(self, "order", order)

    def sample(self, t: float) -> FloatArray:
        t = as_time(t)
        try:
            out = np.asarray(self.function(t), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"trajectory {self.name!r} at t = {t:.6g} s: not a numeric array: {exc}") from None
        expected = (self.m, self.order + 1)
        if out.shape != expected:
            raise TrajectoryError(
                f"trajectory {self.name!r} at t = {t:.6g} s: expected shape {expected}, got {out.shape}"
            )
        if not np.all(np.isfinite(out)):
            raise TrajectoryError(f"trajectory {self.name!r} at t = {t:.6g} s: not finite: {out.tolist()}")
        return out

    def describe(self) -> dict[str, object]:
        return {
            "kind": "user callable",
            "name": self.name,
            "function": getattr(self.function, "__qualname__", repr(self.function)),
            "period_s": self.period,
            "duration_s": self.duration,
        }
