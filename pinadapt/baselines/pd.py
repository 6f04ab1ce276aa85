"""PD control: the simplest baseline, with no model and nothing learned.

    τ = -K_D (ė + λ e) = -K_D ė - K_D λ e,   e = q - q_d, i.e. τ = -K_D S, S = ė + λe (8)

pinadapt's gain rule (the paper gives no PD): take the k_s term of (51),
u = -(k_s/μ̂) S for ‖S‖ > Φ, with μ̂ at the lower bound b̲ of μ (7) that
the design already knows. Then K_D = k_s/b̲ [N·m·s/rad] and K_P = λK_D, the
same λ and k_s as (51): PD is (51) without f̂, without the robust terms and
with μ̂ frozen at b̲. No gravity compensation (the model is unknown).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import positive, positive_vector
from pinadapt.control.controller import ControlTerms
from pinadapt.control.error_metric import ErrorMetric
from pinadapt.control.interface import Stateless, model_free_terms
from pinadapt.control.layout import OutputLayout

FloatArray = NDArray[np.float64]

__all__ = ["PDController", "pd_gain_from_design"]


def pd_gain_from_design(k_s: float, b_lower: float) -> float:
    """K_D = k_s / b̲ [N·m·s/rad]: the k_s term of (51) with μ̂ = b̲."""
    return positive(k_s, "k_s") / positive(b_lower, "b_lower")


class PDController(Stateless):
    """τ = -K_D (ė + λe) per joint, with no internal state.

    Args:
        layout: a manipulator's layout (r_i = 2).
        lambdas: λ_i, scalar or shape (m,) [1/s].
        k_d: K_D, scalar or shape (m,) [N·m·s/rad]; K_P = λ K_D.
        gain_note: how the gains were chosen (recorded by :meth:`describe`).
    """

    def __init__(self, layout: OutputLayout, lambdas: Any, k_d: Any, *, gain_note: str = "given") -> None:
        self.layout = layout
        m = layout.m
        self.metric = ErrorMetric(layout, positive_vector(lambdas, m, "lambdas"))
        self.k_d = positive_vector(k_d, m, "k_d")
        self.k_p = self.k_d * self.metric.lambdas
        self.gain_note = gain_note

    def weight_rate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(τ, empty). No checks (fast path)."""
        S, _ = self.metric.s_and_v(x, desired)
        return -self.k_d * S, np.zeros(0)

    def evaluate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> ControlTerms:
        """S, v and τ (μ̂, ρ, f̂: NaN, the law has none)."""
        return model_free_terms(self.metric, x, desired, self.weight_rate(x, desired, weights)[0])

    def describe(self) -> dict[str, Any]:
        """The law and its gains."""
        return {
            "law": "PD: tau = -K_D (edot + lambda e)",
            "lambdas": self.metric.lambdas.tolist(),
            "K_D_Nms_rad": self.k_d.tolist(),
            "K_P_Nm_rad": self.k_p.tolist(),
            "gains_chosen": self.gain_note,
            "initial_weights": "none (no internal state)",
        }
