"""The plant's input gain B(x), measured from the sampled response (for the ZOH gain limit).

The sampled-data step (:mod:`pinadapt.control.digital`) must know how strongly the
plant answers a held torque, because a zero-order-hold loop is stable only
while T times its loop gain stays below a limit. The paper's μ̂ (47b) is not
that knowledge: (54b) is a Lyapunov gradient law that drives μ̂ down to the
soft-projection ramp b̲ - ψ_μ - Δ in every direction S_e it visits, while the
true μ(X) = S_eᵀ ½(B + Bᵀ) S_e of the two-link arm ranges over
[0.152, 7.66] along the paper's trajectory. This module measures it.

Over one sample [t_k, t_k + T) with the torque u_k held, (1) gives for the
top derivative of each output, the last entry of x per output (q̇_i for an
arm),

    a_k := (y^(r-1)(t_{k+1}) - y^(r-1)(t_k)) / T = f(x_k) + B(x_k) u_k + O(T).

The unknown drift f cancels in the difference of two consecutive samples
(the same idea as incremental nonlinear dynamic inversion, INDI):

    Δa_k := a_k - a_{k-1} = B(x_k) Δu_k + O(T),     Δu_k := u_k - u_{k-1}.

B̂ has the structure of Remark 5, (81): symmetric, b̂_ij(x) = θ_ijᵀ ζ(x) on
one shared RBF layer (for an arm B = M⁻¹(q) is symmetric). The weights follow
the normalised LMS step on the prediction error ε = Δa_k - B̂(x_k) Δu_k,

    θ ← θ + γ Jᵀ ε / (Δu_ref² + ‖J‖²),     J = ∂(B̂ Δu)/∂θ,   0 < γ < 2,

which cannot diverge for any sample time: the a-posteriori error is
(1 - γ‖J‖²/(Δu_ref² + ‖J‖²)) ε. Δu_ref [input units, N·m] makes increments
much smaller than it (where the O(T) terms and measurement noise dominate
Δa) move the weights little. The increments are largest exactly when the
held torque alternates from sample to sample, i.e. when the ZOH loop gain is
too high, so the estimate is sharpest where the gain limit needs it.

The estimator sees only measured states and the torques actually applied
(with ``input_delay`` samples of latency, the torque computed that many
samples earlier). It never sees the plant. Weights start at zero.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import positive
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import RBFLayer
from pinadapt.errors import DesignConstantError

FloatArray = NDArray[np.float64]

#: Rows of the sample history (see ``IncrementalGainEstimator.__init__``).
_TOP, _A, _U, _U2 = range(4)

#: Defaults of :class:`IncrementalGainEstimator` (printed with every sampled run).
ESTIMATOR_DEFAULTS: dict[str, float] = {"step": 0.5, "du_ref": 10.0}


class IncrementalGainEstimator:
    """B̂(x) from the increments of the sampled response (module docstring).

    Args:
        layer: RBF layer ζ(x) shared by every b̂_ij; its ``inputs`` index x, shape (r,).
        layout: outputs and relative degrees of the plant.
        sample_time: T [s].
        step: γ of the normalised LMS step, 0 < γ < 2.
        du_ref: Δu_ref [input units, N·m for an arm], > 0.

    Attributes:
        theta: weights, shape (m(m+1)/2, l): row p holds θ_ij of pair p = (i <= j).
    """

    def __init__(
        self,
        layer: RBFLayer,
        layout: OutputLayout,
        sample_time: float,
        *,
        step: float = ESTIMATOR_DEFAULTS["step"],
        du_ref: float = ESTIMATOR_DEFAULTS["du_ref"],
    ) -> None:
        if int(layer.inputs.max()) >= layout.r:
            raise DesignConstantError("estimator layer.inputs", layer.inputs.tolist(), f"indices < r = {layout.r}")
        self.step = positive(step, "step")
        if self.step >= 2.0:
            raise DesignConstantError("step", step, "< 2 (normalised LMS)")
        self.du_ref = positive(du_ref, "du_ref")
        self.sample_time = positive(sample_time, "sample_time")
        self.layer = layer
        self.layout = layout
        m = layout.m
        self._iu, self._ju = np.triu_indices(m)
        self._c = np.where(self._iu == self._ju, 1.0, 2.0)
        self._top = np.cumsum(layout.relative_degrees) - 1  # index of y_i^(r_i - 1) in x
        self.theta = np.zeros((self._iu.size, layer.size))
        self.updates = 0
        # The sample history, in arrays that the compiled step (pinadapt.control.kernels) updates in place:
        # rows y^(r-1)(t_{k-1}), a_{k-2}, u applied over [t_{k-1}, t_k), u over [t_{k-2}, t_{k-1});
        # _set[row] says whether the row holds a value; ζ(x_{k-1}) is set with row 0.
        self._hist = np.zeros((4, m))
        self._zeta_prev = np.zeros(layer.size)
        self._set = np.zeros(4, dtype=np.int64)

    def _forget(self) -> None:
        self._set[:] = 0

    def reset(self) -> None:
        """Weights back to zero and the sample history forgotten."""
        self.theta[:] = 0.0
        self.updates = 0
        self._forget()

    def break_history(self) -> None:
        """Forget the last samples (after a missing or non-finite measurement); keep the weights."""
        self._forget()

    def update(self, x: FloatArray) -> FloatArray:
        """Take the measured x_k (shape (r,)); update θ from the last increment; return ζ(x_k).

        Uses a_{k-1} = (y^(r-1)(t_k) - y^(r-1)(t_{k-1}))/T, a_{k-2} and the torques
        applied over the two previous periods (recorded by :meth:`applied`).
        """
        zeta = self.layer.features(x)
        top = x[self._top]
        h, known = self._hist, self._set
        if known[_TOP] and known[_U]:
            a = (top - h[_TOP]) / self.sample_time  # a_{k-1}
            if known[_A] and known[_U2]:
                self._nlms(a - h[_A], h[_U] - h[_U2], self._zeta_prev)
            h[_A] = a
            known[_A] = 1
        else:
            known[_A] = 0
        h[_TOP] = top
        self._zeta_prev[:] = zeta
        known[_TOP] = 1
        return zeta

    def applied(self, u: FloatArray) -> None:
        """Record the torque applied over the coming period [t_k, t_k + T), shape (m,)."""
        h, known = self._hist, self._set
        h[_U2] = h[_U]
        known[_U2] = known[_U]
        h[_U] = u
        known[_U] = 1

    def replace_last_applied(self, u: FloatArray) -> None:
        """Correct the torque recorded by the last :meth:`applied` (the actuator clipped or rate-limited it)."""
        self._hist[_U] = u

    def _nlms(self, da: FloatArray, du: FloatArray, zeta: FloatArray) -> None:
        # C[i, p]: coefficient of b̂_p in (B̂ Δu)_i, pair p = (a, b), b̂_ab = b̂_ba
        iu, ju = self._iu, self._ju
        C = np.zeros((self.layout.m, iu.size))
        C[iu, np.arange(iu.size)] += du[ju]
        off = iu != ju
        C[ju[off], np.nonzero(off)[0]] += du[iu[off]]
        eps = da - C @ (self.theta @ zeta)  # prediction error of Δa = B Δu
        norm_j = float(np.sum(C * C)) * float(zeta @ zeta)  # ‖J‖²
        delta = np.outer(C.T @ eps, zeta) * (self.step / (self.du_ref**2 + norm_j))
        if np.all(np.isfinite(delta)):
            self.theta += delta
            self.updates += 1

    def b_hat(self, x: FloatArray, zeta: FloatArray | None = None) -> FloatArray:
        """B̂(x), shape (m, m), symmetric. ``zeta``: ζ(x) if already computed."""
        vals = self.theta @ (self.layer.features(x) if zeta is None else zeta)
        out = np.zeros((self.layout.m, self.layout.m))
        out[self._iu, self._ju] = vals
        out[self._ju, self._iu] = vals
        return out

    def mu(self, x: FloatArray, S_e: FloatArray, zeta: FloatArray | None = None) -> float:
        """μ̂_B = S_eᵀ B̂(x) S_e: the measured gain along the unit vector S_e, shape (m,)."""
        vals = self.theta @ (self.layer.features(x) if zeta is None else zeta)
        return float(np.sum(self._c * S_e[self._iu] * S_e[self._ju] * vals))

    def describe(self) -> dict[str, Any]:
        """Settings as plain data."""
        return {
            "kind": "incremental (Δa = B Δu), normalised LMS",
            "step": self.step,
            "du_ref": self.du_ref,
            "pairs": int(self._iu.size),
            "layer": self.layer.describe(),
            "initial_weights": "zero",
        }


def default_estimator_layer(networks: Any) -> RBFLayer:
    """The layer for B̂: μ̂'s layer when μ̂ is structured (on x), else f̂'s layer (on x)."""
    mu = networks.mu
    return mu.layer if getattr(mu, "kind", "") == "structured" else networks.f_layer
