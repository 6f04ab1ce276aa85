"""A plant whose robot compensates gravity itself, as Franka's does: the command excludes g(q).

Franka's joint-torque interface adds the gravity torque g(q) of its own model to
every command (and compensates friction); ros2_control setups with a gravity
compensation stage do the same. For such an arm the plant seen by the
controller is

    q̈ = ABA(q, q̇, τ + g_c(q)) = M(q)⁻¹ (τ − C(q, q̇) q̇ − (g(q) − g_c(q))),

with g the arm's gravity torque and g_c the one the robot adds. When the robot
compensates exactly (g_c = g, the default), this is the arm with gravity
zeroed: f(x) = −M⁻¹ C q̇ has no gravity term, and the design, the bounds and
the simulation see that plant. :class:`GravityCompensatedRobot` is a
:class:`~pinadapt.plant.robot.RobotModel` (its Pinocchio ``model`` has gravity
zero, so code that calls Pinocchio on it directly sees the same plant); with
``compensation=`` another model (the robot's nominal model while the arm
carries a payload, say) the residual g − g_c stays in its dynamics.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from pinadapt.errors import RobotModelError
from pinadapt.plant.robot import FloatArray, RobotModel

__all__ = ["GravityCompensatedRobot", "gravity_compensated"]


class GravityCompensatedRobot(RobotModel):
    """``robot`` behind a gravity compensation: the robot adds g_c(q) to the command (module docstring).

    Args:
        robot: the arm with its gravity (a :class:`~pinadapt.plant.robot.RobotModel`).
        compensation: the model whose gravity torque the robot adds, with the same
            joint names (default ``robot`` itself: exact compensation).

    Attributes:
        plant: the arm with gravity (``robot``).
        compensated_gravity_m_s2: the gravity vector the compensation cancels, shape (3,) [m/s²].
        gravity_compensated: True.

    ``gravity`` (the model's) is zero; ``source`` says the gravity is compensated,
    so a design made for the uncompensated arm is never taken for this one.
    """

    gravity_compensated = True

    def __init__(self, robot: RobotModel, *, compensation: RobotModel | None = None) -> None:
        if not isinstance(robot, RobotModel):
            raise RobotModelError(
                f"gravity compensation wraps a Pinocchio RobotModel, got {type(robot).__name__} (for an MJCF arm "
                "in MuJoCo load it with gravity=False, which is the exactly compensated arm)"
            )
        model = pin.Model(robot.model)  # a copy: the arm keeps its gravity
        model.gravity = pin.Motion.Zero()
        exact = compensation is None or compensation is robot
        source = f"{robot.source}; gravity compensated by the robot" + (
            "" if exact else f" (from the model {compensation.source})"  # type: ignore[union-attr]
        )
        super().__init__(
            model,
            name=robot.name,
            source=source,
            visual_model=robot.visual_model,
            collision_model=robot.collision_model,
            locked=robot.locked,
            urdf_path=robot.urdf_path,
        )
        self.reference_q = None if robot.reference_q is None else robot.reference_q.copy()
        self.reference_source = robot.reference_source
        self.reference_named = robot.reference_named
        self.reference_states = {k: v.copy() for k, v in robot.reference_states.items()}
        self.load_notes = list(robot.load_notes)
        self.visual_error = robot.visual_error
        self.plant = robot
        self.compensated_gravity_m_s2: FloatArray = np.asarray(robot.model.gravity.linear, dtype=np.float64).copy()
        self._residual: Callable[[FloatArray], FloatArray] | None = None
        if not exact:
            assert compensation is not None
            if tuple(compensation.joint_names) != tuple(robot.joint_names):
                raise RobotModelError(
                    f"compensation model joints {list(compensation.joint_names)} differ from the arm's "
                    f"{list(robot.joint_names)}"
                )
            self._residual = _residual_gravity(robot, compensation)

    def describe(self) -> dict[str, Any]:
        out = super().describe()
        out["gravity_compensated"] = True
        out["compensated_gravity_m_s2"] = self.compensated_gravity_m_s2.tolist()
        return out

    def residual_gravity(self, q: FloatArray) -> FloatArray:
        """g(q) − g_c(q) [N·m], shape (m,): the gravity torque the compensation leaves (zero when exact)."""
        if self._residual is None:
            return np.zeros(self.m)
        return self._residual(np.asarray(q, dtype=np.float64))

    # the dynamics of the zero-gravity model (exact compensation), less the residual when there is one
    def forward_dynamics(self, q: FloatArray, qdot: FloatArray, tau: FloatArray) -> FloatArray:
        if self._residual is None:
            return super().forward_dynamics(q, qdot, tau)
        return super().forward_dynamics(q, qdot, np.asarray(tau, dtype=np.float64) - self._residual(q))

    def forward_dynamics_function(self) -> Callable[[FloatArray, FloatArray, FloatArray], FloatArray]:
        if self._residual is None:
            return super().forward_dynamics_function()
        return self.forward_dynamics

    def bias(self, q: Any, qdot: Any) -> FloatArray:
        out = super().bias(q, qdot)
        return out if self._residual is None else out + self._residual(np.asarray(q, dtype=np.float64))

    def inverse_dynamics(self, q: FloatArray, qdot: FloatArray, qddot: FloatArray) -> FloatArray:
        out = super().inverse_dynamics(q, qdot, qddot)
        return out if self._residual is None else out + self._residual(q)


def gravity_compensated(robot: RobotModel, *, compensation: RobotModel | None = None) -> GravityCompensatedRobot:
    """``robot`` as the plant of an arm that adds g(q) to the command (:class:`GravityCompensatedRobot`).

    A robot already wrapped is returned as it is (with the default ``compensation``).
    """
    if isinstance(robot, GravityCompensatedRobot) and compensation is None:
        return robot
    return GravityCompensatedRobot(robot, compensation=compensation)


def _residual_gravity(robot: RobotModel, compensation: RobotModel) -> Callable[[FloatArray], FloatArray]:
    """q -> g(q) − g_c(q) [N·m] from the two models' generalized gravity (Pinocchio)."""
    arm, arm_data = robot.model, robot.model.createData()
    comp, comp_data = compensation.model, compensation.model.createData()

    def residual(q: FloatArray) -> FloatArray:
        g = pin.computeGeneralizedGravity(arm, arm_data, robot.pin_configuration(q))
        g_c = pin.computeGeneralizedGravity(comp, comp_data, compensation.pin_configuration(q))
        return np.asarray(g - g_c, dtype=np.float64)

    return residual
