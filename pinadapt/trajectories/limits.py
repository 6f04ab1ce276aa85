"""Does a desired trajectory stay inside the arm's limits? Checked before a run starts.

:func:`check_trajectory` samples y_d(t) = [q_d, q̇_d, q̈_d] over [0, t_final]
every ``dt`` seconds and compares each joint with its limits
(:class:`JointLimits`):

* position: lower_i <= q_d,i <= upper_i (continuous joints have none);
* velocity: |q̇_d,i| <= velocity_i (the URDF's ``velocity``);
* acceleration: |q̈_d,i| <= acceleration_i when an acceleration limit is
  known. **URDF has no acceleration limits** (its ``<limit>`` carries lower,
  upper, velocity and effort only), so pinadapt's decision: limits given by the
  caller (``acceleration=``, ``pinadapt run --accel-limit``) are checked on
  q̈_d directly; without them the acceleration is checked through what it
  costs: the torque the desired motion needs, τ_d = M(q_d)q̈_d + C q̇_d + g
  (inverse dynamics of the plant, offline), must stay within the URDF's
  effort limit |τ_d,i| <= effort_i. An arm that cannot produce that torque
  cannot follow y_d whatever the controller does.

A limit of 0, negative or missing (NaN, inf) in the URDF counts as absent and
is reported as such. The first violation raises
:class:`~pinadapt.errors.TrajectoryError` naming the joint, the limit, the
value and the time; otherwise :func:`check_trajectory` returns the margins.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, positive
from pinadapt.errors import DesignConstantError, ShapeError, TrajectoryError
from pinadapt.trajectories.base import Sinusoid, Trajectory, sample_many

if TYPE_CHECKING:
    from pinadapt.plant.robot import RobotModel

FloatArray = NDArray[np.float64]

#: τ = inverse_dynamics(q, q̇, q̈), each shape (m,) [rad, rad/s, rad/s²] -> [N·m].
InverseDynamics = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]

#: Sampling step of :func:`check_trajectory` [s].
DEFAULT_CHECK_DT = 1e-3
#: The most samples :func:`check_trajectory` takes (t_final/dt): 2000 s at the default dt, twice the
#: longest run pinadapt records (MAX_SAMPLES at 1 kHz); memory ~ 48·m bytes a sample.
MAX_CHECK_SAMPLES = 2_000_000


def _limit_or_inf(values: ArrayLike, m: int, name: str) -> FloatArray:
    raw = np.asarray(values, dtype=np.float64)
    if raw.ndim > 1 or raw.size not in (1, m):
        raise ShapeError(name, tuple(raw.shape), (m,))
    arr = np.broadcast_to(raw.ravel() if raw.size == 1 else raw, (m,)).copy()
    arr[~np.isfinite(arr) | (arr <= 0)] = np.inf  # absent
    return arr


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, in the order of q.

    Args:
        joint_names: one name per joint.
        lower, upper: position limits, shape (m,) [rad]; ±inf for none.
        velocity: |q̇| limits, shape (m,) [rad/s]; inf for none.
        acceleration: |q̈| limits, shape (m,) [rad/s²]; inf for none (URDF has none).
        effort: |τ| limits, shape (m,) [N·m]; inf for none.
        source: where the limits came from (for messages).
    """

    joint_names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    effort: FloatArray
    source: str = "given"

    def __post_init__(self) -> None:
        m = len(self.joint_names)
        lo = as_array(self.lower, (m,), "lower", finite=False)
        hi = as_array(self.upper, (m,), "upper", finite=False)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo >= hi):
            raise TrajectoryError(
                f"position limits: expected lower < upper per joint, got {lo.tolist()}, {hi.tolist()}"
            )
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        for name in ("velocity", "acceleration", "effort"):
            object.__setattr__(self, name, _limit_or_inf(getattr(self, name), m, name))

    @property
    def m(self) -> int:
        return len(self.joint_names)

    @classmethod
    def from_robot(cls, robot: RobotModel, *, acceleration: ArrayLike | None = None) -> JointLimits:
        """The URDF's limits of ``robot`` (continuous joints unlimited in position), plus given acceleration limits."""
        cont = np.asarray(robot.continuous, dtype=bool)
        lower = np.where(cont, -np.inf, robot.lower_limit)
        upper = np.where(cont, np.inf, robot.upper_limit)
        acc = np.full(robot.m, np.inf) if acceleration is None else np.asarray(acceleration, dtype=np.float64)
        return cls(robot.joint_names, lower, upper, robot.velocity_limit, acc, robot.effort_limit, source="URDF")

    def describe(self) -> dict[str, Any]:
        """Plain data (None where a limit is absent)."""

        def plain(a: FloatArray) -> list[float | None]:
            return [float(v) if math.isfinite(v) else None for v in a]

        return {
            "joint_names": list(self.joint_names),
            "lower_rad": plain(self.lower),
            "upper_rad": plain(self.upper),
            "velocity_rad_s": plain(self.velocity),
            "acceleration_rad_s2": plain(self.acceleration),
            "effort_Nm": plain(self.effort),
            "source": self.source,
        }


@dataclass(frozen=True)
class TrajectoryCheck:
    """What :func:`check_trajectory` found: per joint, the peak of each quantity and its limit."""

    limits: JointLimits
    t_final: float
    dt: float
    q_min: FloatArray
    q_max: FloatArray
    qdot_peak: FloatArray
    qddot_peak: FloatArray
    torque_peak: FloatArray | None
    acceleration_rule: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "checked": f"every {self.dt:g} s over [0, {self.t_final:g}] s",
            "acceleration_rule": self.acceleration_rule,
            "q_min_rad": self.q_min.tolist(),
            "q_max_rad": self.q_max.tolist(),
            "qdot_peak_rad_s": self.qdot_peak.tolist(),
            "qddot_peak_rad_s2": self.qddot_peak.tolist(),
            "desired_torque_peak_Nm": None if self.torque_peak is None else self.torque_peak.tolist(),
            "limits": self.limits.describe(),
        }


def check_trajectory(
    trajectory: Trajectory,
    limits: JointLimits,
    *,
    t_final: float,
    dt: float = DEFAULT_CHECK_DT,
    inverse_dynamics: InverseDynamics | None = None,
) -> TrajectoryCheck:
    """Raise TrajectoryError at the first limit y_d(t) breaks on [0, t_final]; else return the peaks.

    A sinusoid whose frequencies are whole multiples of the lowest is sampled over one period when
    t_final is longer: it takes no value after it that it did not take in it.

    Args:
        trajectory: y_d(t) with order >= 2 (q_d, q̇_d, q̈_d).
        limits: the arm's limits, e.g. :meth:`JointLimits.from_robot`.
        t_final: the run's length [s]. dt: sampling step [s].
        inverse_dynamics: τ(q, q̇, q̈) of the plant (offline) for the effort check
            that stands in for absent acceleration limits; None skips it.
    """
    m = limits.m
    if trajectory.m != m or trajectory.order < 2:
        raise TrajectoryError(
            f"trajectory has m={trajectory.m}, order={trajectory.order}; expected m={m} (the joints "
            f"{', '.join(limits.joint_names)}) and order >= 2"
        )
    t_final, dt = positive(t_final, "t_final"), positive(dt, "dt")
    n = t_final / dt
    if not n <= MAX_CHECK_SAMPLES:
        raise DesignConstantError(
            "t_final",
            t_final,
            f"<= {MAX_CHECK_SAMPLES:g} × dt = {MAX_CHECK_SAMPLES * dt:g} s (the check samples every dt)",
        )
    span = t_final
    period = _exact_period(trajectory)
    if period is not None and period < t_final:
        span = period  # y_d repeats with its period: one period holds every value [0, t_final] takes
    ts = np.linspace(0.0, span, max(2, math.ceil(span / dt) + 1))
    d = sample_many(trajectory, ts)[:, :, :3]  # (N, m, 3)
    q, qd, qdd = d[:, :, 0], d[:, :, 1], d[:, :, 2]
    for values, label in ((q, "position"), (qd, "velocity"), (qdd, "acceleration")):
        bad = ~np.isfinite(values)
        if bad.any():
            k, i = np.argwhere(bad)[0]
            raise TrajectoryError(
                f"desired {label} of joint {limits.joint_names[i]!r} is not finite at t = {ts[k]:.4g} s"
            )
    _first_violation(ts, q - limits.upper, q, limits.upper, limits, "position", "above the upper limit ", "rad")
    _first_violation(ts, limits.lower - q, q, limits.lower, limits, "position", "below the lower limit ", "rad")
    _first_violation(ts, np.abs(qd) - limits.velocity, qd, limits.velocity, limits, "velocity", "beyond ±", "rad/s")
    has_acc = bool(np.isfinite(limits.acceleration).any())
    if has_acc:
        acc = limits.acceleration
        _first_violation(ts, np.abs(qdd) - acc, qdd, acc, limits, "acceleration", "beyond ±", "rad/s²")
    torque_peak = None
    rule = "acceleration limits given: |q̈_d| checked" if has_acc else "no acceleration limits: |q̈_d| not checked"
    if inverse_dynamics is not None:
        tau = np.stack([inverse_dynamics(q[k], qd[k], qdd[k]) for k in range(ts.size)])
        effort = limits.effort
        _first_violation(ts, np.abs(tau) - effort, tau, effort, limits, "torque", "beyond the effort limit ±", "N·m")
        torque_peak = np.abs(tau).max(axis=0)
        rule += "; the torque the motion needs (inverse dynamics) checked against the effort limits"
    return TrajectoryCheck(
        limits,
        t_final,
        dt,
        q.min(axis=0),
        q.max(axis=0),
        np.abs(qd).max(axis=0),
        np.abs(qdd).max(axis=0),
        torque_peak,
        rule,
    )


def _exact_period(trajectory: Trajectory) -> float | None:
    """The period [s] of a sinusoid whose frequencies are whole multiples of the lowest; else None."""
    if type(trajectory) is not Sinusoid:
        return None
    f = np.asarray(trajectory.frequency, dtype=np.float64)
    pos = f[f > 0]
    if not pos.size:
        return None
    ratio = pos / pos.min()
    return float(1.0 / pos.min()) if np.allclose(ratio, np.round(ratio), rtol=0, atol=1e-9) else None


def _first_violation(
    ts: FloatArray,
    excess: FloatArray,
    values: FloatArray,
    limit: FloatArray,
    limits: JointLimits,
    quantity: str,
    relation: str,
    unit: str,
) -> None:
    """Raise for the earliest sample with excess > 0 (tiny float round-off tolerated)."""
    scale = np.where(np.isfinite(limit), np.maximum(np.abs(limit), 1.0), 1.0)
    over = excess > 1e-9 * scale
    if not over.any():
        return
    k, i = np.argwhere(over)[0]
    what = "desired torque (inverse dynamics of q_d)" if quantity == "torque" else f"desired {quantity}"
    bound = abs(limit[i]) if relation.endswith("±") else limit[i]
    source = "given" if quantity == "acceleration" and limits.source == "URDF" else limits.source  # URDF has none
    raise TrajectoryError(
        f"trajectory leaves the limits of joint {limits.joint_names[i]!r} (joint {i + 1}): {what} "
        f"{values[k, i]:.4g} {unit} at t = {ts[k]:.4g} s, {relation}{bound:.4g} {unit} ({source})"
    )
