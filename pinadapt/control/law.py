"""The control law (51)-(56) as pure functions of scalars and arrays.

Notation of the paper: S the error metric (8), S_1 (27), S_Φ (28), v (10),
f̂ the estimate of f (47a), μ̂ the estimate of μ (47b).

    ū  = -k_s‖S‖ - S_1ᵀf̂ - S_1ᵀv - σ_v‖v‖ - σ_f‖f̂‖                   (61)
    u_0 = μ̂ ū / (μ̂² + δ_μ)                                          (53), (60)
    u   = S_1 u_0                                                    (51)-(52)
    u'  = ū / (μ̂² + δ_μ)                                              (55)
    ρ   = 1 if |μ̂| <= b̲-ψ_μ-Δ;  (b̲-ψ_μ-|μ̂|)/Δ on the ramp;  0 if |μ̂| >= b̲-ψ_μ   (56)
    θ̇_ij = k_fi S_i S_Φ/(S_Φ+Φ) ζ_j(x)                                 (54a)
    θ̇_0j = k_μ S_Φ u_0 ζ_0j(X) + ρ k_μ σ_μ S_Φ sgn(μ)(|u_0| + |u'|) ζ_0j(X)   (54b)

The certainty-equivalence law (50), u = S_1 ū / μ̂, is here too
(:func:`u0_certainty_equivalence`) for comparison: it is unbounded as μ̂ → 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def u_bar(
    norm_S: float, S1: FloatArray, f_hat: FloatArray, v: FloatArray, k_s: float, sigma_v: float, sigma_f: float
) -> float:
    """ū (61), the bracket of (51). Units of Ṡ (for a manipulator rad/s²)."""
    return float(
        -k_s * norm_S
        - S1 @ f_hat
        - S1 @ v
        - sigma_v * math.sqrt(float(v @ v))
        - sigma_f * math.sqrt(float(f_hat @ f_hat))
    )


def u0(mu_hat: float, ubar: float, delta_mu: float) -> float:
    """u_0 = μ̂ ū / (μ̂² + δ_μ) (53). Bounded by |ū| / (2√δ_μ) for every μ̂."""
    return mu_hat * ubar / (mu_hat * mu_hat + delta_mu)


def u_prime(mu_hat: float, ubar: float, delta_mu: float) -> float:
    """u' = ū / (μ̂² + δ_μ) (55)."""
    return ubar / (mu_hat * mu_hat + delta_mu)


def u0_certainty_equivalence(mu_hat: float, ubar: float) -> float:
    """u_0 of the CE law (50): ū / μ̂. Infinite at μ̂ = 0, as the paper warns."""
    return ubar / mu_hat if mu_hat != 0.0 else math.copysign(math.inf, ubar)


def rho(mu_hat: float, b_lower: float, psi_mu: float, Delta: float) -> float:
    """The continuous switching function ρ (56), in [0, 1]."""
    a = abs(mu_hat)
    top = b_lower - psi_mu
    if a >= top:
        return 0.0
    if a <= top - Delta:
        return 1.0
    return (top - a) / Delta


def theta_f_rate(k_f: FloatArray, S: FloatArray, sphi: float, Phi: float, zeta: FloatArray) -> FloatArray:
    """Θ̇_f (54a), shape (m, l_f): row i is k_fi S_i S_Φ/(S_Φ+Φ) ζ(x). Zero in the layer."""
    if sphi <= 0.0:
        return np.zeros((S.size, zeta.size))
    return np.outer(k_f * S * (sphi / (sphi + Phi)), zeta)


def theta_0_rate_scalar(
    k_mu: float, sphi: float, u_0: float, rho_: float, sigma_mu: float, mu_sign: int, u_p: float
) -> tuple[float, float]:
    """The two scalar factors of (54b): θ̇_0 = (g + p) ζ_0(X).

    Returns:
        g: k_μ S_Φ u_0, the gradient part.
        p: ρ k_μ σ_μ S_Φ sgn(μ) (|u_0| + |u'|), the soft projection (σ-modification).
    """
    g = k_mu * sphi * u_0
    p = rho_ * k_mu * sigma_mu * sphi * mu_sign * (abs(u_0) + abs(u_p))
    return g, p
