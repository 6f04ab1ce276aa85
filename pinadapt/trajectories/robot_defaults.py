"""A robot's default set-up: home pose, desired trajectory, start, duration, window and design.

``pinadapt run``, ``bounds`` and ``rates`` take their defaults from
:func:`default_setup`, so every command sees the same trajectory and the same
operating region for a robot.

* **The shipped two-link arm** keeps the paper's case: q_d of (87), the arm
  at rest at q = 0, 2 s, window [1, 2] s, the paper's constants.
* **Any other arm** (UR5, Panda, a URDF): sinusoids per joint about a home
  pose, q_d,i(t) = home_i + A_i cos(2π f t), with one frequency for all joints
  so that y_d has the period 1/f, over which the networks are placed:

  - home: pinadapt's pose for a few named arms (:data:`HOME_POSES`; UR5's
    q = 0 is the arm stretched out horizontally, a singular pose, so UR5 gets
    the elbow-bent ready pose [0, -90°, 90°, -90°, -90°, 0]); else
    example-robot-data's reference pose ``q0`` when it lies strictly inside
    the limits (Panda: its ready pose); else the midpoint of the joint limits
    (0 for continuous joints);
  - amplitude: A_i = min(0.3 rad, ½ × the distance from home to the nearer
    limit) (:data:`SINUSOID_RULE`; 0.3 rad = 17°, the scale of the paper's
    30° and 45°);
  - frequency: the largest f <= 0.5 Hz with peak velocity A_i 2πf <= ½ of
    each joint's velocity limit and, where an acceleration limit is known, peak
    acceleration A_i (2πf)² <= ½ of it;
  - start: at rest at q_d(0) = home + A (where q̇_d(0) = 0), so e(0) = 0 and
    the transient is the controller learning f and μ from zero weights, not a
    jump; 2 periods (4 s at 0.5 Hz) with the second period as the
    steady-state window;
  - design: ``auto``, the chain bounds → ψ fit → procedure of
    :func:`~pinadapt.design.auto.auto_design` (the paper's constants belong to
    the paper's arm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.errors import PinadaptTypeError, TrajectoryError
from pinadapt.trajectories.base import Sinusoid, Trajectory, paper_trajectory
from pinadapt.trajectories.limits import JointLimits

if TYPE_CHECKING:
    from pinadapt.plant.robot import RobotModel

FloatArray = NDArray[np.float64]

#: Home poses chosen by pinadapt [rad], by robot name (the module docstring says why).
HOME_POSES: dict[str, tuple[float, ...]] = {
    "ur5": (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0),
}

#: The rule of :func:`home_sinusoid` (printed with every result).
SINUSOID_RULE: dict[str, float] = {
    "amplitude_max_rad": 0.3,
    "limit_fraction": 0.5,
    "frequency_max_hz": 0.5,
    "velocity_fraction": 0.5,
    "acceleration_fraction": 0.5,
    "periods": 2.0,
}

#: The robot whose default is the paper's Section 4 case.
PAPER_ROBOT = "two_link"


def home_pose(robot: RobotModel) -> tuple[FloatArray, str]:
    """The home pose of ``robot``, shape (m,) [rad], and where it came from (module docstring)."""
    limits = JointLimits.from_robot(robot)
    lower, upper = limits.lower, limits.upper
    if robot.name in HOME_POSES and len(HOME_POSES[robot.name]) == robot.m:
        return np.array(HOME_POSES[robot.name]), f"pinadapt's home pose for {robot.name}"
    ref = robot.reference_q
    if ref is not None and bool(np.all((ref > lower) & (ref < upper))):
        where = getattr(robot, "reference_source", "example-robot-data's reference pose q0")
        return np.asarray(ref, dtype=np.float64).copy(), where
    bounded = np.isfinite(lower) & np.isfinite(upper)
    mid = np.where(bounded, 0.5 * (np.where(bounded, lower, 0.0) + np.where(bounded, upper, 0.0)), 0.0)
    return mid, "midpoint of the joint limits (0 for continuous joints)"


def home_sinusoid(
    limits: JointLimits, home: ArrayLike, *, rule: dict[str, float] | None = None, order: int = 2
) -> Sinusoid:
    """q_d,i = home_i + A_i cos(2π f t) with A_i and f from ``rule`` (default :data:`SINUSOID_RULE`).

    Args:
        limits: the arm's limits (position, velocity, acceleration if known).
        home: the pose to oscillate about, shape (m,) [rad], strictly inside the position limits.
        rule: amplitude_max_rad, limit_fraction, frequency_max_hz, velocity_fraction,
            acceleration_fraction (any subset; the rest from :data:`SINUSOID_RULE`).
        order: highest derivative the trajectory gives.

    Raises:
        TrajectoryError: home is not strictly inside the limits of some joint.
    """
    r = {**SINUSOID_RULE, **(rule or {})}
    h = as_array(home, (limits.m,), "home")
    room = np.minimum(h - limits.lower, limits.upper - h)  # inf for continuous joints
    for i in np.nonzero(~(room > 0))[0]:
        raise TrajectoryError(
            f"home pose of joint {limits.joint_names[i]!r} is {h[i]:.4g} rad, not strictly inside its limits "
            f"[{limits.lower[i]:.4g}, {limits.upper[i]:.4g}] rad"
        )
    amplitude = np.minimum(r["amplitude_max_rad"], r["limit_fraction"] * room)
    f = r["frequency_max_hz"]
    f = min(f, float(np.min(r["velocity_fraction"] * limits.velocity / (2 * math.pi * amplitude))))
    f = min(f, float(np.min(np.sqrt(r["acceleration_fraction"] * limits.acceleration / amplitude) / (2 * math.pi))))
    return Sinusoid(amplitude=amplitude, frequency=f, offset=h, order=order)


@dataclass(frozen=True)
class RobotSetup:
    """The defaults of one robot (module docstring).

    Attributes:
        trajectory: y_d(t). q0: initial joint positions, shape (m,) [rad] (at rest).
        t_final: run length [s]. window: steady-state window (t0, t1) [s].
        design: ``"paper"`` (Section 4's constants) or ``"auto"`` (bounds → design).
        notes: how each default was chosen (plain text, for summaries).
    """

    trajectory: Trajectory
    q0: FloatArray
    t_final: float
    window: tuple[float, float]
    design: str
    notes: dict[str, str] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        return {
            "trajectory": self.trajectory.describe(),
            "q0_rad": self.q0.tolist(),
            "t_final_s": self.t_final,
            "window_s": list(self.window),
            "design": self.design,
            "notes": dict(self.notes),
        }


def default_setup(
    robot: RobotModel, *, home: ArrayLike | None = None, rule: dict[str, float] | None = None
) -> RobotSetup:
    """The default set-up of ``robot``; ``home`` and ``rule`` override the sinusoid's (not for the paper's arm).

    Raises:
        PinadaptTypeError: ``robot`` is not a loaded robot (a name or path: load it first with
            :meth:`~pinadapt.plant.robot.RobotModel.load` or :func:`pinadapt.design.setup.load_robot`).
    """
    if not all(hasattr(robot, a) for a in ("name", "m", "joint_names", "lower_limit", "upper_limit")):
        raise PinadaptTypeError(
            f"robot: expected a loaded robot (RobotModel), got {type(robot).__name__} {robot!r}; load a name or "
            "path first: RobotModel.load(...) (pinadapt.plant.robot), or use pinadapt.setup(...), which takes one"
        )
    if robot.name == PAPER_ROBOT and robot.m == 2 and home is None and rule is None:
        return RobotSetup(
            paper_trajectory(),
            np.zeros(2),
            2.0,
            (1.0, 2.0),
            "paper",
            {"trajectory": "the paper's (87)", "q0": "the paper's rest at q = 0", "design": "the paper's Section 4"},
        )
    limits = JointLimits.from_robot(robot)
    if home is None:
        h, home_source = home_pose(robot)
    else:
        h, home_source = as_array(home, (robot.m,), "home"), "given"
    trajectory = home_sinusoid(limits, h, rule=rule)
    period = trajectory.period
    periods = float({**SINUSOID_RULE, **(rule or {})}["periods"])
    notes = {
        "home": home_source,
        "trajectory": "sinusoids about the home pose (pinadapt.trajectories.robot_defaults.SINUSOID_RULE): "
        + ", ".join(f"{k}={v:g}" for k, v in {**SINUSOID_RULE, **(rule or {})}.items()),
        "q0": "at rest at q_d(0) = home + amplitude",
        "window": f"the last of {periods:g} periods",
        "design": "auto: bounds -> psi fit -> design procedure",
    }
    return RobotSetup(
        trajectory,
        trajectory.sample(0.0)[:, 0].copy(),
        periods * period,
        ((periods - 1.0) * period, periods * period),
        "auto",
        notes,
    )
