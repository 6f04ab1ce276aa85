"""Joint reflexes: the position and velocity limits that stop an arm, as a real arm's controller does.

A torque-controlled arm's own controller stops the arm when a joint leaves its position range or
moves faster than its velocity limit (Franka's FCI calls these reflexes), whatever the user's
controller commands. :class:`JointReflexes` holds those limits and tells whether a state (q, q̇)
violates them; the robot server (:mod:`pinadapt.realtime.server`) and the wall-clock loop
(:mod:`pinadapt.realtime.loop`) both use it. It reads a model's ``lower_limit``,
``upper_limit``, ``velocity_limit`` and ``continuous`` (a :class:`~pinadapt.plant.robot.RobotModel`
has them; the URDF's limits), never evaluates the model and imports no plant.

Units: rad, rad/s. A joint without a limit (a continuous joint's position, a velocity limit that
is missing, zero or not finite in the URDF) is not covered by that reflex, and
:meth:`JointReflexes.uncovered` names it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.errors import ConfigError

FloatArray = NDArray[np.float64]

#: Defaults: the URDF's position limits (no margin) and 1 × its velocity limits.
REFLEX_DEFAULTS: dict[str, Any] = {"position_margin_rad": 0.0, "velocity_factor": 1.0}


@dataclass(frozen=True)
class JointReflexes:
    """Per-joint position range [lower, upper] [rad] and speed limit [rad/s]; ±inf where none.

    Attributes:
        lower, upper: shape (m,) [rad]; -inf / inf for a joint without a position reflex.
        velocity: shape (m,) [rad/s], > 0; inf for a joint without a velocity reflex.
        names: the joints' names, for the stop reason.
    """

    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    names: tuple[str, ...]

    @classmethod
    def from_model(
        cls,
        robot: Any,
        *,
        position: bool = True,
        margin_rad: float = REFLEX_DEFAULTS["position_margin_rad"],
        velocity_factor: float | None = REFLEX_DEFAULTS["velocity_factor"],
    ) -> JointReflexes | None:
        """The reflexes of a model's URDF limits; None if neither reflex is on.

        Args:
            robot: has ``lower_limit``, ``upper_limit``, ``velocity_limit`` (shape (m,)) and
                optionally ``continuous`` and ``joint_names``.
            position: stop when a joint leaves [lower + margin, upper - margin].
            margin_rad: the margin inside the URDF's position limits [rad], >= 0.
            velocity_factor: stop when |q̇_i| exceeds this × the URDF's velocity limit (> 0); None: off.

        Raises:
            ConfigError: a negative or non-finite margin, a margin that empties a joint's range,
                a velocity factor that is not a positive finite number.
        """
        if not position and velocity_factor is None:
            return None
        lower = np.asarray(robot.lower_limit, dtype=np.float64).ravel().copy()
        upper = np.asarray(robot.upper_limit, dtype=np.float64).ravel().copy()
        m = lower.size
        names = tuple(getattr(robot, "joint_names", None) or [f"joint {i + 1}" for i in range(m)])
        cont = getattr(robot, "continuous", None)
        continuous = np.zeros(m, dtype=bool) if cont is None else np.asarray(cont, dtype=bool).ravel()
        margin = float(margin_rad)
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ConfigError(f"position reflex margin {margin_rad!r} rad: expected a finite number >= 0")
        if position:
            bounded = ~continuous & np.isfinite(lower) & np.isfinite(upper)
            lower = np.where(bounded, lower + margin, -np.inf)
            upper = np.where(bounded, upper - margin, np.inf)
            empty = [names[i] for i in range(m) if bounded[i] and not lower[i] < upper[i]]
            if empty:
                raise ConfigError(
                    f"position reflex margin {math.degrees(margin):g} deg leaves no range for joint(s) "
                    f"{', '.join(empty)}: use a smaller margin"
                )
        else:
            lower, upper = np.full(m, -np.inf), np.full(m, np.inf)
        velocity = np.full(m, np.inf)
        if velocity_factor is not None:
            factor = float(velocity_factor)
            if not (math.isfinite(factor) and factor > 0.0):
                raise ConfigError(f"velocity reflex factor {velocity_factor!r}: expected a finite number > 0")
            v = np.asarray(robot.velocity_limit, dtype=np.float64).ravel()
            velocity = np.where(np.isfinite(v) & (v > 0.0), factor * v, np.inf)
        return cls(lower, upper, velocity, names)

    @property
    def m(self) -> int:
        return int(self.lower.size)

    def check(self, q: FloatArray, qdot: FloatArray) -> str | None:
        """Why (q [rad], q̇ [rad/s]) trips a reflex (the first joint), or None; NaN or inf always trips."""
        outside = ~((q >= self.lower) & (q <= self.upper))
        if np.any(outside):
            i = int(np.argmax(outside))
            return (
                f"position reflex: joint {self.names[i]} at {q[i]:.6g} rad, outside its limits "
                f"[{self.lower[i]:.6g}, {self.upper[i]:.6g}] rad"
            )
        fast = ~(np.abs(qdot) <= self.velocity)
        if np.any(fast):
            i = int(np.argmax(fast))
            return (
                f"velocity reflex: joint {self.names[i]} at {qdot[i]:.6g} rad/s, over its limit "
                f"{self.velocity[i]:.6g} rad/s"
            )
        return None

    def uncovered(self) -> dict[str, list[str]]:
        """The joints each reflex does not cover (no limit in the model)."""
        return {
            "position": [n for n, lo in zip(self.names, self.lower, strict=True) if not math.isfinite(lo)],
            "velocity": [n for n, v in zip(self.names, self.velocity, strict=True) if not math.isfinite(v)],
        }

    def describe(self) -> dict[str, Any]:
        return {
            "lower_rad": [None if not math.isfinite(x) else float(x) for x in self.lower],
            "upper_rad": [None if not math.isfinite(x) else float(x) for x in self.upper],
            "velocity_rad_s": [None if not math.isfinite(x) else float(x) for x in self.velocity],
            "not_covered": self.uncovered(),
        }
