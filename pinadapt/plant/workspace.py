"""Where b̲ is sought: a box of joint positions, and B(q) over a batch of it.

For an arm B(x) = M⁻¹(q) depends on the joint positions only, so the
workspace Ω of Assumption 1 is sampled as a box of q: the URDF's joint
limits, [-π, π] for continuous joints (and joints without limits), and
user ranges that override either.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.errors import DesignConstantError, RobotModelError

if TYPE_CHECKING:  # pinocchio is imported only by the functions that need a robot
    from pinadapt.plant.robot import RobotModel

FloatArray = NDArray[np.float64]

#: q of shape (N, m) -> B(q) of shape (N, m, m).
BatchInputMatrix = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True)
class Workspace:
    """A box of joint positions: lower_k ≤ q_k ≤ upper_k.

    Args:
        joint_names: one name per joint, length m.
        lower, upper: shape (m,) [rad, or m for prismatic joints], lower < upper.
        sources: where each joint's range came from (``"URDF limits"``, ...).
    """

    joint_names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    sources: tuple[str, ...]

    def __post_init__(self) -> None:
        m = len(self.joint_names)
        lo = as_array(self.lower, (m,), "lower")
        hi = as_array(self.upper, (m,), "upper")
        for k in range(m):
            if not lo[k] < hi[k]:
                raise DesignConstantError(
                    f"range of {self.joint_names[k]}", [float(lo[k]), float(hi[k])], "[lower, upper], lower < upper"
                )
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @property
    def m(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        """n uniform configurations, shape (n, m)."""
        return rng.uniform(self.lower, self.upper, (int(n), self.m))

    def describe(self) -> dict[str, Any]:
        """Plain data: per-joint range and its source."""
        return {
            name: {"lower": float(lo), "upper": float(hi), "source": src}
            for name, lo, hi, src in zip(self.joint_names, self.lower, self.upper, self.sources, strict=True)
        }


def box_workspace(lower: ArrayLike, upper: ArrayLike, joint_names: Sequence[str] | None = None) -> Workspace:
    """A workspace from plain arrays (for plants that are not Pinocchio models)."""
    lo = np.atleast_1d(np.asarray(lower, dtype=np.float64))
    names = tuple(joint_names) if joint_names is not None else tuple(f"q{k + 1}" for k in range(lo.size))
    return Workspace(names, lo, np.atleast_1d(np.asarray(upper, dtype=np.float64)), ("given",) * lo.size)


def robot_workspace(robot: RobotModel, *, ranges: Mapping[str, tuple[float, float]] | None = None) -> Workspace:
    """The workspace box of a robot: URDF limits, [-π, π] for continuous joints, ``ranges`` override.

    Args:
        robot: the plant.
        ranges: joint name -> (lower, upper) [rad]; these replace the URDF's.

    Raises:
        RobotModelError: ``ranges`` names a joint the robot does not have.
    """
    ranges = dict(ranges or {})
    unknown = sorted(set(ranges) - set(robot.joint_names))
    if unknown:
        joints = ", ".join(robot.joint_names)
        raise RobotModelError(f"range for unknown joint(s) {', '.join(unknown)}; joints: {joints}")
    lower, upper = robot.lower_limit.copy(), robot.upper_limit.copy()
    if not hasattr(robot, "pin_configuration"):  # an engine's own model (an MJCF arm in MuJoCo)
        own = list(getattr(robot, "limit_sources", lambda: ["model limits"] * robot.m)())
        for k, name in enumerate(robot.joint_names):
            if name in ranges:
                lower[k], upper[k] = (float(v) for v in ranges[name])
                own[k] = "user range"
        return Workspace(robot.joint_names, lower, upper, tuple(own))
    model = robot.model
    sources = []
    for k, name in enumerate(robot.joint_names):
        joint = model.joints[model.getJointId(name)]
        if name in ranges:
            lower[k], upper[k] = (float(v) for v in ranges[name])
            sources.append("user range")
        elif joint.nq == 2:
            sources.append("continuous joint: [-pi, pi]")
        elif (
            math.isfinite(model.lowerPositionLimit[joint.idx_q])
            and model.upperPositionLimit[joint.idx_q] > (model.lowerPositionLimit[joint.idx_q])
        ):
            sources.append("URDF limits")
        else:
            sources.append("no URDF limits: [-pi, pi]")
    return Workspace(robot.joint_names, lower, upper, tuple(sources))


def robot_input_matrices(robot: RobotModel) -> BatchInputMatrix:
    """B(q) = M⁻¹(q) from Pinocchio for a batch: q shape (N, m) [rad] -> shape (N, m, m) [1/(kg·m²)].

    ``computeMinverse`` fills the upper triangle; the lower one is mirrored
    for the whole batch at once.
    """
    if not hasattr(robot, "pin_configuration"):  # an engine's own model (an MJCF arm in MuJoCo): one at a time
        return per_sample(robot.B)
    import pinocchio as pin

    model, data = robot.model, robot.data
    slots = [model.joints[model.getJointId(name)] for name in robot.joint_names]
    continuous = [(k, j.idx_q) for k, j in enumerate(slots) if j.nq == 2]
    revolute = [(k, j.idx_q) for k, j in enumerate(slots) if j.nq == 1]

    def input_matrices(Q: FloatArray) -> FloatArray:
        n = Q.shape[0]
        if continuous:  # Pinocchio's (cos θ, sin θ) for continuous joints
            P = np.empty((n, model.nq))
            for k, iq in revolute:
                P[:, iq] = Q[:, k]
            for k, iq in continuous:
                P[:, iq], P[:, iq + 1] = np.cos(Q[:, k]), np.sin(Q[:, k])
        else:
            P = np.ascontiguousarray(Q)
        out = np.empty((n, robot.m, robot.m))
        for i in range(n):
            out[i] = pin.computeMinverse(model, data, P[i])
        upper = np.triu(out)
        return upper + np.swapaxes(np.triu(out, 1), 1, 2)

    return input_matrices


def per_sample(B: Callable[[FloatArray], ArrayLike]) -> BatchInputMatrix:
    """Batch a plain callable q (m,) -> B (m, m) by a loop (for tests and small plants)."""

    def input_matrices(Q: FloatArray) -> FloatArray:
        return np.stack([np.asarray(B(q), dtype=np.float64) for q in Q])

    return input_matrices
