"""A well-conditioned input gain: a constant congruence scaling chosen offline, and the design in z.

Why. The law (51) is u = S_1 u_0: its torque is parallel to S with one scalar
gain 1/μ̂, and μ̂ must stay near b̲ (7), the smallest eigenvalue of ½(B + Bᵀ)
over Ω. Along an arm's heavy directions the loop gain is then right and along
its light ones too high by the spread of that eigenvalue over the motion
(B = M⁻¹: 50× on the paper's two-link arm, hundreds on UR5, Panda, Z1).

What. z = P q with P = D^{1/2}, D the mean of M(q_d(t)) over one period of
the desired motion (offline model knowledge of the same kind as b̲), and
τ = P v. The plant in z has B_z = P M⁻¹ P (:class:`~pinadapt.plant.scaled.ScaledPlant`):
symmetric positive definite (Assumption 1 holds with b̲_z its smallest
eigenvalue over the operating region), near I along the motion. The paper's
procedure is then run unchanged on the scaled plant: b̲_z over the tube, ψ_f,
ψ_μ by the same fit of the same kind of networks placed along P y_d, steps
(1)-(5), then the sampled-data rule at the loop's rate. The controller gets P
as a constant (:class:`~pinadapt.control.actuated.ActuatedLoop`).

The bound in joint coordinates. Theorem 2 bounds ‖S_z‖ <= Φ, hence
‖e_z‖ <= Φ/λ in steady state, and e_q = P⁻¹ e_z gives per joint

    |e_q,i| <= c_i Φ/λ,    c_i = √((D⁻¹)_ii).

``bound_rule`` picks the design bound Φ/λ in z from the joint bound b:
``"guaranteed"``: b / max c_i, so c_i Φ/λ <= b for every joint;
``"sqrt"``: b / √(max c_i), which guarantees c_i Φ/λ <= b only on joints with
c_i <= √(max c_i), and is reported per joint as such; ``"nominal"``: b;
``"auto"`` (default): ``"guaranteed"`` when its design passes the drive's
conditions (R3) and (R4) below, else ``"sqrt"``.

The drive's torque-rate condition (R3). A drive cannot change its torque
faster than R_i [N·m/s] (:mod:`pinadapt.plant.actuators`). The k_s term of
(51) is -(k_s/μ̂) S (u = S_1 u_0 with u_0 <= ū/μ̂ (53), and ū carries -k_s‖S‖
(61)), so its torque τ = P v changes at (k_s/μ̂) P Ṡ. In the layer ‖S‖ <= Φ
the fast part of S sits in ė, ‖ė‖ ≲ Φ (the premise of (R2) of
:mod:`pinadapt.design.sampled`), and the λė part of Ṡ = ë + λė then asks
joint i for a torque rate up to

    ‖P_i‖ (k_s/b̲_z) λ Φ <= κ_R R_i,        (R3)

with P_i the i-th row of P, μ̂ >= b̲_z the gain along S, and κ_R = 1/2
(:data:`CONDITIONING_DEFAULTS`, the same margin as κ_Φ in
:mod:`pinadapt.design.setup`). A rate limiter in a loop whose gain asks for
more adds phase lag the design does not know of. The per-joint guarantee
needs λ as large as (max_i c_i / b) Φ, which is where light wrists fail (R3).
Measured at 1 kHz with the limits on (``python -m pinadapt.studies.actuator_table
--bound-rule guaranteed``; the table prints the ratio of each rule tried):
with ``"guaranteed"`` the largest ‖P_i‖(k_s/b̲_z)λΦ/R_i is 0.11 on the 3-link
URDF and 0.30 on UR5, which meet ±1° (0.65°, 0.39°), and 1.01 on Z1 and 1.19 on
Panda, whose loops diverge behind the rate limit (without the limits,
:func:`~pinadapt.studies.actuator_table.run_case` with ``enforced=False``, they
meet). The paper's two-link arm breaks (R3) with either rule (its k_s Φ from
(78a) is large) yet S never leaves its layer there; it keeps ``"sqrt"``, as do
Panda and Z1. The price of the tighter bound is robustness to what the theorem
leaves out: with one sample of delay and measurement noise the adaptive law
diverges on UR5 and the 3-link URDF under ``"guaranteed"`` (the table's
delay + noise rows).

The drive's bandwidth condition (R4). A rate limit R_i is a bandwidth limit
that depends on the swing: the drive slews a torque of size A in A/R_i
seconds. The torque the feedback must slew is that of the dynamics the
networks have not learnt, ψ_f/b̲_z along S in z (ψ_f the fit's residual bound,
(46)), ‖P_i‖ψ_f/b̲_z on joint i; the k_s feedback acts on the time scale 1/k_s.
The drive must be faster than the feedback:

    k_s ‖P_i‖ ψ_f / (b̲_z R_i) <= κ_R.        (R4)

(R3) holds λ fixed and misses what the sampled-data rule does at a high rate:
there Φ shrinks and k_s = (k_sΦ)/Φ grows, and (R4) catches it. Measured: at 5 kHz ``"guaranteed"`` on Z1 passes (R3)
with k_s = 320 and misses ±1° behind the drive (``pinadapt run --robot z1
--rate 5000 --bound-rule guaranteed``); (R4) rejects it.
(R3) and (R4) are necessary-style rules like (R1)-(R2), not a proof, and the
loop is checked by simulation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt.control.constants import DesignConstants
from pinadapt.control.networks import Networks
from pinadapt.design.approximation import ApproximationFit, OperatingRegion, estimate_psi
from pinadapt.design.placement import default_networks, trajectory_span
from pinadapt.design.procedure import DesignReport, design_constants
from pinadapt.design.sampled import SampledDesign, sampled_design, tube_bounds
from pinadapt.errors import DesignConstantError, InfeasibleDesignError
from pinadapt.plant.actuators import DEFAULT_RATE_PER_EFFORT
from pinadapt.plant.scaled import ScaledPlant
from pinadapt.trajectories.base import Trajectory, sample_many
from pinadapt.trajectories.blend import MappedTrajectory

FloatArray = NDArray[np.float64]

__all__ = [
    "BOUND_RULES",
    "CONDITIONING_DEFAULTS",
    "ConditionedDesign",
    "conditioned_design",
    "congruence_scale",
    "drive_bandwidth_ratio",
    "drive_rate_ratio",
    "joint_error_gains",
]

#: Rules for the design bound in z (module docstring).
BOUND_RULES = ("auto", "sqrt", "guaranteed", "nominal")

#: The rules ``"auto"`` tries, tightest first; the last is taken when none passes (R3).
AUTO_RULES = ("guaranteed", "sqrt")

#: Defaults of :func:`conditioned_design` (printed with every result).
CONDITIONING_DEFAULTS: dict[str, Any] = {
    "scale_samples": 200,
    "bound_rule": "auto",
    "drive_kappa": 0.5,
    "rate_per_effort": DEFAULT_RATE_PER_EFFORT,
    "b_placement": "tube",
    "b_samples": 1500,
    "seed": 0,
}


def congruence_scale(
    mass_matrix: Callable[[FloatArray], FloatArray],
    trajectory: Trajectory,
    *,
    samples: int = CONDITIONING_DEFAULTS["scale_samples"],
) -> tuple[FloatArray, FloatArray]:
    """(P, D): D the mean of M(q_d(t)) over one period (``samples`` instants), P = D^{1/2} (symmetric)."""
    span = trajectory_span(trajectory)
    ts = np.linspace(0.0, span, int(samples), endpoint=False)
    qs = sample_many(trajectory, ts)[:, :, 0]
    D = np.mean([np.asarray(mass_matrix(q), dtype=np.float64) for q in qs], axis=0)
    D = 0.5 * (D + D.T)
    w, V = np.linalg.eigh(D)
    if w[0] <= 0:
        raise DesignConstantError("mean mass matrix", w.tolist(), "positive definite")
    P = (V * np.sqrt(w)) @ V.T
    return 0.5 * (P + P.T), D


def joint_error_gains(scale: ArrayLike) -> FloatArray:
    """c_i = √((P⁻²)_ii): |e_q,i| <= c_i ‖e_z‖ for e_q = P⁻¹ e_z."""
    Pi = np.linalg.inv(np.asarray(scale, dtype=np.float64))
    out: FloatArray = np.sqrt(np.diag(Pi @ Pi.T))
    return out


def _rate_limits(rate_limit: ArrayLike, m: int) -> FloatArray:
    """R_i, shape (m,) [N·m/s], from one value or one per joint; each > 0 (inf: no limit)."""
    R = np.broadcast_to(np.asarray(rate_limit, dtype=np.float64), (m,))
    if np.any(~(R > 0)):
        raise DesignConstantError("rate_limit", R.tolist(), "> 0 per joint [N·m/s]")
    return R


def drive_rate_ratio(constants: DesignConstants, scale: ArrayLike, b_lower: float, rate_limit: ArrayLike) -> FloatArray:
    """(R3) per joint: ‖P_i‖ (k_s/b̲_z) λ Φ / R_i (module docstring); (R3) holds where it is <= κ_R.

    Args:
        constants: the constants in z (k_s, Φ, λ; the largest λ_i is used).
        scale: P, shape (m, m).
        b_lower: b̲_z over the tube [1/(kg·m²)].
        rate_limit: R_i, shape (m,) [N·m/s]; an infinite R_i gives 0.
    """
    P = np.asarray(scale, dtype=np.float64)
    m = P.shape[0]
    R = _rate_limits(rate_limit, m)
    lam = float(np.max(constants.lambda_vector(m)))
    demand = np.linalg.norm(P, axis=1) * constants.k_s * constants.Phi * lam / float(b_lower)
    out: FloatArray = demand / R
    return out


def drive_bandwidth_ratio(
    constants: DesignConstants, scale: ArrayLike, b_lower: float, psi_f: float, rate_limit: ArrayLike
) -> FloatArray:
    """(R4) per joint: k_s ‖P_i‖ ψ_f / (b̲_z R_i) (module docstring); (R4) holds where it is <= κ_R.

    Args:
        constants: the constants in z (k_s).
        scale: P, shape (m, m).
        b_lower: b̲_z over the tube [1/(kg·m²)].
        psi_f: ψ_f of the fit in z [rad/s²].
        rate_limit: R_i, shape (m,) [N·m/s]; an infinite R_i gives 0.
    """
    P = np.asarray(scale, dtype=np.float64)
    R = _rate_limits(rate_limit, P.shape[0])
    out: FloatArray = constants.k_s * np.linalg.norm(P, axis=1) * float(psi_f) / float(b_lower) / R
    return out


def default_rate_limit(robot: Any) -> FloatArray:
    """R_i = ``rate_per_effort`` × E_i [N·m/s] from the URDF's effort E_i, shape (m,); inf where E_i is missing."""
    e = np.asarray(getattr(robot, "effort_limit", np.full(robot.m, np.inf)), dtype=np.float64)
    out: FloatArray = np.where(np.isfinite(e) & (e > 0), CONDITIONING_DEFAULTS["rate_per_effort"] * e, np.inf)
    return out


@dataclass(frozen=True)
class ConditionedDesign:
    """The design in z = P q: the constants, the networks in z, P, and the bound in joint coordinates."""

    scale: FloatArray
    mean_mass: FloatArray
    constants: DesignConstants
    networks: Networks
    trajectory_z: Trajectory
    report: DesignReport
    sampled: SampledDesign | None
    approximation: ApproximationFit
    b_lower: float
    b_upper: float
    b_lower_unscaled: float
    b_upper_unscaled: float
    bound_rule: str
    bound_deg: float
    design_bound_deg: float
    error_gains: FloatArray
    rule_used: str = ""
    drive_ratio: FloatArray | None = None
    rate_limit: FloatArray | None = None
    drive_kappa: float = CONDITIONING_DEFAULTS["drive_kappa"]
    candidates: tuple[dict[str, Any], ...] = ()

    @property
    def guaranteed_bound_deg(self) -> FloatArray:
        """c_i Φ/λ per joint [deg] (Theorem 2 in z, mapped to the joints)."""
        lam = np.asarray(self.constants.lambda_vector(self.error_gains.size), dtype=np.float64)
        out: FloatArray = np.degrees(self.error_gains * self.constants.Phi / lam.min())
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready)."""
        g = self.guaranteed_bound_deg
        return {
            "scaling": "congruence z = P q, tau = P v, P = D^(1/2), D = mean of M(q_d(t)) over one period",
            "P": self.scale.tolist(),
            "D": self.mean_mass.tolist(),
            "b_lower_z": self.b_lower,
            "b_upper_z": self.b_upper,
            "condition_z": self.b_upper / self.b_lower,
            "b_lower_unscaled": self.b_lower_unscaled,
            "b_upper_unscaled": self.b_upper_unscaled,
            "condition_unscaled": self.b_upper_unscaled / self.b_lower_unscaled,
            "psi_f_z": self.approximation.psi_f,
            "psi_mu_z": self.approximation.psi_mu,
            "bound_rule": self.bound_rule,
            "bound_rule_used": self.rule_used or self.bound_rule,
            "drive_rate_rule": "max of (R3) |P_i| (k_s/b_lower_z) lambda Phi / R_i and (R4) k_s |P_i| psi_f "
            "/ (b_lower_z R_i), per joint, <= kappa_R",
            "drive_rate_ratio": None if self.drive_ratio is None else self.drive_ratio.tolist(),
            "drive_kappa": self.drive_kappa,
            "drive_rate_holds": None
            if self.drive_ratio is None
            else bool(np.all(self.drive_ratio <= self.drive_kappa)),
            "rate_limit_Nm_per_s": None if self.rate_limit is None else self.rate_limit.tolist(),
            "bound_rule_candidates": list(self.candidates),
            "bound_deg": self.bound_deg,
            "design_bound_z_deg": self.design_bound_deg,
            "error_gains_c": self.error_gains.tolist(),
            "guaranteed_bound_deg_per_joint": g.tolist(),
            "guaranteed_joints": [bool(v <= self.bound_deg * (1 + 1e-9)) for v in g],
            "procedure": self.report.to_dict(),
            "sampled": None if self.sampled is None else self.sampled.to_dict(),
            "constants": self.constants.to_dict(),
        }


def _gain_range(plant: Any, xs: FloatArray) -> tuple[float, float]:
    """min and max eigenvalue of ½(B + Bᵀ) over states xs (x order), B from forward dynamics."""
    m = plant.m
    eye, zero = np.eye(m), np.zeros(m)
    lo, hi = math.inf, 0.0
    for x in xs:
        q, qd = x[0::2], x[1::2]
        f = plant.forward_dynamics(q, qd, zero)
        B = np.column_stack([plant.forward_dynamics(q, qd, eye[j]) - f for j in range(m)])
        ev = np.linalg.eigvalsh(0.5 * (B + B.T))
        lo, hi = min(lo, float(ev[0])), max(hi, float(ev[-1]))
    return lo, hi


def conditioned_design(
    *,
    robot: Any,
    trajectory: Trajectory,
    bound_deg: float,
    rate_hz: float | None = 1000.0,
    mu_kind: str = "structured",
    bound_rule: str = CONDITIONING_DEFAULTS["bound_rule"],
    kappa_layer: float = 1.0,
    seed: int = CONDITIONING_DEFAULTS["seed"],
    b_samples: int = CONDITIONING_DEFAULTS["b_samples"],
    rate_limit: ArrayLike | None = None,
    drive_kappa: float = CONDITIONING_DEFAULTS["drive_kappa"],
    drive_rules: bool = True,
) -> ConditionedDesign:
    """The paper's procedure (and the sampled-data rule at ``rate_hz``; None: continuous) in z = P q.

    Args:
        robot: the plant, with ``mass_matrix(q)`` and ``forward_dynamics`` (used offline only).
        trajectory: y_d(t) in joint coordinates.
        bound_deg: the steady-state bound b on every |e_q,i| [deg].
        rate_hz: the loop's rate for the sampled-data rule; None for none.
        mu_kind: ``"structured"`` or ``"direct"`` networks for μ̂.
        bound_rule: one of :data:`BOUND_RULES` (module docstring).
        kappa_layer: κ_Φ of the sampled-data rule.
        seed: sampling seed (ψ fit, b̲ over the tube).
        b_samples: tube samples for b̲_z.
        rate_limit: the drive's torque-rate limit R_i, shape (m,) [N·m/s], for (R3); default
            10 × the URDF's effort E_i per second (the default drive of
            :func:`~pinadapt.plant.actuators.actuator_model`).
        drive_kappa: κ_R of (R3).
        drive_rules: ``"auto"`` passes over a rule whose design fails (R3)/(R4); False: it takes the
            first rule the procedure can meet (the margin design of :mod:`pinadapt.design.margins`
            sets the loop's gain instead of k_s, so (R3)/(R4) are reported, not applied).

    Raises:
        InfeasibleDesignError: a condition of the procedure cannot be met in z.
    """
    if bound_rule not in BOUND_RULES:
        raise DesignConstantError("bound_rule", bound_rule, f"one of {BOUND_RULES}")
    P, D = congruence_scale(robot.mass_matrix, trajectory)
    plant = ScaledPlant(robot, P)
    traj_z = MappedTrajectory(trajectory, P)
    networks = default_networks(traj_z, mu_kind=mu_kind, b_placement=CONDITIONING_DEFAULTS["b_placement"])
    region = OperatingRegion.around(traj_z, networks)
    approx = estimate_psi(plant=plant, networks=networks, region=region, lambdas=20.0, seed=seed)
    xs, _ = region.sample(int(b_samples), np.random.default_rng(seed + 1))
    b_lo, b_hi = _gain_range(plant, xs)
    Pi = np.linalg.inv(P)
    xq = xs.copy()
    xq[:, 0::2] = xs[:, 0::2] @ Pi.T
    xq[:, 1::2] = xs[:, 1::2] @ Pi.T
    u_lo, u_hi = _gain_range(robot, xq)
    if b_lo <= 0:
        raise DesignConstantError("b_lower in z", b_lo, "> 0 (Assumption 1 fails over the tube)")
    c = joint_error_gains(P)
    rates = (
        default_rate_limit(robot)
        if rate_limit is None
        else np.broadcast_to(np.asarray(rate_limit, dtype=np.float64), (robot.m,))
    )
    tube = tube_bounds(plant, traj_z) if rate_hz is not None else None

    def design_for(rule: str) -> tuple[float, DesignReport, DesignConstants, SampledDesign | None, FloatArray]:
        bz = {"guaranteed": bound_deg / c.max(), "sqrt": bound_deg / math.sqrt(c.max()), "nominal": bound_deg}[rule]
        rep = design_constants(
            b_lower=b_lo, psi_f=approx.psi_f, psi_mu=approx.psi_mu, dof=robot.m, bound_deg=bz, mu_sign=1
        )
        cons, sdr = rep.constants, None
        if tube is not None and rate_hz is not None:
            sdr = sampled_design(cons, m=robot.m, rate_hz=rate_hz, bounds=tube, kappa_layer=kappa_layer)
            cons = sdr.constants
        r3 = drive_rate_ratio(cons, P, b_lo, rates)
        r4 = drive_bandwidth_ratio(cons, P, b_lo, approx.psi_f, rates)
        bandwidth[rule] = r4
        return bz, rep, cons, sdr, np.maximum(r3, r4)

    bandwidth: dict[str, FloatArray] = {}
    tried: list[dict[str, Any]] = []
    rules = AUTO_RULES if bound_rule == "auto" else (bound_rule,)
    for rule in rules:
        try:
            bound_z, report, constants, sd, ratio = design_for(rule)
        except InfeasibleDesignError as exc:  # a tighter rule the procedure cannot meet: try the next
            if rule == rules[-1]:
                raise
            tried.append({"rule": rule, "infeasible": str(exc), "drive_rate_holds": False})
            continue
        drive_ok = bool(np.all(ratio <= drive_kappa))
        holds = drive_ok or not drive_rules
        tried.append(
            {
                "rule": rule,
                "design_bound_z_deg": float(bound_z),
                "drive_rate_ratio_max": float(ratio.max()),
                "drive_bandwidth_ratio_max": float(bandwidth[rule].max()),
            }
        )
        tried[-1]["drive_rate_holds"] = drive_ok
        tried[-1]["drive_rules_applied"] = bool(drive_rules)
        if holds:
            break
    return ConditionedDesign(
        scale=P,
        mean_mass=D,
        constants=constants,
        networks=networks,
        trajectory_z=traj_z,
        report=report,
        sampled=sd,
        approximation=approx,
        b_lower=b_lo,
        b_upper=b_hi,
        b_lower_unscaled=u_lo,
        b_upper_unscaled=u_hi,
        bound_rule=bound_rule,
        bound_deg=float(bound_deg),
        design_bound_deg=float(bound_z),
        error_gains=c,
        rule_used=rule,
        drive_ratio=ratio,
        rate_limit=np.array(rates, dtype=np.float64),
        drive_kappa=float(drive_kappa),
        candidates=tuple(tried),
    )
