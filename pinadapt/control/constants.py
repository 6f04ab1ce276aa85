"""Design constants of the robust adaptive controller (Theorem 2), frozen.

Symbols follow the paper; units for a manipulator (y = q in rad, u = τ in N·m,
B = M⁻¹ in 1/(kg·m²)) are given in brackets.

=========== ============ ==================================================
field       paper        meaning
=========== ============ ==================================================
b_lower     b̲            lower bound of |μ(X)| (7)            [1/(kg·m²)]
psi_f       ψ_f          bound on |f_i - f_i^a| (25a)         [rad/s²]
psi_mu      ψ_μ          bound on |μ - μ^a| (25b)             [1/(kg·m²)]
delta_mu    δ_μ          regulariser of (51)                  [1/(kg·m²)]²
Delta       Δ            width of the ρ ramp (56)             [1/(kg·m²)]
Phi         Φ            boundary layer of S (27)-(28)        [rad/s]
lambdas     λ_i          poles of S_i (8), one per output     [1/s]
k_s         k_s          gain of (51)                         [1/s]
sigma_v     σ_v          robust term on ‖v‖ (51)              [-]
sigma_f     σ_f          robust term on ‖f̂‖ (51)              [-]
sigma_mu    σ_μ          soft projection in (54b)             [-]
k_f         k_fi         adaptive gains of (54a), per output
k_mu        k_μ          adaptive gain of (54b)
mu_sign     sgn(μ)       +1 if ½(B+Bᵀ) > 0, -1 if < 0 (Assumption 1)
=========== ============ ==================================================
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from pinadapt._validate import nonnegative, numeric_array, positive, positive_vector
from pinadapt.errors import DesignConstantError

Vector = float | tuple[float, ...]


@dataclass(frozen=True)
class DesignConstants:
    """Every constant of the control law (51)-(56). Validated on construction.

    ``lambdas`` and ``k_f`` are a scalar (the same for every output) or one
    value per output; the controller broadcasts them to shape (m,).

    Raises:
        DesignConstantError: a constant is out of range; the message names it.
    """

    b_lower: float
    psi_f: float
    psi_mu: float
    delta_mu: float
    Delta: float
    Phi: float
    lambdas: Vector
    k_s: float
    sigma_v: float
    sigma_f: float
    sigma_mu: float
    k_f: Vector
    k_mu: float
    mu_sign: int = 1

    def __post_init__(self) -> None:
        for name in ("b_lower", "delta_mu", "Delta", "Phi", "k_s", "k_mu"):
            object.__setattr__(self, name, positive(getattr(self, name), name))
        for name in ("psi_f", "psi_mu", "sigma_v", "sigma_f", "sigma_mu"):
            object.__setattr__(self, name, nonnegative(getattr(self, name), name))
        for name in ("lambdas", "k_f"):
            value = getattr(self, name)
            arr = numeric_array(value, name)  # a number or a sequence of numbers (numpy's too), else a type error
            if arr.ndim == 0:
                object.__setattr__(self, name, positive(float(arr), name))
            elif arr.ndim == 1 and arr.size >= 1:
                vec = positive_vector(arr, arr.size, name)
                object.__setattr__(self, name, tuple(float(v) for v in vec))
            else:
                raise DesignConstantError(name, value, "a number > 0 or one per output (a 1-d sequence)")
        if isinstance(self.mu_sign, bool) or self.mu_sign not in (1, -1):
            raise DesignConstantError("mu_sign", self.mu_sign, "+1 or -1")
        object.__setattr__(self, "mu_sign", int(self.mu_sign))

    def lambda_vector(self, m: int) -> tuple[float, ...]:
        """λ_i as a tuple of length m."""
        return _broadcast(self.lambdas, m, "lambdas")

    def k_f_vector(self, m: int) -> tuple[float, ...]:
        """k_fi as a tuple of length m."""
        return _broadcast(self.k_f, m, "k_f")

    def replace(self, **changes: Any) -> DesignConstants:
        """A copy with some constants changed (validated again)."""
        data = asdict(self)
        data.update(changes)
        return DesignConstants(**data)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON-ready)."""
        data = asdict(self)
        for key in ("lambdas", "k_f"):
            if isinstance(data[key], tuple):
                data[key] = list(data[key])
        return data


def _broadcast(value: Vector, m: int, name: str) -> tuple[float, ...]:
    vec = positive_vector(value, m, name) if isinstance(value, tuple) else positive_vector(float(value), m, name)
    return tuple(float(v) for v in vec)
