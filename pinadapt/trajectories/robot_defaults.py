"""A robot's default set-up: home pose, desired trajectory, start, duration, window and design.

``pinadapt run``, ``bounds`` and ``rates`` take their defaults from
:func:`default_setup`, so every command sees the same trajectory and the same
operating region for a robot.

* **The shipped two-link arm** keeps the paper's case: q_d of (87), the arm
  at rest at q = 0, the paper's constants; ten periods (10 s) with the last,
  [9, 10] s, as the window (the paper ran 2 s; ten periods let the learning show).
* **Any other arm** (UR5, Panda, a URDF): sinusoids per joint about a home
  pose, q_d,i(t) = home_i + A_i cos(2π f t), with one frequency for all joints
  so that y_d has the period 1/f, over which the networks are placed:

  - home (:func:`home_pose`), the first of these that is strictly inside the
    limits and not near a singularity (the tip Jacobian's smallest singular
    value, linear rows scaled by the arm's reach, at least
    :data:`HOME_SIGMA_MIN`):

    1. pinadapt's pose for a few named arms (:data:`HOME_POSES`): every UR
       (ur3, ur5, ur10 and their variants) gets the elbow-bent ready pose
       [0, -90°, 90°, -90°, -90°, 0], because example-robot-data's q = 0 is
       the arm stretched out horizontally, a singular pose;
    2. a state the robot's description names (SRDF ``group_state``, as
       example-robot-data loads them): the loader's reference posture ``q0``
       (Panda's 'default' ready pose, Z1's and Kinova's 'arm_up'), then one
       named 'ready', then 'home', then the others in name order (xArm7: its
       'home' is q = 0, the arm stretched upright and singular, so its
       'hold-up' is taken); an MJCF's ``home`` keyframe as the plant gives it;
    3. the midpoint of the joint limits (0 for continuous joints);
    4. else a pose chosen for manipulability near the first named state inside
       the limits (else the midpoint): single-joint moves, the smallest that
       raises that smallest singular value to :data:`HOME_SIGMA_TARGET`, each
       pose holding the arm against gravity with at most half of every effort
       limit (:func:`manipulable_pose`).

    A candidate is skipped where the default motion about it needs more than
    :data:`HOME_TORQUE_FRACTION` of some joint's effort limit (gravity at a stretched
    pose can take a small arm's whole effort: bravo7's joint 2).

    A named state that puts a revolute joint a whole turn outside its range is
    moved by whole turns into it (the same configuration: Kinova's 'arm_up').

    The set-up's notes say which one was taken and why the ones before were not;
  - amplitude: A_i = min(0.3 rad, ½ × the distance from home to the nearer
    limit) (:data:`SINUSOID_RULE`; 0.3 rad = 17°, the scale of the paper's
    30° and 45°);
  - frequency: the largest f <= 0.5 Hz with peak velocity A_i 2πf <= ½ of
    each joint's velocity limit and, where an acceleration limit is known, peak
    acceleration A_i (2πf)² <= ½ of it;
  - start: at rest at q_d(0) = home + A (where q̇_d(0) = 0), so e(0) = 0 and
    the transient is the controller learning f and μ from zero weights, not a
    jump; 10 periods (20 s at 0.5 Hz) with the last period as the
    steady-state window (learning needs time: the per-period curve shows it);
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

#: The UR arms' elbow-bent ready pose [rad]: shoulder lifted -90°, elbow 90°, wrist 1 -90°, wrist 2 -90°.
UR_READY: tuple[float, ...] = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)

#: Home poses chosen by pinadapt [rad], by robot name (the module docstring says why).
HOME_POSES: dict[str, tuple[float, ...]] = {
    name: UR_READY
    for name in ("ur3", "ur3_gripper", "ur3_limited", "ur5", "ur5_gripper", "ur5_limited", "ur10", "ur10_limited")
}

#: The smallest singular value of the scaled tip Jacobian (linear rows / reach, dimensionless) a home pose must
#: have: below it the pose counts as singular. Measured: UR3/UR5/UR10 ready 0.145/0.183/0.188, Panda ready 0.204,
#: Z1 arm_up 0.042, so100 at q = 0 0.055; every stretched q = 0 (UR, xArm7, talos_arm) is 0 to 1e-16.
HOME_SIGMA_MIN = 0.02

#: The rule of :func:`home_sinusoid` (printed with every result).
SINUSOID_RULE: dict[str, float] = {
    "amplitude_max_rad": 0.3,
    "limit_fraction": 0.5,
    "frequency_max_hz": 0.5,
    "velocity_fraction": 0.5,
    "acceleration_fraction": 0.5,
    "periods": 10.0,
}

#: The robot whose default is the paper's Section 4 case.
PAPER_ROBOT = "two_link"


def home_sigma(robot: Any, q: ArrayLike) -> float | None:
    """The smallest singular value of ``robot``'s scaled tip Jacobian at ``q`` (None: no kinematic model).

    The Jacobian is :meth:`RobotModel.tip_jacobian <pinadapt.plant.robot.RobotModel.tip_jacobian>`
    (linear rows divided by the reach, so dimensionless), of the plant's nominal
    Pinocchio model for a MuJoCo plant built from one; shape (6, m), so the
    smallest of min(6, m) singular values.
    """
    kin = _kinematic_model(robot)
    if kin is None:
        return None
    return float(np.linalg.svd(kin.tip_jacobian(np.asarray(q, dtype=np.float64)), compute_uv=False)[-1])


#: The smallest singular value :func:`manipulable_pose` stops at: 2.5 × :data:`HOME_SIGMA_MIN`, so the pose stays
#: near the named state it starts from (talos_arm: only the upper-arm yaw moves; UR ready poses have 0.145-0.188).
HOME_SIGMA_TARGET = 0.05


#: A pose :func:`manipulable_pose` moves to must hold the arm against gravity with at most this fraction of
#: each joint's effort limit (|g_i(q)| <= fraction × effort_i; where the limit is known).
HOME_GRAVITY_FRACTION = 0.5


def _kinematic_model(robot: Any) -> Any:
    """The Pinocchio model behind ``robot`` (itself, or a MuJoCo plant's nominal one), or None."""
    kin = robot if hasattr(robot, "tip_jacobian") else getattr(robot, "nominal", None)
    return kin if kin is not None and hasattr(kin, "tip_jacobian") else None


def holds_gravity(robot: Any, q: ArrayLike, fraction: float = HOME_GRAVITY_FRACTION) -> bool:
    """True when the gravity torque g(q) is within ``fraction`` of every known effort limit (True: no model)."""
    kin = _kinematic_model(robot)
    if kin is None:
        return True
    qa = np.asarray(q, dtype=np.float64)
    g = np.abs(np.asarray(kin.bias(qa, np.zeros_like(qa))))
    effort = np.asarray(kin.effort_limit, dtype=np.float64)
    known = np.isfinite(effort) & (effort > 0)
    return bool(np.all(g[known] <= fraction * effort[known]))


def manipulable_pose(robot: Any, limits: JointLimits, start: ArrayLike, *, sweeps: int = 3) -> FloatArray:
    """A pose inside ``limits`` of large :func:`home_sigma`, near ``start``, shape (m,) [rad].

    Single-joint moves from ``start``. A joint's candidates are lower + k/8
    (upper - lower), k = 1..7, and its present angle ± 0.25 and ± 0.5 rad, kept
    at least 1/16 of its range inside it (continuous joints: over (-π, π)); a
    candidate must hold the arm against gravity with at most
    :data:`HOME_GRAVITY_FRACTION` of each effort limit (:func:`holds_gravity`).
    Each step makes, among the moves that reach :data:`HOME_SIGMA_TARGET`, the
    smallest one; if none does, the move that raises the value most. It stops at
    the target, when no move raises the value, or after ``sweeps`` × m steps. A
    start where two singularities meet (no single joint leaves them) is then
    replaced by the best of 64 poses drawn uniformly inside the candidates' range
    (seed 0, so the choice is reproducible) and the moves resume. About 11 m
    Jacobians per step.
    """
    q = np.array(start, dtype=np.float64)
    lo = np.where(np.isfinite(limits.lower), limits.lower, -math.pi)
    hi = np.where(np.isfinite(limits.upper), limits.upper, math.pi)
    inner_lo, inner_hi = lo + (hi - lo) / 16, hi - (hi - lo) / 16
    best = home_sigma(robot, q)
    if best is None:
        return q
    for attempt in range(2):
        for _ in range(sweeps * q.size):
            reach: tuple[float, FloatArray] | None = None  # (size of the move, pose) reaching the target
            raise_: tuple[float, FloatArray] | None = None  # (value, pose) of the best move otherwise
            for i in range(q.size):
                grid = lo[i] + np.arange(1, 8) / 8.0 * (hi[i] - lo[i])
                near = q[i] + np.array([-0.5, -0.25, 0.25, 0.5])
                for v in np.concatenate([grid, near]):
                    if not (inner_lo[i] <= v <= inner_hi[i]) or v == q[i]:
                        continue
                    trial = q.copy()
                    trial[i] = v
                    sigma = home_sigma(robot, trial)
                    if sigma is None or sigma <= best + 1e-9 or not holds_gravity(robot, trial):
                        continue
                    size = abs(v - q[i])
                    if sigma >= HOME_SIGMA_TARGET and (reach is None or size < reach[0]):
                        reach = (size, trial)
                    if raise_ is None or sigma > raise_[0]:
                        raise_ = (sigma, trial)
            if reach is not None:
                return reach[1]
            if raise_ is None:
                break
            best, q = raise_
        if attempt == 0 and best < HOME_SIGMA_MIN:
            draws = np.random.default_rng(0).uniform(lo + (hi - lo) / 8, hi - (hi - lo) / 8, size=(64, q.size))
            sigmas = [(home_sigma(robot, d) or 0.0) if holds_gravity(robot, d) else 0.0 for d in draws]
            j = int(np.argmax(sigmas))
            if sigmas[j] > best:
                q, best = draws[j].copy(), sigmas[j]
        else:
            break
    return q


def _wrapped_into(q: FloatArray, lower: FloatArray, upper: FloatArray) -> FloatArray:
    """``q`` with each angle outside [lower, upper] moved by whole turns (2π) inside when that fits.

    A named state may give a revolute joint an angle a full turn away from its
    range (Kinova's 'arm_up': joint 3 at -π/2, range [0.33, 5.95] rad, so 3π/2):
    the same configuration of the arm.
    """
    out = q.copy()
    for i in range(q.size):
        if not (lower[i] <= out[i] <= upper[i]) and np.isfinite(lower[i]):
            turns = math.ceil((lower[i] - out[i]) / (2 * math.pi))
            moved = out[i] + 2 * math.pi * turns
            if lower[i] <= moved <= upper[i]:
                out[i] = moved
    return out


def _named_candidates(robot: Any) -> list[tuple[str, FloatArray]]:
    """The named states of ``robot`` in the order :func:`home_pose` tries them (module docstring)."""
    out: list[tuple[str, FloatArray]] = []
    nominal = getattr(robot, "nominal", None)
    ref = getattr(robot, "reference_q", None)
    named = getattr(robot, "reference_named", getattr(nominal, "reference_named", True))
    if ref is not None and named:
        out.append((getattr(robot, "reference_source", None) or "the description's reference pose", np.asarray(ref)))
    states = dict(getattr(robot, "reference_states", None) or getattr(nominal, "reference_states", None) or {})
    order = [n for n in ("ready", "home") if n in states] + sorted(n for n in states if n not in ("ready", "home"))
    out += [(f"the description's named state {n!r} (SRDF group_state)", np.asarray(states[n])) for n in order]
    return out


def home_pose(robot: RobotModel) -> tuple[FloatArray, str]:
    """The home pose of ``robot``, shape (m,) [rad], and where it came from and why (module docstring)."""
    limits = JointLimits.from_robot(robot)
    lower, upper = limits.lower, limits.upper
    skipped: list[str] = []

    def usable(label: str, q: FloatArray) -> bool:
        if q.shape != (robot.m,) or not bool(np.all((q > lower) & (q < upper))):
            skipped.append(f"{label} is not strictly inside the joint limits")
            return False
        sigma = home_sigma(robot, q)
        if sigma is not None and sigma < HOME_SIGMA_MIN:
            skipped.append(f"{label} is singular (tip Jacobian sigma_min {sigma:.3g} < {HOME_SIGMA_MIN:g})")
            return False
        need = motion_torque_fraction(robot, limits, q)
        if need is not None and need > HOME_TORQUE_FRACTION:
            skipped.append(
                f"{label}: the default motion about it needs {need:.2f} of an effort limit "
                f"(> {HOME_TORQUE_FRACTION:g}, nothing left to correct errors with)"
            )
            return False
        return True

    def said(where: str, q: FloatArray) -> str:
        sigma = home_sigma(robot, q)
        why = ""
        if sigma is not None:
            why = f"; tip Jacobian sigma_min {sigma:.3g} " + (
                f">= {HOME_SIGMA_MIN:g}" if sigma >= HOME_SIGMA_MIN else f"< {HOME_SIGMA_MIN:g}: NEAR A SINGULARITY"
            )
        return where + why + (f" (not: {'; '.join(skipped)})" if skipped else "")

    if robot.name in HOME_POSES and len(HOME_POSES[robot.name]) == robot.m:
        q = np.array(HOME_POSES[robot.name])
        if usable(f"pinadapt's home pose for {robot.name}", q):
            return q, said(f"pinadapt's home pose for {robot.name} (the elbow-bent ready pose; q = 0 is singular)", q)
    seen: list[FloatArray] = []
    start: tuple[str, FloatArray] | None = None  # the first named state inside the limits, singular or not
    for label, given in _named_candidates(robot):
        q = np.asarray(given, dtype=np.float64)
        if q.shape == (robot.m,):
            wrapped = _wrapped_into(q, lower, upper)
            if not np.array_equal(wrapped, q):
                q, label = wrapped, f"{label}, moved by whole turns into the joint limits"
        if any(q.shape == s.shape and np.allclose(q, s) for s in seen):
            continue
        seen.append(q)
        if usable(label, q):
            return q.copy(), said(label, q)
        if start is None and q.shape == (robot.m,) and bool(np.all((q > lower) & (q < upper))):
            start = (label, q)
    bounded = np.isfinite(lower) & np.isfinite(upper)
    mid = np.where(bounded, 0.5 * (np.where(bounded, lower, 0.0) + np.where(bounded, upper, 0.0)), 0.0)
    if usable("the midpoint of the joint limits", mid):
        return mid, said("midpoint of the joint limits (0 for continuous joints)", mid)
    label, q0 = start if start is not None else ("the midpoint of the joint limits", mid)
    q = manipulable_pose(robot, limits, q0)
    return q, said(
        f"a pose chosen for manipulability near {label} (pinadapt.trajectories.robot_defaults.manipulable_pose)", q
    )


#: The largest share of any joint's effort limit the default motion about a home pose may need
#: (inverse dynamics along one period of :func:`home_sinusoid`); the rest is the controller's.
HOME_TORQUE_FRACTION = 0.8


def motion_torque_fraction(robot: Any, limits: JointLimits, home: FloatArray) -> float | None:
    """max_i max_t |τ_i(q_d, q̇_d, q̈_d)| / E_i over one period of the default sinusoid about ``home``.

    Joints without a finite, positive effort limit are left out; None where no joint has one, or the
    robot has no inverse dynamics.
    """
    inverse = getattr(robot, "inverse_dynamics", None)
    effort = np.asarray(limits.effort, dtype=np.float64)
    rated = np.isfinite(effort) & (effort > 0)  # the joints with an effort limit
    if inverse is None or not rated.any():
        return None
    traj = home_sinusoid(limits, home)
    ts = np.linspace(0.0, traj.period, 200, endpoint=False)
    worst = 0.0
    for t in ts:
        y = traj.sample(float(t))
        tau = np.abs(np.asarray(inverse(y[:, 0], y[:, 1], y[:, 2]), dtype=np.float64))
        worst = max(worst, float(np.max(tau[rated] / effort[rated])))
    return worst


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


#: Periods of the default run on the paper's arm (1 s each): ten, so the learning shows in the per-period curve.
PAPER_PERIODS = 10.0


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
            PAPER_PERIODS,
            (PAPER_PERIODS - 1.0, PAPER_PERIODS),
            "paper",
            {
                "trajectory": "the paper's (87)",
                "q0": "the paper's rest at q = 0",
                "design": "the paper's Section 4",
                "window": f"the last of {PAPER_PERIODS:g} periods of 1 s (ten periods: long enough to learn)",
            },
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
