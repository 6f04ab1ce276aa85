"""Margins for a real loop: the gain, chosen inside a phase-margin rule and a torque-noise rule.

The sampled law (:mod:`pinadapt.control.digital`, item 2) keeps its loop gain along S
at or below κ/T by the zero-order-hold gain limit μ̂* >= μ̂_T. With the design's
gain bound ḡ (the largest eigenvalue of ½(B_z + B_zᵀ) over the operating tube, an
offline constant from the model, like b̲) in place of a measured gain, and the edge
max(‖S‖, Φ) in place of Φ,

    μ̂_T = T ḡ |ū| / (κ max(‖S‖, Φ)),

the torque in z is, whenever the limit acts, u = -(κ/(T ḡ)) S: a linear feedback
whose loop gain along a direction of plant gain μ ∈ [b̲_z, ḡ] is

    K(μ) = κ μ/(T ḡ)   [rad/s]

(the learned feedforward of :class:`~pinadapt.control.actuated.ActuatedLoop` adds no proportional gain).
The loop in S is then an integrator, K(μ)/s, behind what a real loop adds:

* d samples of latency and the hold's half sample: a phase lag ω T (d + ½);
* the velocity filter (:mod:`pinadapt.control.sensing`): atan(ω / 2π f_v);
* the command filter of time constant τ_c: atan(ω τ_c);
* the learned feedforward acts as integral action: f̂ grows at k_f ‖ζ‖² S outside the
  layer (54a) and reaches the torque through c_ff, an integrator of gain
  k_i(μ) = c_ff k_f ζ̄² μ (ζ̄² the largest ‖ζ(x)‖² over the tube), which costs
  atan(k_i/K²) at the crossover ω = K.

The phase margin along μ is

    PM(μ) = 90° - K T (d + ½) - atan(K/2π f_v) - atan(K τ_c) - atan(k_i(μ)/K(μ)²),   K = K(μ),

and the design asks PM(μ) >= PM* (45° by default) at both ends of the gain range:

1. κ is the largest value with PM(ḡ) >= PM* + φ_L with k_f's share φ_L (10°) kept apart
   (bisection; the crossover is highest along the largest gain);
2. k_f is the largest with PM(μ) >= PM* at both ends, learning included (bisection): along
   the lowest gain the delay costs little and the learning may take what is left, along the
   largest at most the reserve φ_L (k_i/K² falls as 1/μ). Every term of the lag but the
   learning one grows with μ and that one falls, so PM(μ) between the ends is at least the
   smaller end's value minus nothing: both ends bound it;
3. the torque-noise rule: the feedback puts σ_τ,i = G ‖(P²)_i‖ √(σ_q̇,f² + λ² σ_q²) of
   noise on joint i's torque (G = κ/(T ḡ), σ_q̇,f and σ_q from the sensing,
   :meth:`~pinadapt.control.sensing.Sensing.velocity_noise`), √(α_c/(2 - α_c)) of it after
   the command filter; the ratio to the drive's rate step R_i T must be at most ν (½):
   a drive whose rate limit answers noise every sample adds a lag the rule above does not
   know. Where it fails, κ is lowered until it holds (the phase margin then only grows).

4. the error-loop rule. Items 1-2 treat the loop in S as K/s, which holds only where
   K(μ) ≫ λ: S = ė + λe is itself a state of the loop, Ṡ = ë + λė, and with ë = μ u,
   u = -G S (G = κ/(T ḡ)) the error sees the PD loop

       L(s) = μ G (s F_v(s) + λ)/s² · e^(-sT(d+½)) F_c(s),

   (F_v the velocity filter, on ė only; F_c the command filter), whose phase at crossover is
   -180° + arg(jω F_v + λ) - lags: the zero at -λ is the only lead. Where λ is comparable to
   K(b̲_z) the loop is lightly damped (ζ ≈ ½ √(K/λ) without the lags), and a drive's rate
   limit or a payload then makes it oscillate or diverge. The rule asks PM_e(μ) >= PM_e*
   (20° by default) at both ends of [b̲_z, ḡ], for the feedback alone (the learning's lag
   is item 2's reserve). λ_max is the largest λ with which it holds (bisection; PM_e falls
   as λ grows). Since the design bound c_i Φ/λ scales as 1/λ at a fixed Φ, the smallest
   bound the design can hold at this rate and sensing is (bound asked) · λ/λ_max: a design
   asked for less is refused with that bound (:func:`pinadapt.setup`). PM_e* = 20° is not
   the textbook 45°: it is the least margin at which the default arms were measured to meet
   their bounds in every column of the real-loop table; the designs that diverged or missed
   there had 4-13° (docs/real-loop.md).

What is still guaranteed: these are small-signal rules for the linearised loop along
the extreme directions of B_z, with the delay and the filters exact; they are not a
proof for the nonlinear, time-varying loop, so a design that passes them is labelled
by what was checked and verified by simulation (docs/real-loop.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt.control.sensing import Sensing
from pinadapt.errors import DesignConstantError

FloatArray = NDArray[np.float64]

__all__ = ["MARGIN_DEFAULTS", "LoopMargins", "error_loop_margin_deg", "loop_margins", "phase_margin_deg"]

#: Defaults of :func:`loop_margins` (printed with every result).
MARGIN_DEFAULTS: dict[str, float] = {
    "phase_margin_deg": 45.0,
    "learning_lag_deg": 10.0,
    "torque_noise_ratio": 0.5,
    "error_loop_margin_deg": 20.0,
}


def phase_margin_deg(
    K: float, *, sample_time: float, delay: int, velocity_hz: float, command_s: float, k_i: float = 0.0
) -> float:
    """PM of K/s (1 + k_i/(K s)) behind the delay, the hold and the filters, at ω = K (module docstring) [deg]."""
    lag = K * sample_time * (delay + 0.5)
    if velocity_hz > 0:
        lag += math.atan(K / (2.0 * math.pi * velocity_hz))
    lag += math.atan(K * command_s)
    if k_i > 0 and K > 0:
        lag += math.atan(k_i / (K * K))
    return 90.0 - math.degrees(lag)


def error_loop_margin_deg(
    mu: float,
    G: float,
    lambda_: float,
    *,
    sample_time: float,
    delay: int,
    velocity_hz: float,
    command_s: float,
    k_i: float = 0.0,
) -> float:
    """PM [deg] of the error loop L(s) of the module docstring (item 4) along a plant gain ``mu``.

    L(jω) = μ (G + k_i/(jω)) (jω F_v(jω) + λ) e^(-jωT(d+½)) F_c(jω) / (jω)², with F_v the velocity
    filter (on ė only: the angle is not filtered) and F_c the command filter. |L| falls with ω, so
    the crossover is unique; it is found by bisection on log ω and the margin is 180° + arg L there.
    """
    T, lam = float(sample_time), float(lambda_)
    wv = 2.0 * math.pi * velocity_hz if velocity_hz > 0 else math.inf

    def L(w: float) -> complex:
        jw = 1j * w
        fv = 1.0 if math.isinf(wv) else 1.0 / (1.0 + jw / wv)
        return complex(mu * (G + k_i / jw) * (jw * fv + lam) / (jw * jw))

    lo, hi = 1e-6, 1e7
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if abs(L(mid)) > 1.0 else (lo, mid)
        if hi / lo < 1.0 + 1e-12:
            break
    w = math.sqrt(lo * hi)
    jw = 1j * w
    fv = 1.0 if math.isinf(wv) else 1.0 / (1.0 + jw / wv)
    # arg L = arg(G + k_i/(jω)) + arg(jω F_v + λ) - 180° - lags; each part is continuous, no wrapping
    phase: float = math.atan2(-k_i / w, G) + math.atan2((jw * fv + lam).imag, (jw * fv + lam).real)
    phase -= w * T * (delay + 0.5) + math.atan(w * command_s)
    return math.degrees(phase)  # 180° + arg L: the 1/(jω)² takes the 180°


@dataclass(frozen=True)
class LoopMargins:
    """The margin design's constants and what its rules gave (module docstring).

    Attributes:
        kappa: κ of the gain limit. gain_bound: ḡ [1/(kg·m²)] (in z). gain_lower: b̲_z.
        k_f: the learning gain of (54a). feedforward: c_ff.
        crossover_rad_s: K(ḡ), K(b̲_z) [rad/s].
        phase_margin_deg: PM(ḡ), PM(b̲_z) [deg] with k_f. target_deg: PM*.
        torque_noise_over_rate_step: per joint, σ_τ,i after the command filter over R_i T.
        noise_limit: ν. holds: every rule holds. failing: the rules that fail.
        sensing: the sensing the rules used. zeta_sq_max: ζ̄².
        lambda_: λ of the design in use [1/s].
        error_phase_margin_deg: PM_e(ḡ), PM_e(b̲_z) of the error loop (item 4) [deg].
        error_target_deg: PM_e*.
        lambda_max: the largest λ [1/s] with PM_e >= PM_e* at both ends (the bound held scales as λ/λ_max).
    """

    kappa: float
    gain_bound: float
    gain_lower: float
    k_f: float
    feedforward: float
    crossover_rad_s: tuple[float, float]
    phase_margin_deg: tuple[float, float]
    target_deg: float
    torque_noise_over_rate_step: FloatArray
    noise_limit: float
    failing: tuple[str, ...]
    sensing: Sensing
    zeta_sq_max: float
    lambda_: float = 0.0
    error_phase_margin_deg: tuple[float, float] = (math.inf, math.inf)
    error_target_deg: float = MARGIN_DEFAULTS["error_loop_margin_deg"]
    lambda_max: float = math.inf

    @property
    def holds(self) -> bool:
        return not self.failing

    def to_dict(self) -> dict[str, Any]:
        """The summary's ``margins`` record."""
        return {
            "phase_margin_deg": min(self.phase_margin_deg),
            "phase_margin_deg_at_gain_bound_and_lower": list(self.phase_margin_deg),
            "phase_margin_target_deg": self.target_deg,
            "torque_noise_over_rate_step": float(np.max(self.torque_noise_over_rate_step)),
            "torque_noise_over_rate_step_per_joint": self.torque_noise_over_rate_step.tolist(),
            "torque_noise_limit": self.noise_limit,
            "kappa": self.kappa,
            "gain_bound_z": self.gain_bound,
            "gain_lower_z": self.gain_lower,
            "k_f": self.k_f,
            "feedforward": self.feedforward,
            "crossover_rad_s_at_gain_bound_and_lower": list(self.crossover_rad_s),
            "zeta_sq_max": self.zeta_sq_max,
            "error_loop_phase_margin_deg": min(self.error_phase_margin_deg),
            "error_loop_phase_margin_deg_at_gain_bound_and_lower": list(self.error_phase_margin_deg),
            "error_loop_phase_margin_target_deg": self.error_target_deg,
            "lambda": self.lambda_,
            "lambda_max": self.lambda_max,
            "delay_samples": self.sensing.delay_samples,
            "holds": self.holds,
            "failing": list(self.failing),
            "rules": "PM(mu) >= target at mu = gain bound and lower (delay, hold, velocity and command filters, "
            "learning); error loop PM_e(mu) of mu G (s + lambda)/s^2 behind the same lags >= its target at both "
            "ends; torque noise after the command filter <= limit x R_i T",
        }

    def summary_text(self) -> str:
        """A few words for a label: the phase margin and the torque noise, and whether they hold."""
        pm = min(self.phase_margin_deg)
        noise = float(np.max(self.torque_noise_over_rate_step))
        ok = "hold" if self.holds else "FAIL"
        pe = min(self.error_phase_margin_deg)
        return (
            f"margins {ok} (phase margin {pm:.1f}° >= {self.target_deg:g}° at delay {self.sensing.delay_samples}, "
            f"error loop {pe:.1f}° >= {self.error_target_deg:g}°, torque noise {noise:.3g} R·T)"
        )

    def text(self) -> str:
        pm = self.phase_margin_deg
        verdict = "hold" if self.holds else "FAIL: " + ", ".join(self.failing)
        return (
            f"margins for delay {self.sensing.delay_samples}: κ = {self.kappa:.4g} "
            f"(crossover {self.crossover_rad_s[0]:.4g} rad/s along ḡ = {self.gain_bound:.4g}, "
            f"{self.crossover_rad_s[1]:.4g} along b̲_z = {self.gain_lower:.4g}), "
            f"k_f = {self.k_f:.4g}; phase margin {pm[0]:.1f}°, {pm[1]:.1f}° >= {self.target_deg:g}°; error loop "
            f"(λ = {self.lambda_:.4g}, λ_max = {self.lambda_max:.4g}) {self.error_phase_margin_deg[0]:.1f}°, "
            f"{self.error_phase_margin_deg[1]:.1f}° >= {self.error_target_deg:g}°; torque noise "
            f"{np.max(self.torque_noise_over_rate_step):.3g} × R·T <= {self.noise_limit:g}: {verdict}"
        )


def loop_margins(
    *,
    sample_time: float,
    gain_bound: float,
    gain_lower: float,
    lambda_: float,
    scale: ArrayLike,
    rate_limit: ArrayLike,
    sensing: Sensing,
    command_filter_s: float,
    feedforward: float,
    zeta_sq_max: float,
    phase_margin_target: float = MARGIN_DEFAULTS["phase_margin_deg"],
    learning_lag_deg: float = MARGIN_DEFAULTS["learning_lag_deg"],
    noise_limit: float = MARGIN_DEFAULTS["torque_noise_ratio"],
    error_target: float = MARGIN_DEFAULTS["error_loop_margin_deg"],
) -> LoopMargins:
    """κ, k_f and the checks of the module docstring for one loop.

    Args:
        sample_time: T [s]. gain_bound: ḡ (> b̲_z). gain_lower: b̲_z > 0 (both in z).
        lambda_: λ of the error metric (the largest λ_i).
        scale: P, shape (m, m). rate_limit: R_i [N·m/s], shape (m,) (inf: no limit).
        sensing: the loop's sensing. command_filter_s: τ_c [s]. feedforward: c_ff.
        zeta_sq_max: ζ̄², the largest ‖ζ_f(x)‖² of f̂'s layer over the tube.
    """
    T = float(sample_time)
    g_hi, g_lo = float(gain_bound), float(gain_lower)
    if not (g_lo > 0 and g_hi >= g_lo and math.isfinite(g_hi)):
        raise DesignConstantError("gain range", [g_lo, g_hi], "0 < b̲_z <= ḡ < inf")
    d = 0 if sensing.ideal else sensing.delay_samples
    fv = 0.0 if sensing.ideal else sensing.velocity_filter_hz
    c_ff, lam = float(feedforward), float(lambda_)

    def K(kappa: float, mu: float) -> float:
        return kappa * mu / (T * g_hi)

    def pm(kappa: float, mu: float, k_f: float) -> float:
        k_i = c_ff * k_f * zeta_sq_max * mu
        return phase_margin_deg(
            K(kappa, mu), sample_time=T, delay=d, velocity_hz=fv, command_s=command_filter_s, k_i=k_i
        )

    need = phase_margin_target + (learning_lag_deg if c_ff > 0 else 0.0)
    lo, hi = 0.0, 1.9
    if pm(hi, g_hi, 0.0) >= need:
        kappa = hi
    else:
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if pm(mid, g_hi, 0.0) >= need else (lo, mid)
        kappa = lo
    P = np.asarray(scale, dtype=np.float64)
    R = np.broadcast_to(np.asarray(rate_limit, dtype=np.float64), (P.shape[0],))
    P2 = np.linalg.norm(P @ P, axis=1)
    sv, sq = sensing.velocity_noise(T), sensing.angle_noise()
    ac = 1.0 if command_filter_s <= 0 else 1.0 - math.exp(-T / command_filter_s)
    shrink = math.sqrt(ac / (2.0 - ac))

    def noise(kappa: float) -> FloatArray:
        G = kappa / (T * g_hi)
        out: FloatArray = G * P2 * math.sqrt(sv**2 + (lam * sq) ** 2) * shrink / (R * T)
        return out

    failing: list[str] = []
    if kappa > 0 and np.max(noise(kappa)) > noise_limit:
        k_hi = kappa
        k_lo = 0.0
        for _ in range(60):
            mid = 0.5 * (k_lo + k_hi)
            k_lo, k_hi = (mid, k_hi) if np.max(noise(mid)) <= noise_limit else (k_lo, mid)
        kappa = k_lo
    if kappa <= 1e-6:
        failing.append("phase margin" if pm(1e-6, g_hi, 0.0) < need else "torque noise")
        kappa = max(kappa, 1e-6)
    if c_ff > 0 and zeta_sq_max > 0:  # the largest k_f with PM(μ) >= PM* at both ends (bisection on log k_f)
        lo_f, hi_f = 0.0, 1e9
        if min(pm(kappa, g_hi, hi_f), pm(kappa, g_lo, hi_f)) >= phase_margin_target:
            k_f = hi_f
        else:
            for _ in range(200):
                mid = 0.5 * (lo_f + hi_f) if hi_f - lo_f < 1.0 else math.sqrt(max(lo_f, 1e-9) * hi_f)
                ok = min(pm(kappa, g_hi, mid), pm(kappa, g_lo, mid)) >= phase_margin_target
                lo_f, hi_f = (mid, hi_f) if ok else (lo_f, mid)
                if hi_f - lo_f < 1e-6 * max(hi_f, 1.0):
                    break
            k_f = lo_f
    else:
        k_f = 0.0
    pms = (pm(kappa, g_hi, k_f), pm(kappa, g_lo, k_f))
    if min(pms) < phase_margin_target - 1e-9 and "phase margin" not in failing:
        failing.append("phase margin")
    ratio = noise(kappa)
    if np.max(ratio) > noise_limit * (1 + 1e-9) and "torque noise" not in failing:
        failing.append("torque noise")
    G = kappa / (T * g_hi)

    def pm_e(lam_: float) -> tuple[float, float]:
        kw: dict[str, Any] = {"sample_time": T, "delay": d, "velocity_hz": fv, "command_s": command_filter_s}
        return (error_loop_margin_deg(g_hi, G, lam_, **kw), error_loop_margin_deg(g_lo, G, lam_, **kw))

    pms_e = pm_e(lam)
    lo_l, hi_l = 0.0, 1e4  # PM_e falls as λ grows (the zero at -λ gives less lead, the crossover rises)
    if min(pm_e(hi_l)) >= error_target:
        lam_max = math.inf
    else:
        for _ in range(100):
            mid = 0.5 * (lo_l + hi_l)
            lo_l, hi_l = (mid, hi_l) if min(pm_e(mid)) >= error_target else (lo_l, mid)
        lam_max = lo_l
    if min(pms_e) < error_target - 1e-9:
        failing.append("error-loop phase margin")
    return LoopMargins(
        kappa=float(kappa),
        gain_bound=g_hi,
        gain_lower=g_lo,
        k_f=float(k_f),
        feedforward=c_ff,
        crossover_rad_s=(K(kappa, g_hi), K(kappa, g_lo)),
        phase_margin_deg=pms,
        target_deg=float(phase_margin_target),
        torque_noise_over_rate_step=ratio,
        noise_limit=float(noise_limit),
        failing=tuple(failing),
        sensing=sensing,
        zeta_sq_max=float(zeta_sq_max),
        lambda_=lam,
        error_phase_margin_deg=pms_e,
        error_target_deg=float(error_target),
        lambda_max=float(lam_max),
    )
