"""The design chain: bounds → ψ estimates → design procedure, for one robot and trajectory.

:func:`auto_design` estimates b̲ and sgn(μ) over the workspace
(:mod:`pinadapt.plant.bounds`), ψ_f and ψ_μ for the controller's default networks
over the operating region (:mod:`pinadapt.design.approximation`), and runs the
five-step procedure (:mod:`pinadapt.design.procedure`). A constant given by the caller
replaces the estimate or the choice, and every constant carries its source.
``pinadapt run --design auto`` runs the result.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from pinadapt.control.constants import DesignConstants
from pinadapt.control.networks import Networks
from pinadapt.design.approximation import PSI_DEFAULTS, ApproximationFit, OperatingRegion, estimate_psi
from pinadapt.design.paper import DEFAULT_K_F, DEFAULT_K_MU
from pinadapt.design.placement import DEFAULTS as PLACEMENT_DEFAULTS
from pinadapt.design.placement import default_networks, region_options
from pinadapt.design.procedure import DESIGN_DEFAULTS, DesignReport, design_constants
from pinadapt.errors import DesignConstantError, InfeasibleDesignError
from pinadapt.plant.bounds import BOUNDS_DEFAULTS, BBounds, robot_b_bounds
from pinadapt.plant.robot import RobotModel
from pinadapt.trajectories.base import Trajectory

#: What a refusal of step (1) or (77) advises, naming the options that exist.
REGION_ADVICE = (
    "more μ̂ nodes or a narrower region make ψ_μ smaller: auto_design(mu_nodes=N, tube_scale=S, "
    "width_fraction=W), `pinadapt bounds --robot NAME --mu-nodes N --tube-scale S --width-fraction W` "
    "shows the fit they give"
)

#: Constants the procedure may take as given (the rest are estimated or chosen).
GIVEN = (
    *("b_lower", "psi_f", "psi_mu", "delta_mu", "Delta", "Phi", "lambdas"),
    *("k_s", "sigma_v", "sigma_f", "sigma_mu", "k_f", "k_mu"),
)


@dataclass(frozen=True)
class AutoDesign:
    """The chain's result: estimates, the procedure's report and where each constant came from."""

    bounds: BBounds
    approximation: ApproximationFit
    report: DesignReport
    networks: Networks
    sources: dict[str, str] = field(default_factory=dict)

    @property
    def constants(self) -> DesignConstants:
        """The designed constants."""
        return self.report.constants

    def provenance(self) -> dict[str, dict[str, Any]]:
        """constant -> {"value", "source"}."""
        return {name: {"value": v, "source": self.sources[name]} for name, v in self.constants.to_dict().items()}

    def to_dict(self) -> dict[str, Any]:
        """Plain data for summary.json: every estimate with its settings, the procedure, the sources."""
        b = self.bounds.to_dict()
        return {
            "mode": "auto",
            "constants": self.provenance(),
            "bounds": {k: b[k] for k in ("definite", "b_lower_sampled", "b_lower_refined", "argmin_q", "b_upper")}
            | {k: b[k] for k in ("samples", "seed", "rate_per_s", "refine", "workspace")},
            "approximation": self.approximation.to_dict(),
            "procedure": self.report.to_dict(),
        }


def auto_design(
    *,
    robot: RobotModel,
    trajectory: Trajectory,
    bound_deg: float,
    mu_kind: str = PLACEMENT_DEFAULTS["mu_kind"],
    given: Mapping[str, Any] | None = None,
    given_sources: Mapping[str, str] | None = None,
    margin: float = DESIGN_DEFAULTS["margin"],
    samples: int = BOUNDS_DEFAULTS["samples"],
    seed: int = BOUNDS_DEFAULTS["seed"],
    tube_scale: float = 1.0,
    fit_samples: int = PSI_DEFAULTS["fit_samples"],
    held_out_samples: int = PSI_DEFAULTS["held_out_samples"],
    f_nodes: int | None = None,
    mu_nodes: int | None = None,
    width_fraction: float | None = None,
) -> AutoDesign:
    """Estimate b̲, sgn(μ), ψ_f, ψ_μ for ``robot`` and ``trajectory`` and design constants for ``bound_deg``.

    Args:
        robot: the plant (used offline only).
        trajectory: y_d(t); the default networks and the operating region follow it.
        bound_deg: the steady-state bound |e_i| <= bound [deg].
        mu_kind: ``"structured"`` or ``"direct"`` default networks.
        given: constants fixed by the caller (names in :data:`GIVEN`); they
            replace the estimate or the procedure's choice.
        given_sources: how to describe each given constant (default "given").
        margin: see :func:`~pinadapt.design.procedure.design_constants`.
        samples, seed: workspace sampling for b̲. tube_scale: half-widths of the
            operating region in node half-activation distances (smaller: a narrower
            region, over which ψ is estimated).
        fit_samples, held_out_samples: sample counts of the ψ fit.
        f_nodes, mu_nodes, width_fraction: the default networks' node counts and tube
            width (:func:`~pinadapt.design.placement.region_options`; None: the defaults).

    Raises:
        AssumptionError: ½(B+Bᵀ) is not uniformly definite.
        InfeasibleDesignError: a condition of the procedure cannot be met.
    """
    fixed = dict(given or {})
    unknown = sorted(set(fixed) - set(GIVEN))
    if unknown:
        raise DesignConstantError("given", unknown, f"names among {list(GIVEN)}")
    described = {name: (given_sources or {}).get(name, "given") for name in fixed}
    bounds = robot_b_bounds(robot=robot, samples=samples, seed=seed).require_definite()
    options = region_options(trajectory.m, f_nodes=f_nodes, mu_nodes=mu_nodes, width_fraction=width_fraction)
    networks = default_networks(trajectory, mu_kind=mu_kind, **options)
    lam = fixed.pop("lambdas", None)
    k_f, k_mu = fixed.pop("k_f", DEFAULT_K_F), fixed.pop("k_mu", DEFAULT_K_MU)
    region = OperatingRegion.around(trajectory, networks, scale=tube_scale)
    approx = estimate_psi(
        plant=robot,
        networks=networks,
        region=region,
        fit_samples=fit_samples,
        held_out_samples=held_out_samples,
        seed=seed,
        lambdas=DESIGN_DEFAULTS["lambda"] if lam is None else lam,
    )
    estimates = {"b_lower": bounds.b_lower_refined, "psi_f": approx.psi_f, "psi_mu": approx.psi_mu}
    sources = {
        "b_lower": f"bounds (refined): {bounds.samples} workspace samples, seed {bounds.seed}, "
        f"{bounds.refine['starts']} {bounds.refine['optimizer']} refinements",
        "psi_f": f"least-squares fit of the default networks: max |residual| on {approx.held_out_samples} "
        f"held-out samples ({approx.fit_samples} fitted), tube scale {tube_scale:g}"
        + "".join(f", {k} {v:g}" for k, v in options.items()),
        "mu_sign": f"bounds: ½(B+Bᵀ) uniformly {bounds.definite} definite",
        "k_f": "pinadapt default (not part of the procedure)",
        "k_mu": "pinadapt default (not part of the procedure)",
    }
    sources["psi_mu"] = sources["psi_f"]
    for name in estimates:
        if name not in fixed:
            fixed[name] = estimates[name]
        else:
            sources[name] = f"{described[name]} (estimate {estimates[name]:.6g})"
    try:
        report = design_constants(
            dof=robot.m,
            bound_deg=bound_deg,
            lam=lam,
            k_f=k_f,
            k_mu=k_mu,
            mu_sign=bounds.mu_sign or 1,
            margin=margin,
            **fixed,
        )
    except InfeasibleDesignError as exc:
        if "psi_mu" in described:
            raise
        where = (
            f"ψ_μ = {approx.psi_mu:.4g} is the fit's largest held-out error over the tube (scale {tube_scale:g}, "
            f"{networks.mu.n_weights} μ̂ weights); {REGION_ADVICE}"
        )
        raise InfeasibleDesignError(exc.inequality, exc.lhs, exc.rhs, f"{exc.advice}; {where}") from None
    chosen = dict(report.chosen)
    for name in DesignConstants.__dataclass_fields__:
        if name in described and name not in ("b_lower", "psi_f", "psi_mu"):
            sources[name] = described[name]
        elif name in chosen:
            sources[name] = f"design {chosen[name]}"
    return AutoDesign(bounds, approx, report, networks, sources)


DESIGN_KINDS = ("paper", "auto")


@dataclass(frozen=True)
class ChosenDesign:
    """The constants a run uses, where each came from, and the chain's record (``auto`` only)."""

    kind: str
    constants: DesignConstants
    sources: dict[str, str]
    record: dict[str, Any] | None = None


def choose_design(
    *,
    robot: RobotModel,
    trajectory: Trajectory,
    kind: str,
    bound_deg: float,
    mu_kind: str = PLACEMENT_DEFAULTS["mu_kind"],
    overrides: Mapping[str, Any] | None = None,
    override_sources: Mapping[str, str] | None = None,
    tube_scale: float = 1.0,
    f_nodes: int | None = None,
    mu_nodes: int | None = None,
    width_fraction: float | None = None,
) -> ChosenDesign:
    """The constants for a run: the paper's Section 4 set (``"paper"``) or :func:`auto_design` (``"auto"``).

    Args:
        robot, trajectory, bound_deg, mu_kind: as for :func:`auto_design`.
        kind: ``"paper"`` or ``"auto"`` (:func:`~pinadapt.trajectories.robot_defaults.default_setup` says which
            is a robot's default).
        overrides: constants fixed by the caller (names of :class:`DesignConstants`).
        override_sources: how to describe each override (default "override").
        tube_scale, f_nodes, mu_nodes, width_fraction: the design region (``"auto"`` only, as
            for :func:`auto_design`).
    """
    if kind not in DESIGN_KINDS:
        raise DesignConstantError("design", kind, f"one of {DESIGN_KINDS}")
    fixed = dict(overrides or {})
    described = {name: (override_sources or {}).get(name, "override") for name in fixed}
    if kind == "auto":
        auto = auto_design(
            robot=robot,
            trajectory=trajectory,
            bound_deg=bound_deg,
            mu_kind=mu_kind,
            given=fixed,
            given_sources=described,
            tube_scale=tube_scale,
            f_nodes=f_nodes,
            mu_nodes=mu_nodes,
            width_fraction=width_fraction,
        )
        return ChosenDesign("auto", auto.constants, auto.sources, auto.to_dict())
    from pinadapt.design.paper import PAPER_CASES, paper_constants

    bound = float(bound_deg)
    case = 2 if bound == 0.5 else 1
    base = paper_constants(bound if bound in PAPER_CASES else 1.0)
    unknown = sorted(set(fixed) - set(base.to_dict()))
    if unknown:
        raise DesignConstantError("overrides", unknown, f"names of design constants {sorted(base.to_dict())}")
    whose = "" if robot.name == "two_link" else " (the constants of the paper's two-link arm)"
    sources = {name: f"paper Section 4, case {case}{whose}" for name in base.to_dict()}
    sources.update({name: "pinadapt default (not in the paper)" for name in ("k_f", "k_mu")})
    sources.update(described)
    return ChosenDesign("paper", base.replace(**fixed) if fixed else base, sources)
