"""One backward-Euler step of the μ̂ ODE of (54b) along ζ_0 (derivation: :mod:`pinadapt.control.digital`, item 1).

With x and ū held over a sample, μ̂ = θ_0ᵀζ_0 obeys dμ̂/dt = k_μ S_Φ ‖ζ_0‖² G(μ̂),

    G(μ̂) = [μ̂ ū + ρ(μ̂) σ_μ sgn(μ) |ū| (|μ̂| + 1)] / (μ̂² + δ_μ),

and the sampled-data step solves μ̂_{k+1} = μ̂_k + h G(μ̂_{k+1}), h = T k_μ S_Φ ‖ζ_0‖².
"""

from __future__ import annotations

import math

from pinadapt.control.law import rho


def mu_rate_factor(
    mu: float, ubar: float, sigma_mu: float, sign: int, delta_mu: float, b_lower: float, psi_mu: float, Delta: float
) -> float:
    """[μ̂ ū + ρ(μ̂) σ_μ sgn(μ) |ū| (|μ̂| + 1)] / (μ̂² + δ_μ): F(μ̂) / (k_μ S_Φ ‖ζ_0‖²)."""
    return (mu * ubar + rho(mu, b_lower, psi_mu, Delta) * sigma_mu * sign * abs(ubar) * (abs(mu) + 1.0)) / (
        mu * mu + delta_mu
    )


def implicit_mu_step(
    mu0: float,
    ubar: float,
    h: float,
    sigma_mu: float,
    sign: int,
    delta_mu: float,
    b_lower: float,
    psi_mu: float,
    Delta: float,
    *,
    tol: float = 1e-12,
    max_iter: int = 100,
) -> float:
    """Solve μ = μ0 + h G(μ), G = :func:`mu_rate_factor`, h = T k_μ S_Φ ‖ζ_0‖² >= 0.

    G is continuous and bounded, |G| <= |ū| ((1 + σ_μ)/(2√δ_μ) + σ_μ/δ_μ), so
    [μ0, μ0 ± h·bound] brackets a root; the Illinois variant of regula falsi
    finds it while keeping the bracket. Returns μ0 when h = 0.
    """
    if h <= 0.0 or ubar == 0.0:
        return mu0
    args = (ubar, sigma_mu, sign, delta_mu, b_lower, psi_mu, Delta)

    def resid(mu: float) -> float:
        return mu - mu0 - h * mu_rate_factor(mu, *args)

    r0 = resid(mu0)
    if r0 == 0.0:
        return mu0
    # |G(μ)| <= |ū| (|μ| (1 + σ_μ) + σ_μ) / (μ² + δ_μ) <= |ū| ((1 + σ_μ)/(2√δ_μ) + σ_μ/δ_μ)
    bound = abs(ubar) * ((1.0 + sigma_mu) / (2.0 * math.sqrt(delta_mu)) + sigma_mu / delta_mu)
    a, fa = mu0, r0
    b = mu0 + (h * bound if r0 < 0.0 else -h * bound) * 1.01
    fb = resid(b)
    if fa * fb > 0.0:  # cannot happen for a finite bound; fall back to no update
        return mu0
    scale = max(1.0, abs(mu0), abs(b))
    for _ in range(max_iter):
        den = fb - fa
        c = b - fb * (b - a) / den if den != 0.0 else 0.5 * (a + b)
        if not (min(a, b) <= c <= max(a, b)):  # rounding pushed it out: bisect
            c = 0.5 * (a + b)
        fc = resid(c)
        if fc == 0.0 or abs(c - b) < tol * scale:
            return c
        if fc * fb < 0.0:
            a, fa = b, fb
        else:
            fa *= 0.5  # Illinois: halve the weight of the end that stays
        b, fb = c, fc
    return 0.5 * (a + b)
