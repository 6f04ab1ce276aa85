"""One call from an arm to a controller ready to run: :func:`setup`.

``pinadapt.setup(robot, bound_deg=1.0, rate_hz=1000)`` is the chain every
command of pinadapt runs (``run``, ``rates``, ``sweep``, ``design --robot``),
so the same question gets the same constants everywhere:

1. the robot (a name, a URDF path or a :class:`~pinadapt.plant.robot.RobotModel`;
   gripper/finger joints locked by default) and its default set-up
   (:func:`~pinadapt.trajectories.robot_defaults.default_setup`: trajectory y_d,
   start at rest, duration, steady-state window);
2. the continuous-time design (:func:`~pinadapt.design.auto.choose_design`): the
   paper's Section 4 constants on the paper's two-link arm, the chain
   bounds → ψ fit → Design Parameter Procedure (Section 3, steps (1)-(5),
   (74a)-(78d)) on any other arm;
3. at a loop rate, the sampled-data rule of :mod:`pinadapt.design.sampled`
   (R1): Φ raised to Φ_min = T Ṡ_max / κ_Φ, λ_i = Φ/e_g,i and k_s = (k_s Φ)/Φ, so
   e_g = λ^(1-r) Φ and k_s Φ of step 2 are kept. Two choices of pinadapt's, from
   measurement (:data:`SETUP_DEFAULTS`; ``pinadapt design --robot R --rate 1000
   --verify 5`` re-measures them):

   * κ_Φ = 1/2 (at most half a layer per sample, where the rule alone allows one):
     at 1 kHz with κ_Φ = 1 UR5 reached 1.20-1.39° and Panda 1.04-1.07°; with 1/2
     (and the margin below) 0.63° and 0.59°, the paper's arm 0.74°; with 1/3 the
     paper's arm missed (2.0°).
   * the automatic design targets e_g = 0.8 × bound in a sampled loop (the ZOH
     loop adds to the continuous-time error: UR5 at 1 kHz 1.03-1.07° without this
     margin). The paper's constants are taken as they are.
   * (R2) (λ <= λ_max) is not applied: loops that violate it meet the bound (Panda
     at 1 kHz with T·K_λ = 2.7: 0.59°), so it is not a necessary condition.

   The rule is necessary-style reasoning, not a proof: a sampled design is
   labelled ``rate-rule-only`` at best, and ``verify_setup`` in
   :mod:`pinadapt.studies.ensemble` simulates it;
4. the honest label of the bound (:func:`bound_status`): the theorem's
   conditions evaluated on the constants in use with ψ_f, ψ_μ from the
   least-squares fit over the trajectory tube and b̲ from the workspace
   estimate (never assumed values);
5. the controller (:class:`~pinadapt.control.controller.RobustAdaptiveController`)
   on the default networks and, at a rate, its
   :class:`~pinadapt.control.digital.DigitalController` with T = 1/rate, ready for
   ``step``.

:meth:`Setup.at_rate` re-runs step 3 only (the rate sweep's rows share steps 1-2).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import BOUND_RANGE_DEG, RATE_RANGE_HZ, as_array, in_range, positive
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks
from pinadapt.control.sensing import Sensing
from pinadapt.design import cache as design_cache
from pinadapt.design.auto import ChosenDesign, choose_design
from pinadapt.design.conditioned import CONDITIONING_DEFAULTS, ConditionedDesign, conditioned_design
from pinadapt.design.margins import LoopMargins, loop_margins
from pinadapt.design.placement import DEFAULTS as PLACEMENT_DEFAULTS
from pinadapt.design.placement import default_networks
from pinadapt.design.procedure import DesignReport, Inequality, check_design
from pinadapt.design.sampled import SampledDesign, TubeBounds, check_sampled, sampled_design, tube_bounds
from pinadapt.errors import BoundNotHeldError, DesignConstantError
from pinadapt.plant.robot import RobotModel
from pinadapt.trajectories.base import Sinusoid, Trajectory
from pinadapt.trajectories.blend import DEFAULT_BLEND_S
from pinadapt.trajectories.limits import JointLimits, check_trajectory
from pinadapt.trajectories.robot_defaults import RobotSetup, default_setup

FloatArray = NDArray[np.float64]

#: Relative tolerance of condition (7), b̲ in use <= the workspace estimate (3 significant digits).
B_LOWER_RTOL = 1e-3

#: The labels of a bound (:func:`bound_status`).
if TYPE_CHECKING:
    from pinadapt.deploy.controller import ArmController

#: The command low-pass of the actuated loop [s] (the same default as ``pinadapt run``).
COMMAND_FILTER_S = 0.005

BOUND_STATUSES = ("guaranteed", "conditions-fail", "rate-rule-only")

#: Defaults of :func:`setup` (printed with every result).
SETUP_DEFAULTS: dict[str, Any] = {
    "bound_deg": 1.0,
    "rate_hz": 1000.0,
    "mu_kind": PLACEMENT_DEFAULTS["mu_kind"],
    "kappa_layer": 0.5,
    "rate_rules": ("R1",),
    "sampled_bound_fraction": 0.8,
}


@dataclass(frozen=True)
class FittedBounds:
    """The plant's bounds the conditions are checked with (never assumed values).

    Attributes:
        b_lower: b̲, the refined workspace estimate of min eig ½(B + Bᵀ) (7) [1/(kg·m²)].
        psi_f: ψ_f of (25a), the fit's largest held-out |f_i - f̂_i| over the tube [rad/s²].
        psi_mu: ψ_μ of (25b), the fit's largest held-out |μ - μ̂| over the tube.
        sources: how each was obtained.
        theta_f_sq, theta_0_sq: Σ θ_f², Σ θ_0² of the fit's weights (the Θ of Assumption 5), for
            V(0) of (57) when the weights start at zero; None where they were not recorded.
        tube: the networks' tube half-widths ρ_k, x order [rad, rad/s] (the region Ω); None: unknown.
    """

    b_lower: float
    psi_f: float
    psi_mu: float
    sources: dict[str, str] = field(default_factory=dict)
    theta_f_sq: float | None = None
    theta_0_sq: float | None = None
    tube: tuple[float, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "b_lower": self.b_lower,
            "psi_f": self.psi_f,
            "psi_mu": self.psi_mu,
            "sources": dict(self.sources),
            "theta_f_sq_sum": self.theta_f_sq,
            "theta_0_sq_sum": self.theta_0_sq,
            "tube_radius_x_order": None if self.tube is None else list(self.tube),
        }


@dataclass(frozen=True)
class SetupReport:
    """The design report of a :class:`Setup`: the label of the bound and why.

    Attributes:
        bound_status: ``"guaranteed"`` (every condition of the theorem, (7), step (1), (77),
            (74a), step (2), (78a)-(78d), holds for the constants in use with the fitted
            b̲, ψ_f, ψ_μ, in continuous time), ``"conditions-fail"`` (one or more fail:
            ``failing`` names them; at a rate also a failed (R1)/(R2)) or
            ``"rate-rule-only"`` (they hold, but the loop is sampled: the rate rule
            (R1) is not sufficient, so the bound is not guaranteed).
        bound_text: the label as printed, e.g. "design bound (conditions (78b), (78c) fail)".
        failing: labels of the failed conditions.
        checked: every condition evaluated on the constants in use with the fitted bounds.
        fitted: the fitted bounds used by ``checked``.
        sampled: the rate rule's record (None in continuous time).
        rate_warnings: what the rate rule says about the constants in use (empty if it holds).
        design: the design chain's own record (bounds, fit, procedure; None for the paper's set).
    """

    bound_status: str
    bound_text: str
    failing: tuple[str, ...]
    checked: DesignReport
    fitted: FittedBounds
    sampled: SampledDesign | None = None
    rate_warnings: tuple[str, ...] = ()
    design: dict[str, Any] | None = None

    @property
    def guaranteed_bound_deg(self) -> FloatArray:
        """λ_i^(1-r_i) Φ per joint [deg] (Theorem 2), whatever the label."""
        return self.checked.guaranteed_bound_deg

    def to_dict(self) -> dict[str, Any]:
        return {
            "bound_status": self.bound_status,
            "bound_text": self.bound_text,
            "failing_conditions": list(self.failing),
            "fitted_bounds": self.fitted.to_dict(),
            "conditions_with_fitted_bounds": {
                "inequalities": [i.to_dict() for i in self.checked.inequalities],
                "deltas": self.checked.deltas.to_dict(),
                "all_hold": self.checked.all_hold,
            },
            "rate_rule": None if self.sampled is None else self.sampled.to_dict(),
            "rate_warnings": list(self.rate_warnings),
        }

    def lines(self) -> list[str]:
        """The report as printable lines (every condition with both sides)."""
        f = self.fitted
        bound = ", ".join(f"{v:.3f}" for v in self.guaranteed_bound_deg)
        out = [
            f"bound λ^(1-r)Φ = [{bound}] deg: {self.bound_text}",
            f"conditions checked with b̲ = {f.b_lower:.4g} ({f.sources.get('b_lower', '')}), "
            f"ψ_f = {f.psi_f:.4g}, ψ_μ = {f.psi_mu:.4g} ({f.sources.get('psi_f', '')})",
        ]
        for i in self.checked.inequalities:
            out.append(
                f"  {i.label:<12} {i.text:<40} {i.lhs:>10.4g} vs {i.rhs:<10.4g} {'holds' if i.holds else 'FAILS'}"
            )
        if self.sampled is not None:
            out.append(rate_rule_text(self.sampled.to_dict()))
        return out


def rate_rule_text(sd: dict[str, Any]) -> str:
    """The rate rule's record (``SampledDesign.to_dict()``) as one line, worded as what it is.

    The rule gives necessary-style conditions for the sampled loop, never a guarantee.
    """
    rules = sd.get("rules_checked", ["R1", "R2"])
    kappa = sd.get("kappa_layer", 1.0)
    r2 = (
        f"λ <= λ_max = {sd['lambda_max']:.4g} (R2)"
        if "R2" in rules
        else f"T·K_λ = {sd['lambda_gain_T']:.3g} (R2 not applied: measured loops meet beyond it)"
    )
    verdict = (
        "these necessary conditions hold (not a guarantee: `pinadapt design --verify N` simulates)"
        if sd["feasible"]
        else "NOT met: " + "; ".join(sd["warnings"])
    )
    return (
        f"rate rule at {sd['rate_hz']:g} Hz (pinadapt.design.sampled, κ_Φ = {kappa:g}): Φ >= Φ_min = "
        f"{sd['phi_min']:.4g} (R1), {r2}, Φ/λ and k_sΦ kept; {verdict}"
    )


def fitted_bounds(
    chosen: ChosenDesign, *, robot: RobotModel, trajectory: Trajectory, networks: Networks, lambdas: Any
) -> FittedBounds:
    """b̲, ψ_f, ψ_μ from the estimates: the auto chain's own, else a fit (the paper's set assumes them).

    The fit is :func:`~pinadapt.design.approximation.estimate_psi` of ``networks`` over
    their tube (scale 1) and :func:`~pinadapt.plant.bounds.robot_b_bounds` on the workspace,
    with their defaults (the same the auto chain uses).
    """
    record = chosen.record or {}
    tube = None if networks.tube_radius is None else tuple(float(v) for v in np.ravel(networks.tube_radius))
    if "approximation" in record and "bounds" in record:
        a, b = record["approximation"], record["bounds"]
        src = (
            f"least-squares fit of the networks in use: max |residual| on {a['held_out_samples']} held-out samples "
            f"({a['fit_samples']} fitted), tube scale 1"
        )
        return FittedBounds(
            float(b["b_lower_refined"]),
            float(a["psi_f"]),
            float(a["psi_mu"]),
            {"b_lower": f"workspace estimate, {b['samples']} samples, refined", "psi_f": src, "psi_mu": src},
            a.get("theta_f_sq_sum"),
            a.get("theta_0_sq_sum"),
            tube,
        )
    from pinadapt.design.approximation import OperatingRegion, estimate_psi
    from pinadapt.plant.bounds import robot_b_bounds

    bounds = robot_b_bounds(robot=robot).require_definite()
    fit = estimate_psi(
        plant=robot,
        networks=networks,
        region=OperatingRegion.around(trajectory, networks, scale=1.0),
        lambdas=lambdas,
    )
    src = (
        f"least-squares fit of the networks in use: max |residual| on {fit.held_out_samples} held-out samples "
        f"({fit.fit_samples} fitted), tube scale 1"
    )
    b_est = bounds.b_lower_refined
    if b_est is None:
        raise DesignConstantError("b_lower estimate", None, "a finite workspace estimate of b̲")
    return FittedBounds(
        float(b_est),
        float(fit.psi_f),
        float(fit.psi_mu),
        {"b_lower": f"workspace estimate, {bounds.samples} samples, refined", "psi_f": src, "psi_mu": src},
        float(np.sum(fit.theta_f**2)),
        float(np.sum(fit.theta_0**2)),
        tube,
    )


def start_in_set(
    constants: DesignConstants, *, m: int, fitted: FittedBounds, s0: float = 0.0
) -> tuple[bool | None, str, dict[str, Any]]:
    """Theorem 2's premise that the start lies in M (80b), for weights that start at zero.

    V(0) = ½ S_Φ(0)² + Σ θ_f²/(2 k_f) + Σ θ_0²/(2 k_μ) of (57), with θ̃(0) = -Θ the fit's weights
    (the Θ of Assumption 5 that ψ_f, ψ_μ were measured for) and S_Φ(0) = max(‖S(0)‖ - Φ, 0).
    V ≤ V_0 keeps ‖S‖ ≤ Φ + √(2 V_0), and from e(0) = 0 that keeps |e_i| ≤ ‖S‖/λ_i and
    |ė_i| ≤ 2 ‖S‖; so M ⊂ Ω_e (x inside the tube Ω of half-widths ρ where the fits hold) when
    Φ + √(2 V_0) ≤ S̄ = min_i min(λ_i ρ_q,i, ρ_q̇,i/2), i.e. V_0 = ½ (S̄ - Φ)².

    Returns (holds, text, record); holds is None where the weights or the tube were not recorded.
    """
    c = constants
    if fitted.theta_f_sq is None or fitted.theta_0_sq is None or fitted.tube is None:
        return None, "the fit's weights or the tube were not recorded: V(0) not checked", {}
    lam = np.asarray(c.lambda_vector(m), dtype=np.float64)
    rho = np.asarray(fitted.tube, dtype=np.float64)
    s_bar = float(np.min(np.minimum(lam * rho[0::2], rho[1::2] / 2.0)))
    v_max = 0.5 * max(s_bar - c.Phi, 0.0) ** 2
    s_phi = max(float(s0) - c.Phi, 0.0)
    k_f = float(np.min(np.atleast_1d(np.asarray(c.k_f, dtype=np.float64))))  # per-output k_f: the smallest
    v0 = 0.5 * s_phi**2 + fitted.theta_f_sq / (2.0 * k_f) + fitted.theta_0_sq / (2.0 * c.k_mu)
    record = {"V0": v0, "V0_max": v_max, "S_bar": s_bar, "S_Phi_0": s_phi}
    if v0 <= v_max:
        return True, f"(80b) V(0) = {v0:.3g} <= V_0 = {v_max:.3g}: the start lies in M", record
    return (
        False,
        f"(80b) V(0) = {v0:.3g} > V_0 = {v_max:.3g} (the largest with M inside the tube, ‖S‖ <= {s_bar:.3g}): "
        "from zero weights the start is not shown to lie in the theorem's set M, so x may leave the region "
        "where ψ_f, ψ_μ were fitted",
        record,
    )


def bound_status(
    constants: DesignConstants,
    *,
    dof: int,
    bound_deg: float,
    fitted: FittedBounds,
    rate_hz: float | None = None,
    rate_warnings: Sequence[str] = (),
    s0: float = 0.0,
) -> tuple[str, str, tuple[str, ...], DesignReport]:
    """The label of the bound of ``constants``: (status, text, failing labels, the conditions checked).

    Every condition of the procedure ((77), (74a), step (2), (78a)-(78d); :func:`check_design`)
    is evaluated on ``constants`` with b̲, ψ_f, ψ_μ replaced by ``fitted`` (the constants'
    own b̲ must also lie below the estimate: condition (7)). At a rate, a warning of the
    rate rule ((R1) or (R2)) counts as a failed condition; when every condition holds
    there, the status is ``"rate-rule-only"``: the theorem is for continuous time and the
    rule is only necessary for the sampled loop. In continuous time ``"guaranteed"`` also needs
    the start in Theorem 2's set M (:func:`start_in_set`, ``s0`` = ‖S(0)‖); where it is not
    shown the status is ``"region-unchecked"``, naming (80b).
    """
    honest = constants.replace(b_lower=fitted.b_lower, psi_f=fitted.psi_f, psi_mu=fitted.psi_mu)
    report = check_design(constants=honest, dof=dof, bound_deg=bound_deg)
    # b̲ in use must not exceed the estimate; the tolerance is the 3 significant digits both are quoted to
    uses_b = Inequality(
        "(7)", "b̲ (estimate)·(1 + 1e-3)", ">=", "b̲ (in use)", fitted.b_lower * (1.0 + B_LOWER_RTOL), constants.b_lower
    )
    rows = (uses_b, *report.inequalities)
    # the controller runs with the constants' own δ_μ, Δ, σ's, Φ, λ, k_s: the checked set differs only in b̲, ψ
    report = replace(report, inequalities=rows)
    failing = [i.label for i in rows if not i.holds]
    failing += sorted({w[:4] for w in rate_warnings if w.startswith("(R")})
    if failing:
        which = ", ".join(failing)
        verb = "fails" if len(failing) == 1 else "fail"
        return (
            "conditions-fail",
            f"design bound, NOT guaranteed (condition{'s' if len(failing) > 1 else ''} {which} {verb})",
            tuple(failing),
            report,
        )
    if rate_hz is not None:
        text = (
            f"design bound, NOT guaranteed at {rate_hz:g} Hz (the theorem's conditions hold in continuous time; "
            "the sampled loop is checked only by the rate rule (R1), not proven; "
            "`pinadapt design --verify N` simulates)"
        )
        return "rate-rule-only", text, (), report
    inside, why, _ = start_in_set(constants, m=dof, fitted=fitted, s0=s0)
    if not inside:
        return (
            "region-unchecked",
            f"design bound, NOT guaranteed: every condition holds with the fitted b̲, ψ_f, ψ_μ, but {why}",
            (),
            report,
        )
    return "guaranteed", f"guaranteed (every condition holds with the fitted b̲, ψ_f, ψ_μ; {why})", (), report


@dataclass(frozen=True)
class Setup:
    """A controller for one arm, bound and rate, with everything it was built from.

    Attributes:
        robot: the plant model used for the design (``robot.model`` is its Pinocchio model).
        trajectory: y_d(t); ``trajectory.sample(t)`` has shape (m, 3): [q_d, q̇_d, q̈_d] per joint.
        q0: the default start, shape (m,) [rad], at rest (q̇(0) = 0).
        t_final: the default run length [s]. window: the steady-state window (t0, t1) [s].
        bound_deg: the spec |e_i| <= bound_deg in the window [deg].
        rate_hz: the loop rate [Hz], or None for continuous time.
        controller: the (immutable) law, constants and networks.
        digital: a :class:`DigitalController` at T = 1/rate_hz, weights at zero, ready
            for ``step``; None in continuous time. :meth:`new_digital` gives a fresh one.
        constants: the constants in use. sources: constant -> where its value came from.
        report: the design report (:class:`SetupReport`; ``report.bound_status``).
        design_kind: ``"paper"`` or ``"auto"``. base: the continuous-time design (step 2).
        robot_setup: the robot's default set-up (:class:`RobotSetup`).
        tube: b̲, b̄, F̄, Q̄ on the trajectory tube (the rate rule's inputs).
        conditioned: at a loop rate, by default, the congruence-conditioned design
            (:mod:`pinadapt.design.conditioned`): the law in z = D^{1/2} q with its own
            constants and networks, which is what ``pinadapt run --mode sampled`` and
            :func:`~pinadapt.studies.ensemble.run_setup` run behind the actuator limits;
            None in continuous time or with ``conditioning="none"``.
    """

    robot: RobotModel
    trajectory: Trajectory
    q0: FloatArray
    t_final: float
    window: tuple[float, float]
    bound_deg: float
    rate_hz: float | None
    controller: RobustAdaptiveController
    digital: DigitalController | None
    constants: DesignConstants
    sources: dict[str, str]
    report: SetupReport
    design_kind: str
    base: ChosenDesign
    robot_setup: RobotSetup
    tube: TubeBounds
    rate_rule: bool = True
    conditioned: ConditionedDesign | None = None
    sensing: Sensing = field(default_factory=Sensing)
    margins: LoopMargins | None = None
    command_filter_s: float = 0.0
    feedforward: float = 0.0
    setup_info: dict[str, Any] = field(default_factory=dict)

    @property
    def bound_status(self) -> str:
        """``guaranteed`` | ``region-unchecked`` | ``conditions-fail`` | ``rate-rule-only`` of the constants in use.

        With a conditioned design (the law in z behind actuator limits) it is that design's label
        (:func:`conditioned_label`: ``conditions-fail`` naming a failed rule, else ``rate-rule-only``);
        otherwise the label of :class:`SetupReport`.
        """
        if self.conditioned is not None:
            return conditioned_label(self.conditioned, self.margins, self.bound_deg)[0]
        return self.report.bound_status

    @property
    def networks(self) -> Networks:
        return self.controller.networks

    def provenance(self) -> dict[str, dict[str, Any]]:
        """constant -> {"value", "source"}."""
        return {
            name: {"value": v, "source": self.sources.get(name, "given by the caller")}
            for name, v in self.constants.to_dict().items()
        }

    def new_digital(self, **options: Any) -> DigitalController:
        """A fresh :class:`DigitalController` at T = 1/rate_hz (weights zero); ``options`` as its keywords."""
        if self.rate_hz is None:
            raise DesignConstantError("rate_hz", None, "a loop rate [Hz] (this set-up is for continuous time)")
        return DigitalController(self.controller, 1.0 / self.rate_hz, **options)

    def make_controller(
        self,
        *,
        rate_limit: ArrayLike | None = None,
        blend_s: float = DEFAULT_BLEND_S,
        adaptation: str = "frozen",
        actuators: bool = True,
        learning: bool = True,
    ) -> ArmController:
        """The controller ``pinadapt run`` runs, for your own loop: ``tau = ctrl.step(t, q, qdot)``.

        The conditioned law in z = P q (:attr:`conditioned`) with the margin design's κ, ḡ and
        k_f (:attr:`margins`), the learned feedforward, the command filter
        (:attr:`command_filter_s`), the model of the drive (the URDF's effort E_i [N·m] and
        ``rate_limit`` [N·m/s], default 10·E_i per second; ``actuators=False``: none), the
        velocity filter of :attr:`sensing`, and the reference y_d blended from the first measured
        state over ``blend_s`` seconds. Weights start at zero. ``learning=False`` is its fixed-gain
        part, the same controller with the adaptation gains k_f and k_μ at 1e-12 (the baseline of
        the comparisons: what the feedback alone does).

        Raises:
            DesignConstantError: the set-up has no loop rate or no conditioned design.
        """
        from pinadapt.deploy.controller import ArmController
        from pinadapt.plant.actuators import actuator_model

        if self.conditioned is None or self.rate_hz is None or self.margins is None:
            raise DesignConstantError(
                "conditioned", None, "a set-up at a loop rate with conditioning (setup(..., rate_hz=R))"
            )
        m = self.robot.m
        if actuators:
            drive = actuator_model(self.robot.effort_limit, rate=rate_limit)
            effort, rate, enforced = drive.effort, drive.rate, drive.enforced
        else:
            effort, rate, enforced = np.full(m, np.inf), np.full(m, np.inf), False
        cd = self.conditioned
        constants = cd.constants if learning else cd.constants.replace(k_f=1e-12, k_mu=1e-12)
        law = RobustAdaptiveController(constants, cd.networks, OutputLayout.manipulator(m))
        return ArmController(
            law,
            sample_time=1.0 / self.rate_hz,
            trajectory=self.trajectory,
            effort=effort,
            rate=rate,
            enforced=enforced,
            scale=cd.scale,
            command_filter_s=self.command_filter_s,
            blend_s=blend_s,
            adaptation=adaptation,
            feedforward=self.feedforward,
            sensing=self.sensing,
            kappa=self.margins.kappa,
            gain_bound=self.margins.gain_bound,
            joint_names=tuple(self.robot.joint_names),
            info=self.controller_info(),
        )

    def controller_info(self) -> dict[str, Any]:
        """What a saved controller keeps of its design: the robot, the model's hash, the label, the margins."""
        rec = self._conditioned_record()
        return {
            "robot": self.robot.name,
            "model_sha256": model_hash(self.robot),
            "bound_deg": self.bound_deg,
            "rate_hz": self.rate_hz,
            "bound_status": rec.get("bound_status", self.report.bound_status),
            "bound_text": rec.get("bound_text", self.report.bound_text),
            "failing_conditions": list(rec.get("failing_conditions", self.report.failing)),
            "margins": None if self.margins is None else self.margins.to_dict(),
            "design_bound_deg": None if self.conditioned is None else self.conditioned.guaranteed_bound_deg.tolist(),
            "P": None if self.conditioned is None else self.conditioned.scale.tolist(),
            "window_s": list(self.window),
            "t_final_s": self.t_final,
            "q0_rad": self.q0.tolist(),
            "offline_model_constants": (
                "P = D^(1/2) (D the mean mass matrix along y_d), the gain bound and lower bound of P M^-1 P over the "
                "tube, psi_f, psi_mu and b_lower of the fit: computed offline from the model by the design"
            ),
        }

    def at_rate(self, rate_hz: float | None, *, rate_rule: bool = True) -> Setup:
        """The same robot, trajectory and continuous-time design at another loop rate (step 3 only)."""
        return _finish(
            self.robot,
            self.robot_setup,
            self.trajectory,
            self.base,
            self.controller.networks,
            self.bound_deg,
            rate_hz,
            rate_rule,
            self.tube,
            self.report.fitted,
            q0=self.q0,
            t_final=self.t_final,
            window=self.window,
        )

    def describe(self) -> dict[str, Any]:
        """Plain data (JSON-ready): the question, the constants with sources, the label."""
        return {
            "robot": self.robot.name,
            "joint_names": list(self.robot.joint_names),
            "locked_joints": list(self.robot.locked),
            "bound_deg": self.bound_deg,
            "rate_hz": self.rate_hz,
            "design_kind": self.design_kind,
            "rate_rule": self.rate_rule,
            "constants": self.provenance(),
            "q0_rad": self.q0.tolist(),
            "t_final_s": self.t_final,
            "window_s": list(self.window),
            "tube_bounds": self.tube.to_dict(),
            **self.report.to_dict(),
            **self._conditioned_record(),
        }

    def _conditioned_record(self) -> dict[str, Any]:
        """With a conditioned design, the constants in use are its own (the law in z): they lead."""
        if self.conditioned is None:
            return {}
        source = "conditioned design in z = D^(1/2) q (pinadapt.design.conditioned)"
        status, text, failing = conditioned_label(self.conditioned, self.margins, self.bound_deg)
        return {
            "constants": {n: {"value": v, "source": source} for n, v in self.conditioned.constants.to_dict().items()},
            "bound_status": status,
            "bound_text": text,
            "failing_conditions": list(failing),
            "conditioned": self.conditioned.to_dict(),
            "joint_space_constants": self.provenance(),
        }


def conditioned_label(
    cd: ConditionedDesign, margins: LoopMargins | None, bound_deg: float
) -> tuple[str, str, tuple[str, ...]]:
    """The label of a conditioned sampled design, from the rules evaluated for its constants: (status, text, failing).

    ``"conditions-fail"`` names each rule that fails: the rate rule's (R1)/(R2), the margin design's
    phase-margin or torque-noise rule. Otherwise ``"rate-rule-only"``: every rule checked holds, but a
    sampled loop with latency, limits and the learned feedforward is outside Theorem 2 (docs/real-loop.md),
    so the bound is verified by simulation, not guaranteed. The text says whether the per-joint design
    bound c_i Φ/λ is the bound asked on every joint.
    """
    failing: list[str] = []
    if cd.sampled is not None:
        failing += sorted({w[:4] for w in cd.sampled.warnings if w.startswith("(R")})
    if margins is not None:
        failing += [f"margins: {name}" for name in margins.failing]
    g = cd.guaranteed_bound_deg
    over = [i for i, v in enumerate(g) if v > bound_deg * (1 + 1e-9)]
    held = (
        f"the ±{bound_deg:g}° asked on every joint"
        if not over
        else "NOT the ±" + f"{bound_deg:g}° asked on joint(s) " + ", ".join(str(i + 1) for i in over)
    )
    bound = ", ".join(f"{v:.3g}" for v in g)
    head = f"conditioned design in z (bound rule {cd.bound_rule} -> {cd.rule_used}): design bound c_i·Φ/λ = {bound} deg"
    head += f" ({held})"
    if margins is not None:
        head += f"; {margins.summary_text()}"
    if failing:
        return (
            "conditions-fail",
            f"{head}; NOT guaranteed: {', '.join(failing)} fail(s)",
            tuple(failing),
        )
    return (
        "rate-rule-only",
        f"{head}; NOT guaranteed in the sampled loop (the rules checked hold; verified by simulation, "
        "docs/real-loop.md)",
        (),
    )


def load_robot(
    robot: str | Path | RobotModel,
    *,
    lock: Sequence[str] | None = None,
    plant: Any = None,
    gravity_compensated: bool = False,
) -> RobotModel:
    """The offline model from a name, a URDF path or string (an MJCF file with ``plant="mujoco"``) or a model.

    ``lock``: None = the default locks (gripper/finger joints). A model is returned as given (wrapped
    when ``gravity_compensated``: the arm adds g(q) to the command, as Franka's does).
    """
    from pinadapt.plant.engines import PlantChoice
    from pinadapt.plant.engines import load_robot as load_offline_model

    if not isinstance(robot, (str, Path)):
        if not hasattr(robot, "forward_dynamics") or not hasattr(robot, "joint_names"):
            raise DesignConstantError("robot", type(robot).__name__, "a robot name, a URDF path or a RobotModel")
        if gravity_compensated and not getattr(robot, "gravity_compensated", False):
            return load_offline_model(robot, gravity_compensated=True)
        return robot
    return load_offline_model(robot, lock=lock, choice=PlantChoice.of(plant), gravity_compensated=gravity_compensated)


def setup(
    robot: str | Path | RobotModel,
    *,
    bound_deg: float = SETUP_DEFAULTS["bound_deg"],
    rate_hz: float | None = SETUP_DEFAULTS["rate_hz"],
    trajectory: Trajectory | None = None,
    design: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    override_sources: Mapping[str, str] | None = None,
    rate_rule: bool = True,
    lock: Sequence[str] | None = None,
    mu_kind: str = SETUP_DEFAULTS["mu_kind"],
    robot_setup: RobotSetup | None = None,
    q0: ArrayLike | None = None,
    t_final: float | None = None,
    window: tuple[float, float] | None = None,
    acceleration_limit: ArrayLike | None = None,
    plant: Any = None,
    conditioning: str | None = None,
    bound_rule: str | None = None,
    sensing: Sensing | None = None,
    command_filter_s: float | None = None,
    feedforward: float | None = None,
    rate_limit: ArrayLike | None = None,
    gravity_compensated: bool = False,
    home: ArrayLike | None = None,
) -> Setup:
    """Set up the robust adaptive controller for ``robot`` at ``rate_hz`` for |e_i| <= ``bound_deg``.

    Args:
        robot: ``"two_link"`` (shipped), an example-robot-data name (``"ur5"``, ``"panda"``,
            ``"z1"``, ...), a path to a ``.urdf`` file, or a :class:`RobotModel`.
        bound_deg: the steady-state bound |e_i| <= bound in the window [deg], in
            :data:`~pinadapt._validate.BOUND_RANGE_DEG` (the CLI's ``--bound`` range).
        rate_hz: the control loop's rate [Hz], in :data:`~pinadapt._validate.RATE_RANGE_HZ`
            (the CLI's ``--rate`` range) (zero-order hold, T = 1/rate); None designs
            for continuous time (no rate rule, no ``digital``).
        trajectory: y_d(t) (shape of ``sample(t)``: (m, 3)); default the robot's
            (:func:`~pinadapt.trajectories.robot_defaults.default_setup`). A given one needs
            ``t_final`` unless it has a ``period`` (then 2 periods, the second the window).
        design: ``"paper"`` or ``"auto"``; default the robot's (paper on two_link, auto elsewhere).
        overrides: constants fixed by the caller (names of :class:`DesignConstants`);
            ``override_sources`` says how to describe each (default "override").
        rate_rule: apply the rate rule (R1) at ``rate_hz`` (False: the constants as designed).
        lock: joints to lock when loading by name/path; None locks gripper/finger joints.
        mu_kind: ``"structured"`` (Remark 5) or ``"direct"`` μ̂.
        robot_setup: a :class:`RobotSetup` instead of the robot's default (e.g. another home pose).
        q0: the start, shape (m,) [rad], at rest; default the set-up's.
        t_final, window: run length [s] and steady-state window (t0, t1) [s]; default the set-up's.
        acceleration_limit: |q̈_d| limits, shape (m,) or scalar [rad/s²], checked with the joint
            limits before designing (:func:`~pinadapt.trajectories.limits.check_trajectory`).
        plant: the engine that will simulate the arm (``"pinocchio"``, ``"mujoco"`` or a
            :class:`~pinadapt.plant.engines.PlantChoice`); only used to load an MJCF file's
            offline model. The design always uses the offline model.

        conditioning: ``"congruence"`` (default at a loop rate unless a constant is overridden or
            the rate rule is off, whatever ``design`` says): also make the conditioned design
            (``Setup.conditioned``) and its margins, the controller of ``make_controller()``;
            ``"none"``: the paper's law (51) in joint coordinates only, reached only by naming it.
        bound_rule: the conditioned design's rule for its bound in z, one of
            :data:`~pinadapt.design.conditioned.BOUND_RULES`; default ``"auto"`` (the per-joint
            guarantee where the drive's torque rate allows it). ``"sqrt"`` keeps a wider layer,
            which measured more robust to measurement noise and delay (docs/actuators.md).
        sensing: the loop's sensing (:class:`~pinadapt.control.sensing.Sensing`; default one
            sample of delay, an 18-bit encoder with noise, velocity low-passed at 100 Hz); the
            margin design (:mod:`pinadapt.design.margins`) chooses the gain for it.
        command_filter_s: τ_c [s] of the command low-pass (default :data:`COMMAND_FILTER_S`).
        feedforward: c_ff of the learned feedforward (default 1: the nominal gain in z; 0: the
            paper's torque along S only).
        rate_limit: the drive's torque-rate limit R_i [N·m/s], shape (m,) or scalar, for the
            margins (default 10 × the URDF's effort per second).
        gravity_compensated: the arm adds g(q) to the command itself (Franka's torque interface):
            the plant, and so the design, has no gravity term; the controller's torque excludes it.
        home: the home pose the default sinusoids run about, shape (m,) [rad] (default the robot's).

    Returns:
        A :class:`Setup` (``controller``, ``digital``, ``trajectory``, ``q0``, ``constants``,
        ``sources``, ``report`` with ``bound_status``).

    Raises:
        RobotModelError: the robot cannot be loaded.
        TrajectoryError: the trajectory leaves the robot's limits over the run (names the joint).
        AssumptionError: ½(B+Bᵀ) is not uniformly definite.
        InfeasibleDesignError: a condition of the procedure cannot be met (names it).
        DesignConstantError: a setting is out of range.
    """
    asked = dict(locals())  # the call, to verify the bound a refusal names (_named_bound)
    bound = in_range(bound_deg, "bound_deg", *BOUND_RANGE_DEG, "deg")  # the CLI's --bound range
    rate = None if rate_hz is None else in_range(rate_hz, "rate_hz", *RATE_RANGE_HZ, "Hz")  # the CLI's --rate range
    plant = load_robot(robot, lock=lock, plant=plant, gravity_compensated=gravity_compensated)
    if home is not None and robot_setup is not None:
        raise DesignConstantError("home", "given", "None with robot_setup (give one or the other)")
    rs = robot_setup or default_setup(plant, home=home)
    if trajectory is not None:
        if trajectory.m != plant.m:
            raise DesignConstantError("trajectory.m", trajectory.m, f"= robot dof {plant.m}")
        period = getattr(trajectory, "period", None)
        if t_final is None and period is None:
            raise DesignConstantError("t_final", None, "a duration [s] for a trajectory without a period")
        tf = float(t_final) if t_final is not None else 2.0 * float(period)  # type: ignore[arg-type]
        w = window or ((tf / 2.0, tf) if t_final is not None else (float(period), tf))  # type: ignore[arg-type]
        start = trajectory.sample(0.0)[:, 0].copy()
        rs = RobotSetup(trajectory, start, tf, w, rs.design, {"trajectory": "given by the caller"})
    traj = rs.trajectory
    limits = JointLimits.from_robot(plant, acceleration=acceleration_limit)  # refuse a bad motion before designing
    check_trajectory(
        traj, limits, t_final=rs.t_final if t_final is None else t_final, inverse_dynamics=plant.inverse_dynamics
    )
    kind = design or rs.design
    fraction = SETUP_DEFAULTS["sampled_bound_fraction"] if rate is not None and rate_rule and kind == "auto" else 1.0
    key = _design_key(plant, traj, kind, bound * fraction, mu_kind, overrides, override_sources)
    started, cpu_started = time.perf_counter(), time.process_time()
    cache_used: list[str] = []
    if key is not None and key not in _DESIGNS:
        hit = design_cache.load(("joint-space design", key))
        if hit is not None:
            _DESIGNS[key] = hit
            cache_used.append("joint-space design")
    if key is not None and key in _DESIGNS:
        # the networks are cached with the design: placing them again is cheap but imports scipy.stats (~1 s)
        chosen, fitted, tube, networks = _DESIGNS[key]
    else:
        chosen = choose_design(
            robot=plant,
            trajectory=traj,
            kind=kind,
            bound_deg=bound * fraction,
            mu_kind=mu_kind,
            overrides=overrides,
            override_sources=override_sources,
        )
        networks = default_networks(traj, mu_kind=mu_kind)
        tube = tube_bounds(plant, traj)
        fitted = fitted_bounds(
            chosen, robot=plant, trajectory=traj, networks=networks, lambdas=chosen.constants.lambda_vector(plant.m)
        )
        if key is not None:
            _DESIGNS[key] = (chosen, fitted, tube, networks)
            design_cache.store(("joint-space design", key), (chosen, fitted, tube, networks))
            while len(_DESIGNS) > _DESIGN_CACHE_SIZE:
                _DESIGNS.popitem(last=False)
    out = _finish(
        plant, rs, traj, chosen, networks, bound, rate, rate_rule, tube, fitted, q0=q0, t_final=t_final, window=window
    )
    if conditioning not in (None, "congruence", "none"):
        raise DesignConstantError("conditioning", conditioning, "'congruence', 'none' or None")
    if conditioning is None:
        plain = rate is not None and rate_rule and not overrides  # the joint-space law only by name
        conditioning = "congruence" if plain else "none"
    if bound_rule is not None and conditioning != "congruence":
        raise DesignConstantError("bound_rule", bound_rule, "None without the conditioned design (conditioning='none')")
    if conditioning == "congruence":
        if rate is None:
            raise DesignConstantError("conditioning", conditioning, "'none' in continuous time (a loop rate is needed)")
        rule = CONDITIONING_DEFAULTS["bound_rule"] if bound_rule is None else bound_rule
        c_ff_asked = MARGIN_FEEDFORWARD if feedforward is None else float(feedforward)
        margin_design = c_ff_asked > 0  # the margins set the gain: (R3)/(R4) are reported, not applied
        ckey = None if key is None else (*key, rate, "conditioned", rule, margin_design)
        cd = _CONDITIONED.get(ckey) if ckey is not None else None
        if cd is None and ckey is not None:
            cd = design_cache.load(("conditioned design", ckey))
            if cd is not None:
                _CONDITIONED[ckey] = cd
                cache_used.append("conditioned design")
        if cd is None:
            cd = conditioned_design(
                robot=plant,
                trajectory=traj,
                bound_deg=bound,
                rate_hz=rate,
                mu_kind=mu_kind,
                bound_rule=rule,
                drive_rules=not margin_design,
            )
            if ckey is not None:
                _CONDITIONED[ckey] = cd
                design_cache.store(("conditioned design", ckey), cd)
                while len(_CONDITIONED) > _DESIGN_CACHE_SIZE:
                    _CONDITIONED.popitem(last=False)
        sens = Sensing() if sensing is None else sensing
        tau_c = COMMAND_FILTER_S if command_filter_s is None else float(command_filter_s)
        if not (math.isfinite(tau_c) and 0.0 <= tau_c <= 1.0):
            raise DesignConstantError("command_filter_s", command_filter_s, "in [0, 1] s")
        c_ff = MARGIN_FEEDFORWARD if feedforward is None else float(feedforward)
        if not (math.isfinite(c_ff) and 0.0 <= c_ff <= 10.0):
            raise DesignConstantError("feedforward", feedforward, "in [0, 10] (1/ĝ; 1 = the nominal gain in z)")
        margins = design_margins(
            cd,
            robot=plant,
            rate_hz=rate,
            sensing=sens,
            command_filter_s=tau_c,
            feedforward=c_ff,
            rate_limit=rate_limit,
            trajectory=traj,
            q0=out.q0,
        )
        if "error-loop phase margin" in margins.failing:
            raise _error_loop_refusal(margins, bound_deg=bound, rate_hz=rate, named=_named_bound(asked, margins, bound))
        if c_ff > 0:  # the learning gain of (54a) is the margin design's
            cd = replace(cd, constants=cd.constants.replace(k_f=margins.k_f))
        out = replace(out, conditioned=cd, sensing=sens, margins=margins, command_filter_s=tau_c, feedforward=c_ff)
    info = {
        "wall_s": time.perf_counter() - started,
        "cpu_s": time.process_time() - cpu_started,
        "cache": "off"
        if not design_cache.enabled()
        else (
            "read: " + ", ".join(cache_used) if cache_used else f"designed here, stored in {design_cache.cache_dir()}"
        ),
    }
    return replace(out, setup_info=info)


#: Half-width [rad] of the neighbourhood of the reference over which the margin rules take the gain range.
MARGIN_NEIGHBOURHOOD_RAD = 0.1

#: c_ff of the learned feedforward by default (1/ĝ with ĝ = 1, the input gain in z at the mean mass matrix).
MARGIN_FEEDFORWARD = 1.0


def smallest_bound_deg(margins: LoopMargins, bound_deg: float) -> float:
    """The smallest bound [deg] the error-loop rule admits: bound · λ/λ_max, 3 % kept, up to 2 digits.

    The design bound c_i Φ/λ scales as 1/λ at a fixed Φ (:mod:`pinadapt.design.margins`, item 4);
    the 3 % covers the small change of Φ with the bound (the rate rule (R1) sets Φ from the tube).
    """
    return _round_up(float(bound_deg) * margins.lambda_ / margins.lambda_max * 1.03)


_NAMING: list[bool] = []  # non-empty while _named_bound verifies a bound (its inner set-ups do not verify)


def _named_bound(asked: dict[str, Any], margins: LoopMargins, bound_deg: float) -> float:
    """The smallest bound the refusal names, verified: the same call with it passes the rule.

    bound · λ/λ_max is the first guess; λ does not scale exactly as 1/bound (the bound rule of
    the conditioned design and the rate rule's Φ move with it), so the call is repeated with the
    bound each refusal names, raised by at least 2 %, until one is designed (at most 8 tries).
    """
    b = smallest_bound_deg(margins, bound_deg)
    if _NAMING:
        return b
    _NAMING.append(True)
    try:
        for _ in range(8):
            try:
                setup(**{**asked, "bound_deg": b})
                return b
            except BoundNotHeldError as exc:
                b = max(exc.smallest_bound_deg, _round_up(1.02 * b))
        return b
    finally:
        _NAMING.clear()


def _round_up(value: float) -> float:
    """``value`` rounded up to two significant digits."""
    scale = 10.0 ** (math.floor(math.log10(value)) - 1)
    return float(math.ceil(value / scale - 1e-9) * scale)


def _error_loop_refusal(margins: LoopMargins, *, bound_deg: float, rate_hz: float, named: float) -> BoundNotHeldError:
    """The refusal of a design whose error loop lacks its margin, naming the smallest bound it can hold."""
    b_min = named
    s = margins.sensing
    return BoundNotHeldError(
        f"error-loop phase margin PM_e >= {margins.error_target_deg:g} deg (pinadapt.design.margins, rule 4) "
        f"for ±{bound_deg:g}°",
        min(margins.error_phase_margin_deg),
        margins.error_target_deg,
        f"λ = {margins.lambda_:.4g} 1/s exceeds λ_max = {margins.lambda_max:.4g} at {rate_hz:g} Hz with "
        f"{s.delay_samples} sample(s) of latency: the smallest bound this arm's design can hold there is "
        f"±{b_min:.3g}° (--bound {b_min:.3g}; or a faster loop, or less latency)",
        smallest_bound_deg=b_min,
    )


def design_margins(
    cd: ConditionedDesign,
    *,
    robot: Any,
    rate_hz: float,
    sensing: Sensing,
    command_filter_s: float,
    feedforward: float,
    rate_limit: ArrayLike | None = None,
    trajectory: Trajectory,
    q0: ArrayLike,
) -> LoopMargins:
    """The margin design (:func:`~pinadapt.design.margins.loop_margins`) for a conditioned design.

    ḡ and b̲_z are the range of the eigenvalues of the input gain in z, P M⁻¹(q) P, along the
    reference (the blended start from ``q0`` and one period of ``trajectory``, 240 instants, and the
    same configurations perturbed by up to :data:`MARGIN_NEIGHBOURHOOD_RAD` per joint, seed 11):
    the gains the loop meets near the reference, which is the premise of the rules. ζ̄² is the largest
    ‖ζ_f(x)‖² of f̂'s layer over 4,000 samples of the networks' tube (seed 7).
    """
    from pinadapt.design.approximation import OperatingRegion
    from pinadapt.design.conditioned import _gain_range, default_rate_limit
    from pinadapt.plant.scaled import ScaledPlant
    from pinadapt.trajectories.base import sample_many
    from pinadapt.trajectories.blend import blended

    xs, _ = OperatingRegion.around(cd.trajectory_z, cd.networks).sample(4000, np.random.default_rng(7))
    zeta_sq = float(np.max(np.sum(cd.networks.f_layer.features_batch(xs) ** 2, axis=1)))
    m = robot.m
    R = (
        default_rate_limit(robot)
        if rate_limit is None
        else np.broadcast_to(np.asarray(rate_limit, dtype=np.float64), (m,))
    )
    # the gain range along the reference: the blended start from q0 and one period of y_d, each
    # configuration perturbed by up to MARGIN_NEIGHBOURHOOD_RAD per joint (the premise of the rules)
    span = float(getattr(trajectory, "period", None) or 1.0)
    ref = blended(trajectory, q0, np.zeros(m), DEFAULT_BLEND_S)
    ts = np.linspace(0.0, DEFAULT_BLEND_S + span, 240)
    qs = sample_many(ref, ts)[:, :, 0]
    rng = np.random.default_rng(11)
    qs = np.vstack([qs, qs + rng.uniform(-1, 1, qs.shape) * MARGIN_NEIGHBOURHOOD_RAD])
    P = cd.scale
    xz = np.zeros((qs.shape[0], 2 * m))
    xz[:, 0::2] = qs @ P.T
    g_lo, g_hi = _gain_range(ScaledPlant(robot, P), xz)
    return loop_margins(
        sample_time=1.0 / rate_hz,
        gain_bound=g_hi,
        gain_lower=g_lo,
        lambda_=float(np.max(cd.constants.lambda_vector(m))),
        scale=cd.scale,
        rate_limit=R,
        sensing=sensing,
        command_filter_s=command_filter_s,
        feedforward=feedforward,
        zeta_sq_max=zeta_sq,
    )


def model_hash(robot: Any) -> str | None:
    """sha256 of the robot's model file (URDF or MJCF), or None when it has no file."""
    import hashlib

    for attr in ("urdf_path", "mjcf_path", "source_path"):
        path = getattr(robot, attr, None)
        if path is not None:
            try:
                return hashlib.sha256(Path(path).read_bytes()).hexdigest()
            except OSError:
                return None
    return None


#: Conditioned designs already made in this process: key -> ConditionedDesign.
_CONDITIONED: OrderedDict[tuple[Any, ...], ConditionedDesign] = OrderedDict()


#: Designs already made in this process (steps 1-2 are deterministic): key -> (chosen, fitted, tube).
_DESIGNS: OrderedDict[tuple[Any, ...], tuple[ChosenDesign, FittedBounds, TubeBounds, Networks]] = OrderedDict()
_DESIGN_CACHE_SIZE = 8


def _design_key(
    plant: RobotModel,
    traj: Trajectory,
    kind: str,
    bound: float,
    mu_kind: str,
    overrides: Mapping[str, Any] | None,
    override_sources: Mapping[str, str] | None,
) -> tuple[Any, ...] | None:
    """A key that identifies the design question, or None when it cannot be told apart (then no cache)."""
    if not isinstance(traj, Sinusoid) or not isinstance(plant, RobotModel):
        return None
    urdf = plant.urdf_path
    try:  # the model's content, not its file's name or time: the disk cache outlives the process
        stamp = None if urdf is None else hashlib.sha256(Path(urdf).read_bytes()).hexdigest()
    except OSError:
        return None
    model = plant.model
    return (
        plant.name,
        plant.source,
        plant.locked,
        stamp,
        tuple(model.gravity.linear.tolist()),
        tuple(model.inertias[i].mass for i in range(1, model.njoints)),
        json.dumps(traj.describe(), sort_keys=True, default=str),
        kind,
        float(bound),
        mu_kind,
        json.dumps(dict(overrides or {}), sort_keys=True, default=str),
        json.dumps(dict(override_sources or {}), sort_keys=True),
    )


def _finish(
    plant: RobotModel,
    rs: RobotSetup,
    traj: Trajectory,
    chosen: ChosenDesign,
    networks: Networks,
    bound: float,
    rate: float | None,
    rate_rule: bool,
    tube: TubeBounds,
    fitted: FittedBounds,
    *,
    q0: ArrayLike | None,
    t_final: float | None,
    window: tuple[float, float] | None,
) -> Setup:
    """Step 3 onwards: the rate rule, the label, the controller (module docstring)."""
    constants, sources = chosen.constants, dict(chosen.sources)
    sd: SampledDesign | None = None
    warnings: tuple[str, ...] = ()
    if rate is not None and rate_rule:
        sd = sampled_design(
            constants,
            m=plant.m,
            rate_hz=rate,
            bounds=tube,
            kappa_layer=SETUP_DEFAULTS["kappa_layer"],
            rules=SETUP_DEFAULTS["rate_rules"],
        )
        for name in ("Phi", "lambdas", "k_s"):
            if getattr(sd.constants, name) != getattr(constants, name):
                sources[name] = (
                    f"sampled_design (R1) at {rate:g} Hz, κ_Φ = {SETUP_DEFAULTS['kappa_layer']:g}, "
                    f"from {sources.get(name, 'given')}"
                )
        constants, warnings = sd.constants, tuple(sd.warnings)
    elif rate is not None:
        warnings = tuple(
            check_sampled(
                constants,
                m=plant.m,
                rate_hz=rate,
                bounds=tube,
                kappa_layer=SETUP_DEFAULTS["kappa_layer"],
                rules=SETUP_DEFAULTS["rate_rules"],
            )
        )
    start = rs.q0 if q0 is None else as_array(q0, (plant.m,), "q0")
    y0 = traj.sample(0.0)
    S0 = -y0[:, 1] + np.asarray(constants.lambda_vector(plant.m)) * (np.asarray(start) - y0[:, 0])  # at rest
    status, text, failing, checked = bound_status(
        constants,
        dof=plant.m,
        bound_deg=bound,
        fitted=fitted,
        rate_hz=rate,
        rate_warnings=warnings,
        s0=float(np.linalg.norm(S0)),
    )
    record = dict(chosen.record or {})
    if sd is not None:
        record["sampled"] = sd.to_dict()
    report = SetupReport(status, text, failing, checked, fitted, sd, warnings, record or None)
    controller = RobustAdaptiveController(constants, networks, OutputLayout.manipulator(plant.m))
    digital = None if rate is None else DigitalController(controller, 1.0 / rate)
    tf = rs.t_final if t_final is None else positive(t_final, "t_final")
    w = window if window is not None else (rs.window if t_final is None else (tf / 2.0, tf))
    t0, t1 = (float(v) for v in w)
    if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1 <= tf):
        raise DesignConstantError("window", [t0, t1], f"0 <= t0 < t1 <= t_final = {tf}")
    return Setup(
        robot=plant,
        trajectory=traj,
        q0=np.array(start, dtype=np.float64),
        t_final=float(tf),
        window=(t0, t1),
        bound_deg=bound,
        rate_hz=rate,
        controller=controller,
        digital=digital,
        constants=constants,
        sources=sources,
        report=report,
        design_kind=chosen.kind,
        base=chosen,
        robot_setup=rs,
        tube=tube,
        rate_rule=rate_rule,
    )
