"""The paper's Section 4 cases as ready-made design constants.

Case 1 (eq. (88), |e_i| <= 1°): b̲ = 0.152, ψ_f = 1, ψ_μ = 0.01,
δ_μ = Δ = 0.002, Φ = 0.3, λ_1 = λ_2 = 20, k_s = 20, σ_f = σ_v = σ_μ = 0.15.
Case 2 (eq. (90), |e_i| <= 0.5°): the same with λ = 30, Φ = 0.26.

The paper does not give the adaptive gains k_f, k_μ; pinadapt uses
k_fi = 1 and k_μ = 0.01. The steady-state error is insensitive to both
(case 1: 0.74-0.80° over k_f, k_μ ∈ [0.1, 10] with the first networks;
0.761-0.768° on joint 1 for k_μ ∈ {0.001, 0.01, 1} with the default ones),
but k_μ sets the stiffness of the soft projection in (54b): with k_μ = 1 the
closed loop needed 1.49 M right-hand-side evaluations with RK45 (113 s),
with k_μ = 0.01 it needs 31 k (2.2 s). A fixed-step prototype found k_μ ≈ 5e-4 .. 5e-3
workable at 0.2 ms steps; 0.01 keeps the paper's cases met at 5 kHz too.
"""

from __future__ import annotations

import math

from pinadapt.control.constants import DesignConstants
from pinadapt.errors import DesignConstantError

#: Adaptive gains chosen by pinadapt (not in the paper).
DEFAULT_K_F = 1.0
DEFAULT_K_MU = 0.01

PAPER_CASES: dict[float, dict[str, float]] = {
    1.0: {"Phi": 0.3, "lambdas": 20.0},
    0.5: {"Phi": 0.26, "lambdas": 30.0},
}


def paper_constants(bound_deg: float = 1.0) -> DesignConstants:
    """The constants of the paper's case for a ±1° (case 1) or ±0.5° (case 2) bound."""
    try:
        key = float(bound_deg)
    except (TypeError, ValueError):
        key = math.nan
    if key not in PAPER_CASES:
        raise DesignConstantError("bound_deg", bound_deg, "1.0 (paper case 1) or 0.5 (paper case 2)")
    case = PAPER_CASES[key]
    return DesignConstants(
        b_lower=0.152,
        psi_f=1.0,
        psi_mu=0.01,
        delta_mu=0.002,
        Delta=0.002,
        Phi=case["Phi"],
        lambdas=case["lambdas"],
        k_s=20.0,
        sigma_v=0.15,
        sigma_f=0.15,
        sigma_mu=0.15,
        k_f=DEFAULT_K_F,
        k_mu=DEFAULT_K_MU,
    )
