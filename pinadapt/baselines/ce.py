"""The certainty-equivalence law (50): the one the paper shows can fail as μ̂ → 0.

With the estimates f̂ (47a) and μ̂ (47b) in place of f^a, μ^a in (26):

    u = S_1 ū / μ̂,   ū = -k_s‖S‖ - S_1ᵀf̂ - S_1ᵀv - σ_v‖v‖ - σ_f‖f̂‖      (50), (61)

The networks, the constants and the adaptive laws are those of the paper's
controller (51): (54a) for Θ_f and (54b) for θ_0, with u_0 the effort the
plant actually receives, here u_0 = ū/μ̂ (the gradient term k_μ S_Φ u_0 ζ_0
comes from S_Φ Ṡ_Φ ∋ μ̃ u_0, so it must use the applied effort), u' (55) and
ρ (56) unchanged. Only the effort differs: (51) has μ̂ū/(μ̂² + δ_μ), bounded
by |ū|/(2√δ_μ); (50) has ū/μ̂, unbounded as μ̂ → 0 (Section 3: "the estimate
μ̂ cannot be guaranteed to be away from zero for any given time t").

**Initial weights.** From θ_0 = 0 (the paper's start), μ̂(0) = 0 and (50) is
infinite at t = 0. :func:`prior_mu_weights` gives the stated alternative:
θ_0 fitted (least squares over the tube of the networks) to b̂_ij = b̲ δ_ij,
i.e. μ̂ ≈ b̲ in every direction, the one thing the designer knows about μ (7).

This module imports no robotics library: like (51), the law never sees the plant.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.control import law
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import ControlTerms, RobustAdaptiveController
from pinadapt.control.error_metric import s1
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks, StructuredMu
from pinadapt.errors import DesignConstantError

FloatArray = NDArray[np.float64]

__all__ = ["CertaintyEquivalenceController", "prior_mu_weights"]


class CertaintyEquivalenceController:
    """The CE law (50) with the adaptive laws (54a-b) of (51), behind the same interface.

    Args:
        constants: the design constants of (51) (δ_μ is unused by (50)).
        networks: the RBF layout for f̂ and μ̂ (those of (51)).
        layout: outputs and relative degrees.
        weights0: θ(0) = [vec(Θ_f), θ_0], shape (n_weights,); default zero
            (then u(0) is infinite), see :func:`prior_mu_weights`.
        weights0_note: how θ(0) was chosen (recorded by :meth:`describe`).
    """

    def __init__(
        self,
        constants: DesignConstants,
        networks: Networks,
        layout: OutputLayout,
        *,
        weights0: ArrayLike | None = None,
        weights0_note: str | None = None,
    ) -> None:
        self._core = RobustAdaptiveController(constants, networks, layout)
        self.constants = constants
        self.networks = networks
        self.layout = layout
        self.metric = self._core.metric
        n = self._core.n_weights
        self._w0 = np.zeros(n) if weights0 is None else as_array(weights0, (n,), "weights0").copy()
        self._w0_note = weights0_note or ("zero" if weights0 is None else "given by the caller")

    @property
    def n_weights(self) -> int:
        """Length of θ = [vec(Θ_f), θ_0]."""
        return self._core.n_weights

    def initial_weights(self) -> FloatArray:
        """θ(0) (a copy)."""
        return self._w0.copy()

    def weight_rate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(u, θ̇) with u from (50) and θ̇ from (54a-b) at u_0 = ū/μ̂. No checks (fast path)."""
        terms, zeta_f, zeta_0 = self._terms(x, desired, weights)
        return terms.u, self._core._rate(terms, zeta_f, zeta_0)

    def evaluate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> ControlTerms:
        """The law's terms at one instant (u0 = ū/μ̂, mu_law = μ̂). No checks."""
        return self._terms(x, desired, weights)[0]

    def _terms(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> tuple[ControlTerms, Any, Any]:
        terms, zeta_f, zeta_0 = self._core._evaluate(x, desired, weights)  # S, v, f̂, μ̂, ū, u' (55), ρ (56)
        u_0 = law.u0_certainty_equivalence(terms.mu_hat, terms.u_bar)  # (50): ū/μ̂
        u = s1(terms.S, terms.norm_S, self.constants.Phi) * u_0  # (50) = S_1 u_0, S_1 (27)
        return terms._replace(u=u, u0=u_0), zeta_f, zeta_0

    def describe(self) -> dict[str, Any]:
        """Every constant, gain and network setting, as plain data."""
        return {
            "law": "certainty equivalence (50) with the adaptive laws (54a-b), u_0 = u_bar/mu_hat",
            "constants": self.constants.to_dict(),
            "networks": self.networks.describe(),
            "n_weights": self.n_weights,
            "initial_weights": self._w0_note,
        }


def prior_mu_weights(networks: Networks, m: int, b_lower: float, q_samples: ArrayLike) -> FloatArray:
    """θ(0) with Θ_f = 0 and θ_0 the least-squares fit of b̂_ij(q) = b̲ δ_ij at ``q_samples``.

    Then μ̂ = S_eᵀ B̂ S_e ≈ b̲ for every direction S_e over the sampled region:
    the lower bound (7), known to the designer, as the initial guess of μ.

    Args:
        networks: the layout (structured μ̂ only).
        m: number of joints.
        b_lower: b̲ [1/(kg·m²)].
        q_samples: joint positions to fit at, shape (N, m) [rad].

    Returns:
        θ(0), shape (m·l_f + n_0,).
    """
    from pinadapt.design.approximation import ridge_lstsq

    mu = networks.mu
    if not isinstance(mu, StructuredMu):
        raise DesignConstantError("networks.mu.kind", mu.kind, "'structured' for the b̲ prior")
    qs = np.asarray(q_samples, dtype=np.float64)
    if qs.ndim != 2 or qs.shape[1] != m:
        raise DesignConstantError("q_samples shape", qs.shape, f"(N, {m})")
    x = np.zeros((qs.shape[0], 2 * m))
    x[:, 0::2] = qs
    iu, ju = np.triu_indices(m)
    target = np.where(iu == ju, float(b_lower), 0.0)[None, :].repeat(qs.shape[0], axis=0)
    W = ridge_lstsq(mu.layer.features_batch(x), target, 1e-8)  # (l, pairs)
    theta_0 = np.asarray(W.T.ravel(), dtype=np.float64)
    return np.concatenate([np.zeros(m * networks.f_layer.size), theta_0])
