"""The run guard: end a simulation whose state leaves Ω, or that runs too long, with a reason.

The paper's guarantees hold while x stays in the compact set Ω (Assumptions 1
and 5, Theorem 2). A plant far outside the design assumptions (a payload many
times the arm's own mass, say) can leave it, and then a simulation may
diverge or, in continuous time, crawl with ever smaller steps. The guard
checks, after every control sample (sampled mode) or every right-hand-side
evaluation (continuous mode), that

    |e_i| = |q_i - q_d,i| <= max_error_rad,   |q̇_i| <= max_velocity_rad_s,
    wall time <= max_wall_s,

and otherwise ends the run: :func:`~pinadapt.sim.simulate.simulate` returns the
samples so far with ``completed = False`` and the reason in ``failure`` (the
summary then reports spec not met with that reason). The guard is off unless
passed (``simulate(guard=RunGuard())``); ``pinadapt sweep`` always uses one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import positive
from pinadapt.errors import PinadaptError

FloatArray = NDArray[np.float64]

#: Defaults: half a turn of tracking error, 100 rad/s (≈ 7× the two-link arm's
#: URDF velocity limit of 15 rad/s), two minutes of wall time per run.
DEFAULT_MAX_ERROR_RAD = math.pi
DEFAULT_MAX_VELOCITY_RAD_S = 100.0
DEFAULT_MAX_WALL_S = 120.0


class GuardTrippedError(PinadaptError, RuntimeError):
    """The run left Ω or its time budget (raised inside the integrator, caught by simulate)."""


@dataclass(frozen=True)
class RunGuard:
    """Limits that end a run (module docstring).

    Attributes:
        max_error_rad: largest admissible |e_i| [rad]; ``math.inf``: no limit.
        max_velocity_rad_s: largest admissible |q̇_i| [rad/s]; ``math.inf``: no limit.
        max_wall_s: wall-clock budget of one run [s].
    """

    max_error_rad: float = DEFAULT_MAX_ERROR_RAD
    max_velocity_rad_s: float = DEFAULT_MAX_VELOCITY_RAD_S
    max_wall_s: float = DEFAULT_MAX_WALL_S

    def __post_init__(self) -> None:
        for name in ("max_error_rad", "max_velocity_rad_s", "max_wall_s"):
            value = getattr(self, name)
            if name != "max_wall_s" and isinstance(value, float) and value == math.inf:
                continue  # no limit on this one (a wall-time-only guard: RunGuard.wall_time_only)
            object.__setattr__(self, name, positive(value, f"guard {name}"))

    @classmethod
    def wall_time_only(cls, max_wall_s: float) -> RunGuard:
        """A guard that ends a run only when it exceeds ``max_wall_s`` [s] of wall time (or its state is not finite)."""
        return cls(max_error_rad=math.inf, max_velocity_rad_s=math.inf, max_wall_s=max_wall_s)

    def check(self, t: float, q: FloatArray, qdot: FloatArray, q_d: FloatArray, started: float) -> str | None:
        """The reason to stop at time t [s] (q, q̇, q_d shape (m,)), or None; ``started`` is a perf_counter()."""
        if self.max_error_rad == math.inf and self.max_velocity_rad_s == math.inf:  # wall time only: cheap
            wall = time.perf_counter() - started
            if wall > self.max_wall_s:
                return (
                    f"wall time {wall:.1f} s exceeded the run guard max_wall_s = {self.max_wall_s:g} s at t={t:.6g} s"
                )
            return None
        e = np.abs(q - q_d)
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(qdot))):
            return f"state not finite at t={t:.6g} s"
        i = int(np.argmax(e))
        if e[i] > self.max_error_rad:
            return (
                f"left Ω at t={t:.6g} s: |e_{i}| = {e[i]:.4g} rad > {self.max_error_rad:.4g} rad "
                "(run guard max_error_rad)"
            )
        v = np.abs(qdot)
        j = int(np.argmax(v))
        if v[j] > self.max_velocity_rad_s:
            return (
                f"left Ω at t={t:.6g} s: |qdot_{j}| = {v[j]:.4g} rad/s > {self.max_velocity_rad_s:.4g} rad/s "
                "(run guard max_velocity_rad_s)"
            )
        return self._wall_reason(t, started)

    def _wall_reason(self, t: float, started: float) -> str | None:
        wall = time.perf_counter() - started
        if wall > self.max_wall_s:
            return f"wall time {wall:.1f} s exceeded the run guard max_wall_s = {self.max_wall_s:g} s at t={t:.6g} s"
        return None

    def describe(self) -> dict[str, Any]:
        """Plain data with units."""
        return {
            "max_error_rad": self.max_error_rad,
            "max_velocity_rad_s": self.max_velocity_rad_s,
            "max_wall_s": self.max_wall_s,
        }
