"""The controller in a real loop: ``step(t, x, desired) -> u`` at a fixed sample time.

:class:`DigitalController` holds the mutable working state (the weights θ)
of a :class:`~pinadapt.controller.RobustAdaptiveController` and integrates
the adaptive laws (54a-b) itself between samples, so a user can call
``step`` from a 1 kHz loop with the measured state and the desired sample.

Weight update over one sample period T (θ_k → θ_{k+1}), with the torque
u_k = S_1 u_0 held (zero-order hold) over [t_k, t_k + T) and, like the
torque, the measured x, S, ζ held over the period:

* (54a), Θ_f: forward Euler, Θ_f += T Θ̇_f (not stiff: no 1/(μ̂² + δ_μ)).
* (54b), θ_0: the rate is a scalar times the regressor, θ̇_0 = (g + p) ζ_0(X),
  so θ_0 moves along ζ_0 only and μ̂ = θ_0ᵀζ_0 obeys, with ū (61) held
  (ū does not depend on μ̂), the scalar autonomous ODE

      dμ̂/dt = F(μ̂) = k_μ S_Φ ‖ζ_0‖² [μ̂ ū + ρ(μ̂) σ_μ sgn(μ) |ū| (|μ̂| + 1)] / (μ̂² + δ_μ)

  which is stiff right after t = 0 (NOTES.md: rates of order 1e6/s), so
  forward Euler overshoots μ̂ by orders of magnitude at 1 ms. The update
  takes one backward-Euler step of this ODE instead,

      μ̂_{k+1} = μ̂_k + T F(μ̂_{k+1}),   θ_{0,k+1} = θ_{0,k} + (μ̂_{k+1} - μ̂_k) ζ_0/‖ζ_0‖²,

  solved on the scalar by bracketed secant/bisection. Backward Euler is
  L-stable and, for a scalar autonomous ODE, cannot step across an
  equilibrium of F, so μ̂ settles on the soft projection's quasi-equilibrium
  (ρ ∈ (0, 1) with μ̂ near b̲ - ψ_μ - Δ) as the continuous law does, instead
  of overshooting it. For T F' small it agrees with forward Euler to O(T²).

An optional ``on_nonfinite`` policy decides what a NaN/inf measurement does:
``"raise"`` (default, :class:`~pinadapt.errors.NonFiniteError`) or
``"hold"`` (return the last finite torque, weights untouched).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, positive
from pinadapt.control_law import rho
from pinadapt.controller import ControlTerms, RobustAdaptiveController
from pinadapt.errors import DesignConstantError, NonFiniteError

FloatArray = NDArray[np.float64]


class DigitalController:
    """A sampled-data controller: call :meth:`step` once per sample period.

    Args:
        controller: the (immutable) law and networks.
        sample_time: T [s], e.g. 1e-3 for a 1 kHz loop.
        weights: initial θ, shape (n_weights,); default zero.
        on_nonfinite: ``"raise"`` or ``"hold"`` for a NaN/inf measurement.

    Attributes:
        weights: θ, updated by every :meth:`step`.
        last: the :class:`ControlTerms` of the last step (None before).
    """

    def __init__(
        self,
        controller: RobustAdaptiveController,
        sample_time: float,
        *,
        weights: ArrayLike | None = None,
        on_nonfinite: str = "raise",
    ) -> None:
        self.controller = controller
        self.sample_time = positive(sample_time, "sample_time")
        if on_nonfinite not in ("raise", "hold"):
            raise DesignConstantError("on_nonfinite", on_nonfinite, "'raise' or 'hold'")
        self.on_nonfinite = on_nonfinite
        self._initial = (
            controller.initial_weights()
            if weights is None
            else as_array(weights, (controller.n_weights,), "weights").copy()
        )
        self.weights = self._initial.copy()
        self.last: ControlTerms | None = None
        self._u_hold = np.zeros(controller.layout.m)

    def reset(self) -> None:
        """Back to the initial weights and zero held torque."""
        self.weights = self._initial.copy()
        self.last = None
        self._u_hold = np.zeros(self.controller.layout.m)

    def step(self, t: float, x: ArrayLike, desired: ArrayLike) -> FloatArray:
        """One sample: the torque to hold until the next call, and the weight update.

        Args:
            t: sample time [s] (recorded only; the law is time-invariant given desired).
            x: measured state in the paper's order, shape (r,).
            desired: desired sample, shape (m, max r_i + 1).

        Returns:
            u, shape (m,), in the plant's input units (N·m for an arm).
        """
        ctl = self.controller
        xa = as_array(x, (ctl.layout.r,), "x", finite=False)
        da = as_array(desired, ctl.layout.desired_shape, "desired", finite=False)
        if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(da))):
            if self.on_nonfinite == "hold":
                return self._u_hold.copy()
            raise NonFiniteError(f"step at t={t}: measurement or desired sample is not finite: x={xa.tolist()}")
        return self._step(xa, da)

    def _step(self, x: FloatArray, desired: FloatArray) -> FloatArray:
        ctl = self.controller
        c = ctl.constants
        T = self.sample_time
        terms, zeta_f, zeta_0 = ctl._evaluate(x, desired, self.weights)
        self.last = terms
        if terms.s_phi > 0.0:
            n_f = ctl.n_f
            self.weights[:n_f] += (
                T * np.outer(ctl.k_f * terms.S * (terms.s_phi / (terms.s_phi + c.Phi)), zeta_f).ravel()
            )  # (54a), Euler
            zz = float(zeta_0 @ zeta_0)
            if zz > 0.0:
                mu_next = implicit_mu_step(
                    terms.mu_hat,
                    terms.u_bar,
                    T * c.k_mu * terms.s_phi * zz,
                    c.sigma_mu,
                    c.mu_sign,
                    c.delta_mu,
                    c.b_lower,
                    c.psi_mu,
                    c.Delta,
                )
                self.weights[n_f:] += ((mu_next - terms.mu_hat) / zz) * zeta_0  # (54b), backward Euler
        u = terms.u
        if np.all(np.isfinite(u)):
            self._u_hold = u
        return u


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
        c = b - fb * (b - a) / (fb - fa)
        fc = resid(c)
        if fc == 0.0 or abs(c - b) < tol * scale:
            return c
        if fc * fb < 0.0:
            a, fa = b, fb
        else:
            fa *= 0.5  # Illinois: halve the weight of the end that stays
        b, fb = c, fc
    return 0.5 * (a + b)
