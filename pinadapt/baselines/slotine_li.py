"""The Slotine-Li adaptive controller on Pinocchio's joint torque regressor.

Slotine & Li, "On the adaptive control of robot manipulators", IJRR 6(3),
1987 (and *Applied Nonlinear Control*, 1991, Section 9.2). The classic choice
when the structure of the model is known and only its parameters are not:
the arm's dynamics are linear in the inertial parameters π (10 per body:
m, m·c, the rotational inertia; Pinocchio's ``Inertia.toDynamicParameters``),

    M(q) a + C(q, q̇) b + g(q) = Y(q, q̇; b, a) π.

With the reference velocity q̇_r = q̇_d - Λe and s = q̇ - q̇_r = ė + Λe:

    τ = Y(q, q̇; q̇_r, q̈_r) θ̂ - K_D s,        θ̂̇ = -Γ Yᵀ s

**The regressor from Pinocchio.** ``pinocchio.computeJointTorqueRegressor(q, v, a)``
gives Y_RNEA with RNEA(q, v, a) = Y_RNEA π, i.e. C(q, v) v with one velocity.
Slotine-Li needs C(q, q̇) q̇_r with C the Christoffel form, for which Ṁ - 2C
is skew-symmetric; that form is bilinear and symmetric in its two
velocities, so by polarisation

    C(q, q̇) q̇_r = ¼ [c(q̇ + q̇_r) - c(q̇ - q̇_r)],   c(v) = C(q, v) v,

    Y(q, q̇; q̇_r, q̈_r) = Y_RNEA(q, 0, q̈_r) + ¼ [Y_RNEA(q, q̇ + q̇_r, 0) - Y_RNEA(q, q̇ - q̇_r, 0)]

(the gravity columns cancel in the difference). With q̇_r = q̇, q̈_r = q̈ it
is Y_RNEA(q, q̇, q̈): Y(q, q̇; q̇, q̈) π = RNEA(q, q̇, q̈) (tested).

pinadapt's gains: Λ = λ of (51), K_D = k_s/b̲ (the PD gain, see
:mod:`pinadapt.baselines.pd`), Γ = γ I. θ̂(0) = 0 unless given: like the
paper's networks, the controller starts knowing nothing of the parameters,
only the structure of the model (the regressor, which needs the kinematics).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, positive, positive_vector
from pinadapt.control.controller import ControlTerms
from pinadapt.control.error_metric import ErrorMetric
from pinadapt.control.interface import model_free_terms
from pinadapt.control.layout import OutputLayout, unpack_manipulator_state
from pinadapt.plant.robot import RobotModel

FloatArray = NDArray[np.float64]

__all__ = ["SlotineLiController", "inertial_parameters"]


def inertial_parameters(robot: RobotModel) -> FloatArray:
    """π of the model: 10 dynamic parameters per body, shape (10 m,) (Pinocchio's order)."""
    model = robot.model
    return np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])


class SlotineLiController:
    """τ = Y θ̂ - K_D s, θ̂̇ = -Γ Yᵀ s (Slotine & Li 1987) on the kinematics of ``robot``.

    Args:
        robot: the arm whose kinematic structure gives the regressor (its
            inertial parameters are NOT used, unless given as ``theta0``).
        lambdas: Λ, scalar or shape (m,) [1/s].
        k_d: K_D, scalar or shape (m,) [N·m·s/rad].
        gamma: Γ = γ I, γ > 0.
        theta0: θ̂(0), shape (10 m,); default zero.
        gain_note: how the gains were chosen (recorded by :meth:`describe`).
    """

    def __init__(
        self,
        robot: RobotModel,
        lambdas: Any,
        k_d: Any,
        gamma: float,
        *,
        theta0: ArrayLike | None = None,
        gain_note: str = "given",
    ) -> None:
        self.robot = robot
        self._data = robot.model.createData()
        m = robot.m
        self.layout = OutputLayout.manipulator(m)
        self.metric = ErrorMetric(self.layout, positive_vector(lambdas, m, "lambdas"))
        self.lam = self.metric.lambdas
        self.k_d = positive_vector(k_d, m, "k_d")
        self.gamma = positive(gamma, "gamma")
        n = 10 * (robot.model.njoints - 1)
        self._theta0 = np.zeros(n) if theta0 is None else as_array(theta0, (n,), "theta0").copy()
        self.gain_note = gain_note

    @property
    def n_weights(self) -> int:
        """Length of θ̂: 10 inertial parameters per body."""
        return int(self._theta0.size)

    def initial_weights(self) -> FloatArray:
        """θ̂(0) (a copy)."""
        return self._theta0.copy()

    def regressor(self, q: FloatArray, qdot: FloatArray, qdot_r: FloatArray, qddot_r: FloatArray) -> FloatArray:
        """Y(q, q̇; q̇_r, q̈_r), shape (m, 10 m): Y π = M q̈_r + C(q, q̇) q̇_r + g (module docstring).

        Args:
            q, qdot: joint positions [rad] and velocities [rad/s], shape (m,).
            qdot_r, qddot_r: reference velocity [rad/s] and acceleration [rad/s²], shape (m,).
        """
        model, data = self.robot.model, self._data
        qp = self.robot.pin_configuration(q)
        zero = np.zeros(q.size)
        y_acc = np.array(pin.computeJointTorqueRegressor(model, data, qp, zero, qddot_r))  # M q̈_r + g
        y_plus = np.array(pin.computeJointTorqueRegressor(model, data, qp, qdot + qdot_r, zero))
        y_minus = np.array(pin.computeJointTorqueRegressor(model, data, qp, qdot - qdot_r, zero))
        return y_acc + 0.25 * (y_plus - y_minus)  # polarisation: C(q, q̇) q̇_r

    def weight_rate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(τ, θ̂̇). No checks (fast path)."""
        q, qdot = unpack_manipulator_state(x)
        e = q - desired[:, 0]
        edot = qdot - desired[:, 1]
        qdot_r = desired[:, 1] - self.lam * e
        qddot_r = desired[:, 2] - self.lam * edot
        s = edot + self.lam * e
        Y = self.regressor(q, qdot, qdot_r, qddot_r)
        return Y @ weights - self.k_d * s, -self.gamma * (Y.T @ s)

    def evaluate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> ControlTerms:
        """S = s, v and τ (μ̂, ρ, f̂: NaN, the law has none)."""
        return model_free_terms(self.metric, x, desired, self.weight_rate(x, desired, weights)[0])

    def describe(self) -> dict[str, Any]:
        """The law, its gains and θ̂(0)."""
        return {
            "law": "Slotine-Li (1987): tau = Y(q,qd,qd_r,qdd_r) theta - K_D s, dtheta/dt = -Gamma Y^T s",
            "regressor": "pinocchio.computeJointTorqueRegressor, Christoffel C by polarisation",
            "n_parameters": self.n_weights,
            "Lambda_1_s": self.lam.tolist(),
            "K_D_Nms_rad": self.k_d.tolist(),
            "Gamma": f"{self.gamma:g} * I",
            "gains_chosen": self.gain_note,
            "initial_weights": "zero" if not np.any(self._theta0) else "given (theta0, e.g. the nominal URDF's)",
        }
