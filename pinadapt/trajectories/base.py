"""Desired trajectories y_d(t) with their derivatives (Assumption 2).

A trajectory gives, at time t [s], an array of shape (m, order + 1):
row i is [y_{d,i}, ẏ_{d,i}, ..., y_{d,i}^(order)], the layout the controller
takes as ``desired`` (see :mod:`pinadapt.control.layout`). For an arm order = 2 and
the rows are [q_d, q̇_d, q̈_d] per joint, in rad, rad/s, rad/s².
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, as_time, numeric_array
from pinadapt.errors import TrajectoryError

FloatArray = NDArray[np.float64]


class Trajectory(Protocol):
    """y_d(t) and its derivatives up to ``order``."""

    @property
    def m(self) -> int:
        """Number of outputs."""
        ...

    @property
    def order(self) -> int:
        """Highest derivative given (r̄ = max r_i)."""
        ...

    def sample(self, t: float) -> FloatArray:
        """Shape (m, order + 1) at time t [s]."""
        ...

    def describe(self) -> dict[str, object]:
        """Plain-data description for summaries."""
        ...


@dataclass(frozen=True)
class Sinusoid:
    """y_{d,i}(t) = offset_i + A_i cos(2π f_i t + φ_i), per output.

    Args:
        amplitude: A_i, shape (m,) [rad].
        frequency: f_i, shape (m,) or scalar [Hz].
        phase: φ_i, shape (m,) or scalar [rad].
        offset: shape (m,) or scalar [rad] (the home pose).
        order: highest derivative returned (2 for an arm).
    """

    amplitude: FloatArray
    frequency: FloatArray | float = 1.0
    phase: FloatArray | float = 0.0
    offset: FloatArray | float = 0.0
    order: int = 2
    _omega: FloatArray = field(init=False, repr=False, compare=False)
    _terms: tuple[FloatArray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        amp = np.atleast_1d(numeric_array(self.amplitude, "amplitude"))
        if amp.ndim != 1 or amp.size == 0:
            raise TrajectoryError(f"amplitude: expected shape (m,), got {amp.shape}")
        shape = amp.shape
        for name in ("frequency", "phase", "offset"):
            try:
                val = np.broadcast_to(numeric_array(getattr(self, name), name), shape).copy()
            except ValueError:  # not broadcastable
                raise TrajectoryError(f"{name}: expected a number or shape {shape}") from None
            as_array(val, shape, name)
            object.__setattr__(self, name, val)
        as_array(amp, shape, "amplitude")
        if np.any(np.asarray(self.frequency) < 0):
            raise TrajectoryError(f"frequency must be >= 0 Hz, got {np.asarray(self.frequency).tolist()}")
        if int(self.order) < 0:
            raise TrajectoryError(f"order must be >= 0, got {self.order}")
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "order", int(self.order))
        object.__setattr__(self, "_omega", 2.0 * np.pi * np.asarray(self.frequency))
        # the factors of sample() that do not depend on t (the same operations, in the same order)
        k = np.arange(self.order + 1)
        omega_col = self._omega[:, None]
        object.__setattr__(
            self,
            "_terms",
            (
                omega_col,
                np.asarray(self.phase)[:, None],
                k[None, :] * (np.pi / 2),
                amp[:, None] * omega_col ** k[None, :],
            ),
        )

    @property
    def m(self) -> int:
        return int(self.amplitude.size)

    @property
    def period(self) -> float:
        """Common period [s] when all frequencies are commensurate with the lowest; 1/f_min."""
        f = np.asarray(self.frequency)
        pos = f[f > 0]
        return float(1.0 / pos.min()) if pos.size else 1.0

    def sample(self, t: float) -> FloatArray:
        if not isinstance(t, float):  # a Python or numpy float is the fast path
            t = as_time(t)
        omega_col, phase_col, quarter_turns, scale = self._terms
        arg = omega_col * t + phase_col + quarter_turns  # 2π f t + φ + k π/2
        out = scale * np.cos(arg)  # A ω^k cos(...): the k-th derivative
        out[:, 0] += self.offset  # an array after __post_init__
        return out

    def describe(self) -> dict[str, object]:
        return {
            "kind": "sinusoid",
            "formula": "offset + amplitude*cos(2*pi*frequency*t + phase)",
            "amplitude_rad": self.amplitude.tolist(),
            "frequency_hz": np.asarray(self.frequency).tolist(),
            "phase_rad": np.asarray(self.phase).tolist(),
            "offset_rad": np.asarray(self.offset).tolist(),
        }


def paper_trajectory() -> Sinusoid:
    """q_d = [30° cos 2πt, 45° cos 2πt] (87)."""
    return Sinusoid(amplitude=np.radians([30.0, 45.0]), frequency=1.0)


def sample_many(trajectory: Trajectory, times: ArrayLike) -> FloatArray:
    """Stack samples: times shape (N,) to shape (N, m, order + 1)."""
    ts = np.asarray(times, dtype=np.float64).ravel()
    return (
        np.stack([trajectory.sample(float(t)) for t in ts])
        if ts.size
        else np.zeros((0, trajectory.m, trajectory.order + 1))
    )
