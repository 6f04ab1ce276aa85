"""Plant perturbations the controller never sees: a payload, joint friction, a torque step.

One record, :class:`Perturbation`, describes how the real arm differs from its
URDF, and turns a nominal :class:`~pinadapt.plant.robot.RobotModel` into the plant
that is simulated:

* **payload** (:class:`Payload`): mass added to the last link. It is added to
  a *copy* of the Pinocchio model's inertia of the last joint's body, at a
  point in that joint's frame (default: the tool, the last frame fixed to
  the last joint; for the shipped two-link arm the frame ``tool`` at 0.8 m
  along link 2). A point mass by default, a solid sphere with ``radius_m``.
* **friction** D: viscous joint friction τ_f = -D q̇, D shape (m,) [N·m·s/rad].
* **step** (:class:`StepDisturbance`): a torque τ_d [N·m], shape (m,), added
  at the joints from time t0 [s] on (a bump, a cable pulling, a tool switched on).

:meth:`Perturbation.plant` gives the plant (payload and friction; it keeps
the :class:`~pinadapt.plant.base.Plant` protocol ``forward_dynamics(q, q̇, τ)``, ``m``)
and :meth:`Perturbation.disturbance` the time-dependent torque that
:func:`~pinadapt.sim.simulate.simulate` adds at the plant (``disturbance=``).
The controller's design constants and networks stay those of the nominal arm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, nonnegative
from pinadapt.errors import DesignConstantError
from pinadapt.plant.robot import RobotModel

FloatArray = NDArray[np.float64]

__all__ = [
    "Payload",
    "Perturbation",
    "PerturbedPlant",
    "StepDisturbance",
    "last_link_mass",
    "tool_point",
    "with_payload",
]


#: v_s [rad/s] of the smoothed Coulomb friction C tanh(q̇/v_s).
COULOMB_VELOCITY_RAD_S = 0.01


@dataclass(frozen=True)
class Payload:
    """Mass carried by the last link.

    Attributes:
        mass_kg: added mass [kg], >= 0.
        position_m: its centre in the last joint's frame, shape (3,) [m];
            None = the tool point (:func:`tool_point`).
        radius_m: radius of a solid sphere [m] (rotational inertia 2/5 m r²);
            0 = a point mass.
    """

    mass_kg: float
    position_m: tuple[float, float, float] | None = None
    radius_m: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass_kg", nonnegative(self.mass_kg, "payload mass_kg"))
        object.__setattr__(self, "radius_m", nonnegative(self.radius_m, "payload radius_m"))
        if self.position_m is not None:
            p = as_array(self.position_m, (3,), "payload position_m")
            object.__setattr__(self, "position_m", (float(p[0]), float(p[1]), float(p[2])))


@dataclass(frozen=True)
class StepDisturbance:
    """τ_d(t) = torque_Nm for t >= t0_s, else 0: a step torque at the joints.

    Attributes:
        t0_s: time of the step [s], >= 0.
        torque_Nm: its size per joint, shape (m,) [N·m].
    """

    t0_s: float
    torque_Nm: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "t0_s", nonnegative(self.t0_s, "step t0_s"))
        tau = np.asarray(self.torque_Nm, dtype=np.float64)
        object.__setattr__(self, "torque_Nm", tuple(as_array(tau, (tau.size,), "step torque_Nm").tolist()))

    def __call__(self, t: float, q: FloatArray, qdot: FloatArray) -> FloatArray:
        """τ_d at time t [s], shape (m,) [N·m] (q, q̇ unused)."""
        return np.asarray(self.torque_Nm) if t >= self.t0_s else np.zeros(len(self.torque_Nm))

    @property
    def __name__(self) -> str:  # simulate() records the disturbance by name
        return f"step {list(self.torque_Nm)} N*m at t={self.t0_s:g} s"


@dataclass(frozen=True)
class Perturbation:
    """How the simulated arm differs from the nominal one (every part optional).

    Attributes:
        payload: mass on the last link, or None.
        friction_Nms_rad: viscous friction D per joint, shape (m,) [N·m·s/rad], >= 0, or None.
        step: a step torque disturbance, or None.
        coulomb_Nm: Coulomb friction C per joint, shape (m,) [N·m], >= 0, or None: the joint
            torque loses C tanh(q̇/v_s), v_s = :data:`COULOMB_VELOCITY_RAD_S` (a sign function
            smoothed over 0.01 rad/s, so the plant stays an ODE the RK4 hold can integrate).
    """

    payload: Payload | None = None
    friction_Nms_rad: tuple[float, ...] | None = None
    step: StepDisturbance | None = field(default=None)
    coulomb_Nm: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("friction_Nms_rad", "coulomb_Nm"):
            val = getattr(self, name)
            if val is not None:
                d = np.atleast_1d(np.asarray(val, dtype=np.float64))
                for i, v in enumerate(d):
                    nonnegative(v, f"{name}[{i}]")
                object.__setattr__(self, name, tuple(d.tolist()))

    def plant(self, robot: RobotModel) -> PerturbedPlant:
        """The perturbed plant for ``robot`` (payload and friction; the robot itself is not changed)."""
        return PerturbedPlant(robot, self)

    def disturbance(self, m: int) -> StepDisturbance | None:
        """The step torque for :func:`~pinadapt.sim.simulate.simulate` (None without one), checked against m."""
        if self.step is not None and len(self.step.torque_Nm) != m:
            raise DesignConstantError("step torque_Nm", list(self.step.torque_Nm), f"{m} values (one per joint)")
        return self.step

    def describe(self) -> dict[str, Any]:
        """Plain data with units, for summaries."""
        p = self.payload
        s = self.step
        return {
            "payload": None
            if p is None
            else {"mass_kg": p.mass_kg, "position_m": p.position_m or "tool", "radius_m": p.radius_m},
            "friction_Nms_rad": None if self.friction_Nms_rad is None else list(self.friction_Nms_rad),
            "coulomb_Nm": None if self.coulomb_Nm is None else list(self.coulomb_Nm),
            "coulomb_smoothing_rad_s": COULOMB_VELOCITY_RAD_S if self.coulomb_Nm is not None else None,
            "step": None if s is None else {"t0_s": s.t0_s, "torque_Nm": list(s.torque_Nm)},
        }


class PerturbedPlant:
    """q̈ = ABA_payload(q, q̇, τ - D q̇): the nominal arm with a payload and viscous friction.

    Args:
        robot: the nominal arm (not modified).
        perturbation: what to add (its ``step`` is applied by the simulator, not here).

    Attributes:
        nominal: the arm as given.
        robot: the arm with the payload (a copy of the Pinocchio model), or ``nominal``.
        friction: D, shape (m,) [N·m·s/rad].
    """

    def __init__(self, robot: RobotModel, perturbation: Perturbation) -> None:
        self.nominal = robot
        self.perturbation = perturbation
        self.robot = robot if perturbation.payload is None else with_payload(robot, perturbation.payload)
        d = perturbation.friction_Nms_rad
        if d is not None and len(d) not in (1, robot.m):
            raise DesignConstantError("friction_Nms_rad", list(d), f"1 or {robot.m} values (one per joint)")
        self.friction = np.zeros(robot.m) if d is None else np.broadcast_to(np.asarray(d), (robot.m,)).copy()
        c = perturbation.coulomb_Nm
        if c is not None and len(c) not in (1, robot.m):
            raise DesignConstantError("coulomb_Nm", list(c), f"1 or {robot.m} values (one per joint)")
        self.coulomb = np.zeros(robot.m) if c is None else np.broadcast_to(np.asarray(c), (robot.m,)).copy()
        self._damped = bool(np.any(self.friction)) or bool(np.any(self.coulomb))

    @property
    def effort_limit(self) -> FloatArray:
        """The nominal arm's effort limits [N·m] (the perturbation does not change the drive)."""
        out: FloatArray = self.nominal.effort_limit
        return out

    @property
    def m(self) -> int:
        return self.robot.m

    @property
    def name(self) -> str:
        return self.nominal.name

    def forward_dynamics(self, q: FloatArray, qdot: FloatArray, tau: FloatArray) -> FloatArray:
        """q̈, shape (m,) [rad/s²], for τ at the joints before friction [N·m]. No checks (fast path)."""
        if not self._damped:
            return self.robot.forward_dynamics(q, qdot, tau)
        loss = self.friction * qdot + self.coulomb * np.tanh(qdot / COULOMB_VELOCITY_RAD_S)
        return self.robot.forward_dynamics(q, qdot, tau - loss)

    def B(self, q: ArrayLike) -> FloatArray:
        """The perturbed plant's B = M⁻¹(q) with the payload, shape (m, m) (for plots only)."""
        return self.robot.B(q)

    def describe(self) -> dict[str, Any]:
        """The nominal arm's description plus the perturbation."""
        return {**self.nominal.describe(), "perturbation": self.perturbation.describe()}


def tool_point(robot: RobotModel) -> FloatArray:
    """The tool point in the last joint's frame, shape (3,) [m].

    The origin of the last frame (in Pinocchio's frame order) fixed to the last
    joint, which URDF files put at the end effector (two_link: ``tool``); the
    joint's origin if no frame is attached to it.
    """
    model = robot.model
    jid = model.njoints - 1
    point = np.zeros(3)
    for frame in model.frames:
        if frame.parentJoint == jid:
            point = np.asarray(frame.placement.translation, dtype=np.float64).copy()
    return point


def last_link_mass(robot: RobotModel) -> float:
    """Mass of the last joint's body [kg] (after locking, so a locked gripper counts)."""
    return float(robot.model.inertias[robot.model.njoints - 1].mass)


def with_payload(robot: RobotModel, payload: Payload) -> RobotModel:
    """A new :class:`RobotModel` whose last link carries ``payload`` (``robot`` is unchanged)."""
    model = pin.Model(robot.model)  # a deep copy: the nominal arm keeps its inertias
    jid = model.njoints - 1
    pos = tool_point(robot) if payload.position_m is None else np.asarray(payload.position_m)
    rot = (0.4 * payload.mass_kg * payload.radius_m**2) * np.eye(3)
    model.inertias[jid] = model.inertias[jid] + pin.Inertia(payload.mass_kg, pos, rot)
    return RobotModel(
        model,
        name=robot.name,
        source=f"{robot.source} + payload {payload.mass_kg:g} kg",
        visual_model=robot.visual_model,
        collision_model=robot.collision_model,
        locked=robot.locked,
        urdf_path=robot.urdf_path,
    )
