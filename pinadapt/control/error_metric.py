"""The error metric S (8), its driving term v (10), S_1 (27) and S_Φ (28).

For output i with relative degree r_i and e_i = y_i - y_{d,i}:

    S_i = (d/dt + λ_i)^(r_i - 1) e_i
        = Σ_{k=0}^{r_i-1} C(r_i-1, k) λ_i^(r_i-1-k) e_i^(k)                 (8)

    Ṡ = f(x) + v(t) + B(x) u,                                               (11)
    v_i = -y_{d,i}^(r_i) + Σ_{k=1}^{r_i-1} C(r_i-1, k-1) λ_i^(r_i-k) e_i^(k)   (10)

Both are linear in e = x - y_d, so they are stored as constant matrices
A_S, A_v of shape (m, r) and evaluated as two matrix-vector products.
For a manipulator (r_i = 2): S = ė + λ e and v = -q̈_d + λ ė.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import positive_vector
from pinadapt.control.layout import OutputLayout

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ErrorMetric:
    """S (8) and v (10) for a layout and the constants λ_i > 0.

    Args:
        layout: outputs and relative degrees.
        lambdas: λ_i, shape (m,), 1/s.
    """

    layout: OutputLayout
    lambdas: FloatArray
    A_S: FloatArray = field(init=False, repr=False, compare=False)
    A_v: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lam = positive_vector(self.lambdas, self.layout.m, "lambda")
        lam.setflags(write=False)
        object.__setattr__(self, "lambdas", lam)
        m, r = self.layout.m, self.layout.r
        a_s = np.zeros((m, r))
        a_v = np.zeros((m, r))
        col = 0
        for i, ri in enumerate(self.layout.relative_degrees):
            for k in range(ri):
                a_s[i, col + k] = comb(ri - 1, k) * lam[i] ** (ri - 1 - k)  # (8)
                if k >= 1:
                    a_v[i, col + k] = comb(ri - 1, k - 1) * lam[i] ** (ri - k)  # (10)
            col += ri
        for a in (a_s, a_v):
            a.setflags(write=False)
        object.__setattr__(self, "A_S", a_s)
        object.__setattr__(self, "A_v", a_v)

    def s_and_v(self, x: FloatArray, desired: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return S (8) and v (10), each shape (m,), for state x (r,) and desired (m, r̄+1)."""
        y_d, y_d_top = self.layout.split_desired(desired)
        e = x - y_d
        return self.A_S @ e, self.A_v @ e - y_d_top

    def error_bound(self, Phi: float) -> FloatArray:
        """Steady-state bound λ_i^(1 - r_i) Φ on |e_i| (Theorem 2), shape (m,)."""
        rd = np.asarray(self.layout.relative_degrees, dtype=np.float64)
        return np.asarray(self.lambdas ** (1.0 - rd) * Phi)


def sat(norm_S: float, Phi: float) -> float:
    """sat(‖S‖/Φ) (29): 1 outside the boundary layer, ‖S‖/Φ inside."""
    return 1.0 if norm_S > Phi else norm_S / Phi


def s_phi(norm_S: float, Phi: float) -> float:
    """S_Φ = ‖S‖ - Φ sat(‖S‖/Φ) (28): the distance of ‖S‖ outside the layer, else 0."""
    return norm_S - Phi if norm_S > Phi else 0.0


def s1(S: FloatArray, norm_S: float, Phi: float) -> FloatArray:
    """S_1 (27): S/‖S‖ if ‖S‖ > Φ, else S/Φ. Shape (m,)."""
    return S / (norm_S if norm_S > Phi else Phi)
