"""Computed torque with the exact Pinocchio model: the ideal, model-based reference.

    τ = M(q) (q̈_d - K_D ė - K_P e) + C(q, q̇) q̇ + g(q)

(Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, Section 8.3;
"inverse dynamics control"). With the exact model the closed loop is
ë + K_D ė + K_P e = 0. pinadapt takes K_P = λ², K_D = 2λ (both poles at -λ),
the λ of (51)'s error metric S = ė + λe, so the error decays at the rate the
paper's design asks of S.

Unlike every other controller here, this one **sees the plant's nominal
model** (M by CRBA, C q̇ + g by RNEA, from the :class:`~pinadapt.plant.robot.RobotModel`
it is given). On a perturbed plant (payload, friction, disturbance) its
model is the nominal one, so the mismatch acts on it as on the others.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import positive_vector
from pinadapt.control.controller import ControlTerms
from pinadapt.control.error_metric import ErrorMetric
from pinadapt.control.interface import Stateless, model_free_terms
from pinadapt.control.layout import OutputLayout, unpack_manipulator_state
from pinadapt.plant.robot import RobotModel

FloatArray = NDArray[np.float64]

__all__ = ["ComputedTorqueController"]


class ComputedTorqueController(Stateless):
    """τ = M(q)(q̈_d - 2λė - λ²e) + h(q, q̇) with the model of ``model``.

    Args:
        model: the arm whose M, h the law uses (the plant's nominal model).
        lambdas: λ_i, scalar or shape (m,) [1/s]: K_P = λ², K_D = 2λ.
        gain_note: how the gains were chosen (recorded by :meth:`describe`).
    """

    def __init__(self, model: RobotModel, lambdas: Any, *, gain_note: str = "given") -> None:
        self.model = model
        self.layout = OutputLayout.manipulator(model.m)
        lam = positive_vector(lambdas, model.m, "lambdas")
        self.metric = ErrorMetric(self.layout, lam)
        self.k_p = lam**2
        self.k_d = 2.0 * lam
        self.gain_note = gain_note

    def weight_rate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(τ, empty): inverse dynamics of the commanded acceleration. No checks (fast path)."""
        q, qdot = unpack_manipulator_state(x)
        e = q - desired[:, 0]
        edot = qdot - desired[:, 1]
        a = desired[:, 2] - self.k_d * edot - self.k_p * e
        return self.model.inverse_dynamics(q, qdot, a), np.zeros(0)  # M a + C q̇ + g (RNEA)

    def evaluate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> ControlTerms:
        """S, v and τ (μ̂, ρ, f̂: NaN, the law has none)."""
        return model_free_terms(self.metric, x, desired, self.weight_rate(x, desired, weights)[0])

    def describe(self) -> dict[str, Any]:
        """The law and its gains."""
        return {
            "law": "computed torque: tau = M(q)(qdd_d - K_D edot - K_P e) + C(q,qd)qd + g(q), exact nominal model",
            "model": f"the plant's nominal Pinocchio model ({self.model.name})",
            "K_P_1_s2": self.k_p.tolist(),
            "K_D_1_s": self.k_d.tolist(),
            "gains_chosen": self.gain_note,
            "initial_weights": "none (no internal state)",
        }
