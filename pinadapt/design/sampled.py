"""The design procedure at a sample time T: how wide the boundary layer must be for a ZOH loop.

The paper's procedure (Section 3, steps (1)-(5)) is in continuous time. A
digital loop holds the torque over T = 1/rate, and S then moves by
ΔS = T Ṡ per sample. The boundary layer ‖S‖ <= Φ of (27)-(28) does its job in
discrete time only if one sample cannot carry S across it; otherwise S
chatters through the layer from sample to sample (the quasi-sliding band of
discrete-time sliding-mode control is O(T)). Two loop gains [1/s] measure
this; the rule keeps T times each of them at or below κ_Φ = 1 (no overshoot
across the layer in one sample, the deadbeat limit of a ZOH integrator loop):

(R1) The layer's loop gain K_BL = Ṡ_max / Φ, with the largest rate of S in
     the layer in steady state on the trajectory tube (e ≈ 0, so v ≈ -y_d^(r)):

         Ṡ_max = F̄ + Q̄ + ρ_B [k_s Φ + (1 + σ_v) Q̄ + (1 + σ_f) F̄],

     from (11) Ṡ = f + v + B u: ‖f + v‖ <= F̄ + Q̄ with F̄ = max ‖f‖ and
     Q̄ = max ‖y_d^(r)‖ on the tube; u = S_1 u_0 with ‖S_1‖ <= 1 and, under the
     ZOH gain limit of :mod:`pinadapt.control.digital` (μ̂ no smaller than the gain it
     measures along S_e), ‖B u‖ <= ρ_B |ū|, where ρ_B = (1 + c_B)/(2 √c_B),
     c_B = b̄/b̲, bounds ‖B s‖ / (sᵀ B s) over unit s (Kantorovich's
     inequality for the symmetric B of an arm); |ū| is bounded by (67).
     T K_BL <= κ_Φ  ⇔  Φ >= Φ_min(T) = T Ṡ_max / κ_Φ.

(R2) The loop gain of the λė part of v (10) = -y_d^(r) + λ ė: in the layer
     the fast part of S sits in ė, ‖ė‖ ≲ Φ, and it enters Ṡ directly and
     through ū (the S_1ᵀv and σ_v‖v‖ terms, times ρ_B):

         K_λ = (1 + (1 + σ_v) ρ_B) λ,      T K_λ <= κ_Φ  ⇔  λ <= λ_max(T).

The design keeps the paper's guaranteed bound e_g = λ^(1-r) Φ (Theorem 2) and
the product k_s Φ of (78a): it raises Φ to Φ_min(T) where needed, scales
λ_i = Φ/e_g,i (r = 2) and k_s = (k_s Φ)/Φ, and leaves b̲, ψ, δ_μ, Δ, σ
unchanged, so (74a)-(78d) still hold. R1 and R2 together need
T² <= κ_Φ² e_g / (Ṡ_max c_λ), c_λ = 1 + (1 + σ_v) ρ_B: below that rate the
bound cannot be met and :func:`sampled_design` says so. Each condition
alone is necessary in this sense; requiring T (Ṡ_max + c_λ λ Φ) <= κ_Φ Φ (the
two together) would be sufficient but rules out 500 Hz for the paper's arm,
where the simulated loop meets ±1° (README, "Sampled-data control").

The bounds b̲, b̄, F̄, Q̄ are design-time knowledge of the plant on the
tube, as b̲ is in the paper (:func:`tube_bounds` computes them from any
plant with ``forward_dynamics``); the controller never sees the plant.
Manipulators (r_i = 2) only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinadapt._validate import positive
from pinadapt.control.constants import DesignConstants
from pinadapt.errors import DesignConstantError
from pinadapt.plant.base import Plant
from pinadapt.trajectories.base import Trajectory, sample_many

#: κ_Φ: one sample may carry S at most this many layer radii Φ.
DEFAULT_KAPPA_LAYER = 1.0

#: The rules of this module; :func:`sampled_design` and :func:`check_sampled` check those asked for.
RULES = ("R1", "R2")


def _check_rules(rules: tuple[str, ...]) -> None:
    unknown = sorted(set(rules) - set(RULES))
    if unknown:
        raise DesignConstantError("rules", unknown, f"a subset of {RULES}")


@dataclass(frozen=True)
class TubeBounds:
    """Bounds of the plant on the trajectory tube that the sampled-data rule needs.

    Attributes:
        b_lower: b̲, min eigenvalue of ½(B + Bᵀ) (7) [1/(kg·m²)].
        b_upper: b̄, max eigenvalue of ½(B + Bᵀ) [1/(kg·m²)].
        f_max: F̄ = max ‖f(x)‖ [rad/s²].
        qdd_max: Q̄ = max ‖y_d^(r)(t)‖, for an arm ‖q̈_d‖ [rad/s²].
    """

    b_lower: float
    b_upper: float
    f_max: float
    qdd_max: float

    def __post_init__(self) -> None:
        positive(self.b_lower, "b_lower")
        positive(self.b_upper, "b_upper")
        if self.b_upper < self.b_lower:
            raise DesignConstantError("b_upper", self.b_upper, f">= b_lower = {self.b_lower}")
        for name in ("f_max", "qdd_max"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0.0):
                raise DesignConstantError(name, v, ">= 0 and finite")

    def to_dict(self) -> dict[str, float]:
        """Plain data."""
        return {"b_lower": self.b_lower, "b_upper": self.b_upper, "f_max": self.f_max, "qdd_max": self.qdd_max}


def kantorovich_ratio(b_lower: float, b_upper: float) -> float:
    """ρ_B = (1 + c)/(2√c), c = b̄/b̲: the largest ‖B s‖/(sᵀBs) over unit s for b̲ I <= B <= b̄ I."""
    c = positive(b_upper, "b_upper") / positive(b_lower, "b_lower")
    return (1.0 + c) / (2.0 * math.sqrt(c))


def sdot_max(bounds: TubeBounds, *, ks_phi: float, sigma_v: float, sigma_f: float) -> float:
    """Ṡ_max of (R1) [rad/s²] for the product k_s Φ [rad/s²] (module docstring)."""
    rho_b = kantorovich_ratio(bounds.b_lower, bounds.b_upper)
    f, q = bounds.f_max, bounds.qdd_max
    return f + q + rho_b * (ks_phi + (1.0 + sigma_v) * q + (1.0 + sigma_f) * f)


def lambda_factor(bounds: TubeBounds, *, sigma_v: float) -> float:
    """c_λ = 1 + (1 + σ_v) ρ_B: K_λ = c_λ λ is the loop gain of the λė part of v (R2)."""
    return 1.0 + (1.0 + sigma_v) * kantorovich_ratio(bounds.b_lower, bounds.b_upper)


def phi_min(
    rate_hz: float,
    bounds: TubeBounds,
    *,
    ks_phi: float,
    sigma_v: float,
    sigma_f: float,
    kappa_layer: float = DEFAULT_KAPPA_LAYER,
) -> float:
    """(R1): the smallest boundary layer Φ [rad/s] a ZOH loop at ``rate_hz`` can hold."""
    T = 1.0 / positive(rate_hz, "rate_hz")
    return T * sdot_max(bounds, ks_phi=ks_phi, sigma_v=sigma_v, sigma_f=sigma_f) / positive(kappa_layer, "kappa_layer")


def lambda_max(
    rate_hz: float, bounds: TubeBounds, *, sigma_v: float, kappa_layer: float = DEFAULT_KAPPA_LAYER
) -> float:
    """(R2): the largest λ [1/s] a ZOH loop at ``rate_hz`` can carry."""
    T = 1.0 / positive(rate_hz, "rate_hz")
    return positive(kappa_layer, "kappa_layer") / (T * lambda_factor(bounds, sigma_v=sigma_v))


def min_rate_hz(
    bound_rad: float,
    bounds: TubeBounds,
    *,
    ks_phi: float,
    sigma_v: float,
    sigma_f: float,
    kappa_layer: float = DEFAULT_KAPPA_LAYER,
) -> float:
    """The lowest rate [Hz] at which (R1) and (R2) admit the guaranteed bound e_g = Φ/λ = ``bound_rad``."""
    sd = sdot_max(bounds, ks_phi=ks_phi, sigma_v=sigma_v, sigma_f=sigma_f)
    c_lam = lambda_factor(bounds, sigma_v=sigma_v)
    return math.sqrt(sd * c_lam / positive(bound_rad, "bound_rad")) / positive(kappa_layer, "kappa_layer")


@dataclass(frozen=True)
class SampledDesign:
    """The outcome of :func:`sampled_design` (all plain numbers; ``warnings`` empty when feasible)."""

    constants: DesignConstants
    rate_hz: float
    phi_min: float
    lambda_max: float
    loop_gain_T: float  # T K_BL of (R1) with the chosen Φ
    lambda_gain_T: float  # T K_λ of (R2) with the chosen λ
    guaranteed_bound_rad: tuple[float, ...]
    min_rate_hz: float
    feasible: bool
    warnings: tuple[str, ...] = field(default_factory=tuple)
    kappa_layer: float = DEFAULT_KAPPA_LAYER
    rules: tuple[str, ...] = RULES

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready)."""
        return {
            "rule": "ZOH boundary layer: T*Sdot_max <= kappa*Phi (R1), T*(1+(1+sigma_v)*rho_B)*lambda <= kappa (R2)",
            "rate_hz": self.rate_hz,
            "constants": self.constants.to_dict(),
            "phi_min": self.phi_min,
            "lambda_max": self.lambda_max,
            "loop_gain_T": self.loop_gain_T,
            "lambda_gain_T": self.lambda_gain_T,
            "guaranteed_bound_deg": [math.degrees(v) for v in self.guaranteed_bound_rad],
            "min_rate_hz": self.min_rate_hz,
            "feasible": self.feasible,
            "feasible_means": "the rules checked hold: necessary conditions for the sampled loop, not a guarantee",
            "warnings": list(self.warnings),
            "kappa_layer": self.kappa_layer,
            "rules_checked": list(self.rules),
        }


def check_sampled(
    constants: DesignConstants,
    *,
    m: int,
    rate_hz: float,
    bounds: TubeBounds,
    kappa_layer: float = DEFAULT_KAPPA_LAYER,
    rules: tuple[str, ...] = RULES,
) -> list[str]:
    """Warnings (empty if none) for running ``constants`` on an m-joint arm at ``rate_hz`` (``rules``: R1, R2)."""
    c = constants
    lam = np.asarray(c.lambda_vector(m))
    kw = {"sigma_v": c.sigma_v, "kappa_layer": kappa_layer}
    p_min = phi_min(rate_hz, bounds, ks_phi=c.k_s * c.Phi, sigma_f=c.sigma_f, **kw)
    l_max = lambda_max(rate_hz, bounds, **kw)
    _check_rules(rules)
    out = []
    if "R1" in rules and c.Phi < p_min:
        out.append(
            f"(R1) at {rate_hz:g} Hz the boundary layer Phi = {c.Phi:.4g} rad/s is below Phi_min = {p_min:.4g}: "
            "one sample can carry S across the layer (expect chatter and a wider error than the guaranteed bound)"
        )
    if "R2" in rules and float(lam.max()) > l_max:
        out.append(
            f"(R2) at {rate_hz:g} Hz lambda = {float(lam.max()):.4g} 1/s exceeds lambda_max = {l_max:.4g}: "
            "the lambda*edot part of v moves S across the layer in one sample"
        )
    return out


def sampled_design(
    constants: DesignConstants,
    *,
    m: int,
    rate_hz: float,
    bounds: TubeBounds,
    kappa_layer: float = DEFAULT_KAPPA_LAYER,
    rules: tuple[str, ...] = RULES,
) -> SampledDesign:
    """Adapt a continuous-time design to a ZOH loop at ``rate_hz`` (module docstring).

    Keeps e_g,i = Φ/λ_i and k_s Φ of ``constants``; raises Φ to Φ_min(T) if
    needed, then λ_i = Φ/e_g,i and k_s = (k_s Φ)/Φ. Never raises for an
    infeasible rate: ``feasible`` is False and ``warnings`` says why and gives
    the lowest feasible rate. ``rules`` are the rules checked (R1 is always
    applied, by raising Φ; without "R2" a λ above λ_max is recorded in
    ``lambda_gain_T`` but not warned about).
    """
    _check_rules(rules)
    c = constants
    rate = positive(rate_hz, "rate_hz")
    lam0 = np.asarray(c.lambda_vector(int(m)))
    e_g = c.Phi / lam0  # (Theorem 2, r = 2)
    ks_phi = c.k_s * c.Phi
    kw = {"sigma_v": c.sigma_v, "kappa_layer": kappa_layer}
    p_min = phi_min(rate, bounds, ks_phi=ks_phi, sigma_f=c.sigma_f, **kw)
    l_max = lambda_max(rate, bounds, **kw)
    phi = max(c.Phi, p_min)
    lam = phi / e_g
    lambdas: float | tuple[float, ...] = float(lam[0]) if np.allclose(lam, lam[0]) else tuple(lam.tolist())
    new = c.replace(Phi=phi, lambdas=lambdas, k_s=ks_phi / phi)
    r_min = min_rate_hz(float(e_g.min()), bounds, ks_phi=ks_phi, sigma_f=c.sigma_f, **kw)
    warnings = check_sampled(new, m=int(m), rate_hz=rate, bounds=bounds, kappa_layer=kappa_layer, rules=rules)
    if warnings:
        warnings.append(
            f"the guaranteed bound {math.degrees(float(e_g.min())):.3g} deg cannot be met at {rate:g} Hz by this rule: "
            f"it needs Phi >= {p_min:.4g} and lambda = Phi/e_g <= {l_max:.4g}; the lowest rate that admits it is "
            f"~{r_min:.0f} Hz (or ask for a wider bound)"
        )
    T = 1.0 / rate
    sd = sdot_max(bounds, ks_phi=ks_phi, sigma_v=c.sigma_v, sigma_f=c.sigma_f)
    c_lam = lambda_factor(bounds, sigma_v=c.sigma_v)
    return SampledDesign(
        constants=new,
        rate_hz=rate,
        phi_min=p_min,
        lambda_max=l_max,
        loop_gain_T=T * sd / phi,
        lambda_gain_T=T * c_lam * float(lam.max()),
        guaranteed_bound_rad=tuple(float(v) for v in e_g),
        min_rate_hz=r_min,
        feasible=not warnings,
        warnings=tuple(warnings),
        kappa_layer=float(kappa_layer),
        rules=tuple(rules),
    )


def tube_bounds(plant: Plant, trajectory: Trajectory, *, n: int = 400, t_span: float | None = None) -> TubeBounds:
    """b̲, b̄, F̄, Q̄ of an arm along y_d(t) at n instants over one period (or ``t_span`` s).

    Uses only ``plant.forward_dynamics``: f = q̈(q, q̇, 0), B e_j = q̈(q, q̇, e_j) - f.
    """
    from pinadapt.design.placement import trajectory_span

    span = trajectory_span(trajectory, t_span)
    ts = np.linspace(0.0, span, int(n), endpoint=False)
    d = sample_many(trajectory, ts)  # (n, m, order + 1)
    m = plant.m
    eye = np.eye(m)
    b_lo, b_hi, f_max = math.inf, 0.0, 0.0
    for k in range(ts.size):
        q, qd = d[k, :, 0], d[k, :, 1]
        f = plant.forward_dynamics(q, qd, np.zeros(m))
        B = np.column_stack([plant.forward_dynamics(q, qd, eye[j]) - f for j in range(m)])
        ev = np.linalg.eigvalsh(0.5 * (B + B.T))
        b_lo, b_hi = min(b_lo, float(ev[0])), max(b_hi, float(ev[-1]))
        f_max = max(f_max, float(np.linalg.norm(f)))
    qdd_max = float(np.linalg.norm(d[:, :, 2], axis=1).max())
    return TubeBounds(b_lower=b_lo, b_upper=b_hi, f_max=f_max, qdd_max=qdd_max)
