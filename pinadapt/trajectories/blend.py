"""A start without a jump, and a trajectory in scaled coordinates.

:class:`BlendedStart` is the reference the controller follows: it starts at
the measured initial state and blends into the desired trajectory y_d over
``duration`` seconds,

    r(t) = y_d(t) + c_0 h_0(s) + c_1 h_1(s) + c_2 h_2(s),   s = t / t_b ∈ [0, 1],

with c_0 = q(0) - y_d(0), c_1 = q̇(0) - ẏ_d(0), c_2 = -ÿ_d(0) and the quintic
Hermite shapes h_0 = 1 - 10s³ + 15s⁴ - 6s⁵, h_1 = t_b (s - 6s³ + 8s⁴ - 3s⁵),
h_2 = t_b² (s²/2 - 3s³/2 + 3s⁴/2 - s⁵/2). So r(0) = q(0), ṙ(0) = q̇(0),
r̈(0) = 0 (an arm at rest is not accelerating yet), and r, ṙ, r̈ join y_d with
no jump at t_b; r = y_d from t_b on. The error the controller sees starts at
zero, so the law asks for no large torque at t = 0. Assumption 2 holds for r
(bounded, with bounded known derivatives).

:class:`MappedTrajectory` is P y_d(t) for a constant matrix P (every
derivative mapped alike): the desired trajectory in the coordinates z = P q
of :mod:`pinadapt.control.actuated`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.errors import DesignConstantError
from pinadapt.trajectories.base import Trajectory

FloatArray = NDArray[np.float64]

__all__ = ["DEFAULT_BLEND_S", "BlendedStart", "MappedTrajectory", "blended"]

#: Default blend duration [s]: short of the paper's window start (1 s) with room to settle.
DEFAULT_BLEND_S = 0.8

# coefficients (in s, lowest power first) of h_0, h_1 / t_b, h_2 / t_b²
_SHAPES = (
    np.array([1.0, 0.0, 0.0, -10.0, 15.0, -6.0]),
    np.array([0.0, 1.0, 0.0, -6.0, 8.0, -3.0]),
    np.array([0.0, 0.0, 0.5, -1.5, 1.5, -0.5]),
)


class BlendedStart:
    """r(t): from the measured (q(0), q̇(0)) into ``base`` over ``duration`` s (module docstring).

    Args:
        base: y_d(t), order >= 2.
        q0: measured initial positions, shape (m,) [rad].
        qdot0: measured initial velocities, shape (m,) [rad/s].
        duration: t_b [s], > 0.
    """

    def __init__(self, base: Trajectory, q0: ArrayLike, qdot0: ArrayLike, duration: float = DEFAULT_BLEND_S) -> None:
        if base.order < 2:
            raise DesignConstantError("trajectory.order", base.order, ">= 2 for a blended start")
        if not (np.isfinite(duration) and duration > 0):
            raise DesignConstantError("blend duration", duration, "> 0 s")
        self.base = base
        self.duration = float(duration)
        m = base.m
        d0 = base.sample(0.0)
        q = as_array(q0, (m,), "q0")
        v = as_array(qdot0, (m,), "qdot0")
        self._c = np.stack([q - d0[:, 0], v - d0[:, 1], -d0[:, 2]], axis=1)  # (m, 3)
        # derivative tables: _poly[j][k] = coefficients of d^k h_j / ds^k
        self._poly = []
        for j, p in enumerate(_SHAPES):
            rows = [p * self.duration**j]
            for _ in range(base.order):
                prev = rows[-1]
                rows.append(np.append(prev[1:] * np.arange(1, prev.size), 0.0))
            self._poly.append(rows)

    @property
    def m(self) -> int:
        return self.base.m

    @property
    def order(self) -> int:
        return self.base.order

    @property
    def period(self) -> float | None:
        return getattr(self.base, "period", None)

    def sample(self, t: float) -> FloatArray:
        d = np.array(self.base.sample(t), dtype=np.float64)
        if t >= self.duration:
            return d
        s = max(float(t), 0.0) / self.duration
        powers = s ** np.arange(6)
        for j in range(3):
            for k in range(self.order + 1):
                d[:, k] += self._c[:, j] * (float(self._poly[j][k] @ powers) / self.duration**k)
        return d

    def describe(self) -> dict[str, object]:
        return {
            "kind": "blended start",
            "blend_s": self.duration,
            "from": "the measured initial state (q(0), q̇(0)), r̈(0) = 0",
            "shape": "quintic Hermite (r, ṙ, r̈ continuous at the blend's end)",
            "base": self.base.describe(),
        }


def blended(base: Trajectory, q0: ArrayLike, qdot0: ArrayLike, duration: float | None) -> Trajectory:
    """``BlendedStart`` for duration > 0, else ``base`` itself (the unblended start)."""
    if duration is None or duration <= 0:
        return base
    return BlendedStart(base, q0, qdot0, duration)


class MappedTrajectory:
    """P y_d(t): every derivative of ``base`` mapped by the constant matrix P, shape (m, m)."""

    def __init__(self, base: Trajectory, matrix: ArrayLike) -> None:
        self.base = base
        self.matrix = as_array(matrix, (base.m, base.m), "matrix")

    @property
    def m(self) -> int:
        return self.base.m

    @property
    def order(self) -> int:
        return self.base.order

    @property
    def period(self) -> float | None:
        return getattr(self.base, "period", None)

    @property
    def duration(self) -> float | None:
        return getattr(self.base, "duration", None)

    def sample(self, t: float) -> FloatArray:
        out: FloatArray = self.matrix @ np.asarray(self.base.sample(t), dtype=np.float64)
        return out

    def describe(self) -> dict[str, Any]:
        return {"kind": "mapped", "matrix": self.matrix.tolist(), "base": self.base.describe()}
