"""The law (26) of Theorem 1: f^a and μ^a known, fitted offline, nothing adapted.

    u = S_1 / μ^a(X) [-k_s‖S‖ - S_1ᵀf^a(x) - S_1ᵀv - σ_v‖v‖ - σ_f‖f^a(x)‖]      (26)

f^a = Θ_fᵀζ(x) and μ^a = θ_0ᵀζ_0(X) are the controller's networks with the
weights of an offline least-squares fit to the plant
(:func:`pinadapt.design.approximation.estimate_psi`, which also measures ψ_f, ψ_μ of
(25a-b) on held-out samples). This is the paper's Section 2 setting: the
approximations are given, not learned. It is the certainty-equivalence
effort ū/μ (:mod:`pinadapt.baselines.ce`) at fixed weights, so it inherits its
singularity where μ^a = 0; over the fitted tube μ^a ≥ b̲ - ψ_μ > 0.

Theorem 1 asks k_s > √m ψ_f / ((1 - δ_0) Φ) with the *measured* ψ_f; with the
paper's k_s = 20 and the default networks' ψ_f ≈ 31 rad/s² on the two-link
arm that condition does not hold (it needs k_s ≳ 150), and pinadapt reports
the measured ψ's with every comparison rather than raising k_s for this law
alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt.baselines.ce import CertaintyEquivalenceController
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import ControlTerms
from pinadapt.control.interface import Stateless
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks

FloatArray = NDArray[np.float64]

__all__ = ["KnownApproximationController"]


class KnownApproximationController(Stateless):
    """(26) with fixed network weights θ_fit = [vec(Θ_f), θ_0] (no internal state).

    Args:
        constants: the design constants (k_s, σ_v, σ_f, Φ, λ are used).
        networks: the RBF layout the weights belong to.
        layout: outputs and relative degrees.
        fitted_weights: θ_fit, shape (m·l_f + n_0,), e.g. ``estimate_psi(...).weights``.
        fit_note: where the weights came from (recorded by :meth:`describe`).
    """

    def __init__(
        self,
        constants: DesignConstants,
        networks: Networks,
        layout: OutputLayout,
        fitted_weights: ArrayLike,
        *,
        fit_note: str = "given",
    ) -> None:
        self._ce = CertaintyEquivalenceController(constants, networks, layout, weights0=fitted_weights)
        self._fit = self._ce.initial_weights()
        self.constants = constants
        self.layout = layout
        self.fit_note = fit_note

    def weight_rate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(u, empty) with u from (26). No checks (fast path)."""
        return self._ce.evaluate(x, desired, self._fit).u, np.zeros(0)

    def evaluate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> ControlTerms:
        """The law's terms: μ̂ is μ^a, f̂ is f^a; ρ is reported but unused by (26)."""
        return self._ce.evaluate(x, desired, self._fit)

    def describe(self) -> dict[str, Any]:
        """The law, the constants and where f^a, μ^a came from."""
        return {
            "law": "known approximation (26) (Theorem 1): u = S_1 u_bar(f^a) / mu^a, fixed fitted weights",
            "constants": self.constants.to_dict(),
            "fitted_weights": self.fit_note,
            "initial_weights": "none (fixed fitted weights)",
        }
