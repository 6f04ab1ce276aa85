"""The paper's Section 4 cases as ready-made design constants.

Case 1 (eq. (88), |e_i| <= 1°): b̲ = 0.152, ψ_f = 1, ψ_μ = 0.01,
δ_μ = Δ = 0.002, Φ = 0.3, λ_1 = λ_2 = 20, k_s = 20, σ_f = σ_v = σ_μ = 0.15.
Case 2 (eq. (90), |e_i| <= 0.5°): the same with λ = 30, Φ = 0.26.

The paper does not give the adaptive gains k_f, k_μ; pinadapt uses
k_fi = k_μ = 1 (README: the steady-state error changed by less than 0.06°
over k_f, k_μ ∈ [0.1, 10] in continuous time, so the middle value was kept).
"""

from __future__ import annotations

from pinadapt.constants import DesignConstants
from pinadapt.errors import DesignConstantError

#: Adaptive gains chosen by pinadapt (not in the paper).
DEFAULT_K_F = 1.0
DEFAULT_K_MU = 1.0

PAPER_CASES: dict[float, dict[str, float]] = {
    1.0: {"Phi": 0.3, "lambdas": 20.0},
    0.5: {"Phi": 0.26, "lambdas": 30.0},
}


def paper_constants(bound_deg: float = 1.0) -> DesignConstants:
    """The constants of the paper's case for a ±1° (case 1) or ±0.5° (case 2) bound."""
    key = float(bound_deg)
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
