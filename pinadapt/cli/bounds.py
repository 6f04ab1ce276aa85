"""``pinadapt bounds``: b̲ and sgn(μ) over the workspace (Assumption 1), ψ_f and ψ_μ (Assumption 5).

Exit codes: 0 (½(B+Bᵀ) uniformly definite), 1 (indefinite: Assumption 1
fails, reported), 2 (bad input).
"""

from __future__ import annotations

import argparse
import functools
import math
from typing import Any

from pinadapt._atomic import check_writable_dir, json_text
from pinadapt.cli._common import (
    MAX_BOUNDS_SAMPLES,
    MAX_FIT_SAMPLES,
    MAX_HELD_OUT_SAMPLES,
    MAX_REFINE_STARTS,
    add_lock_option,
    finite_float,
    positive_float,
    whole_number,
)
from pinadapt.design.approximation import MIN_FIT_SAMPLES, PSI_DEFAULTS
from pinadapt.design.placement import DEFAULTS as PLACEMENT_DEFAULTS
from pinadapt.design.procedure import DESIGN_DEFAULTS
from pinadapt.errors import DesignConstantError
from pinadapt.plant.bounds import BOUNDS_DEFAULTS


def _starts(text: str) -> int:
    return whole_number(text, least=0, most=MAX_REFINE_STARTS)


def add_parser(sub: Any) -> None:
    """Register ``bounds`` on the subparsers ``sub``."""
    p = sub.add_parser("bounds", help="estimate b̲, sgn(μ), ψ_f, ψ_μ for a robot (Assumptions 1 and 5)")
    p.add_argument(
        "--robot",
        default="two_link",
        help="two_link (default), an example-robot-data name, PATH.urdf, or PATH.xml (MJCF: MuJoCo's model)",
    )
    p.add_argument(
        "--samples",
        type=functools.partial(whole_number, most=MAX_BOUNDS_SAMPLES),
        default=BOUNDS_DEFAULTS["samples"],
        metavar="N",
        help=f"uniform workspace samples (default {BOUNDS_DEFAULTS['samples']}, at most {MAX_BOUNDS_SAMPLES:,})",
    )
    p.add_argument("--seed", type=int, default=BOUNDS_DEFAULTS["seed"], metavar="S", help="RNG seed (default 0)")
    add_lock_option(p)
    p.add_argument(
        "--range",
        nargs=3,
        action="append",
        metavar=("JOINT", "LO", "HI"),
        help="sample JOINT over [LO, HI] rad instead of its URDF limits (repeatable)",
    )
    p.add_argument(
        "--refine-starts",
        type=_starts,
        default=BOUNDS_DEFAULTS["refine_starts"],
        metavar="K",
        help=f"local searches from the K best samples (default {BOUNDS_DEFAULTS['refine_starts']}; 0: none)",
    )
    grp = p.add_argument_group("ψ_f, ψ_μ over the tube of the robot's default trajectory")
    grp.add_argument("--mu-network", choices=["structured", "direct"], default="structured", help="μ̂ form to fit")
    grp.add_argument(
        "--fit-samples",
        type=functools.partial(whole_number, least=MIN_FIT_SAMPLES, most=MAX_FIT_SAMPLES),
        default=PSI_DEFAULTS["fit_samples"],
        metavar="N",
        help=f"samples the weights are fitted on (default {PSI_DEFAULTS['fit_samples']})",
    )
    grp.add_argument(
        "--held-out-samples",
        type=functools.partial(whole_number, most=MAX_HELD_OUT_SAMPLES),
        default=PSI_DEFAULTS["held_out_samples"],
        metavar="N",
        help=f"independent samples ψ is measured on (default {PSI_DEFAULTS['held_out_samples']})",
    )
    grp.add_argument(
        "--tube-scale",
        type=positive_float,
        default=1.0,
        metavar="S",
        help="half-widths of the operating region, in half-activation distances of the f̂ nodes (default 1)",
    )
    grp.add_argument(
        "--f-nodes",
        type=whole_number,
        default=None,
        metavar="N",
        help=f"f̂ nodes (default {PLACEMENT_DEFAULTS['n_f']})",
    )
    grp.add_argument(
        "--mu-nodes",
        type=whole_number,
        default=None,
        metavar="N",
        help=f"b̂ nodes of μ̂: Sobol nodes over the tube for m > 2 (default {PLACEMENT_DEFAULTS['n_b_tube']}), "
        f"grid points per axis for m <= 2 (default {PLACEMENT_DEFAULTS['n_b_grid']})",
    )
    grp.add_argument(
        "--width-fraction",
        type=positive_float,
        default=None,
        metavar="W",
        help="the tube's half-width as a fraction of each input's span over the trajectory (default 0.25 for "
        "m <= 2, 0.1 for m > 2; smaller: a narrower region)",
    )
    grp.add_argument(
        "--lambda",
        dest="lam",
        type=positive_float,
        default=DESIGN_DEFAULTS["lambda"],
        metavar="L",
        help="λ for S_e = S/‖S‖ (direct μ̂ only)",
    )
    grp.add_argument("--save-weights", metavar="PATH.npz", help="save the fitted weights (a warm start)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(handler=run_command)


def run_command(args: argparse.Namespace) -> int:
    from pinadapt.plant.engines import PlantChoice, is_mjcf, load_robot

    ranges = {
        joint: (_number(lo, f"--range {joint} LO"), _number(hi, f"--range {joint} HI"))
        for joint, lo, hi in args.range or []
    }
    if args.save_weights:  # before the work, not after it
        check_writable_dir(args.save_weights, "--save-weights file")
    # an MJCF arm: MuJoCo's own M(q) and bias (its actuators play no part in the bounds)
    mjcf = PlantChoice(kind="mujoco", mjcf_actuators="replace") if is_mjcf(args.robot) else None
    robot = load_robot(args.robot, lock=args.lock, choice=mjcf)
    result = bounds_and_psi(args, robot, ranges)
    if args.json:
        print(json_text(result))
    else:
        print_report(result)
    return 0 if result["definite"] != "indefinite" else 1


def _number(text: str, name: str) -> float:
    try:
        return finite_float(text)
    except argparse.ArgumentTypeError as exc:
        raise DesignConstantError(name, text, f"a finite number ({exc})") from None


def bounds_and_psi(args: argparse.Namespace, robot: Any, ranges: dict[str, tuple[float, float]]) -> dict[str, Any]:
    """Run the estimates and collect the plain-data result (the ``--json`` document)."""
    from pinadapt.plant import bounds as bounds_mod
    from pinadapt.studies.experiment import default_trajectory

    b = bounds_mod.robot_b_bounds(
        robot=robot, samples=args.samples, seed=args.seed, ranges=ranges, refine_starts=args.refine_starts
    )
    out: dict[str, Any] = {"robot": robot.name, "dof": robot.m, "joint_names": list(robot.joint_names)}
    out.update(b.to_dict())
    out.update({"psi_f": None, "psi_mu": None, "psi_fit": None, "psi_note": None, "weights_file": None})
    out.update({"fit_samples": None, "held_out_samples": None})
    trajectory = default_trajectory(robot)
    if b.definite == "indefinite":
        out["psi_note"] = "not estimated: Assumption 1 fails"
        out["message"] = b.indefinite_message()
    else:
        from pinadapt.design.approximation import OperatingRegion, estimate_psi, save_weights
        from pinadapt.design.placement import default_networks, region_options

        options = region_options(
            robot.m, f_nodes=args.f_nodes, mu_nodes=args.mu_nodes, width_fraction=args.width_fraction
        )
        networks = default_networks(trajectory, mu_kind=args.mu_network, **options)
        fit = estimate_psi(
            plant=robot,
            networks=networks,
            region=OperatingRegion.around(trajectory, networks, scale=args.tube_scale),
            fit_samples=args.fit_samples,
            held_out_samples=args.held_out_samples,
            seed=args.seed,
            lambdas=args.lam,
        )
        out.update({"psi_f": fit.psi_f, "psi_mu": fit.psi_mu, "psi_fit": fit.to_dict()})
        out.update({"fit_samples": fit.fit_samples, "held_out_samples": fit.held_out_samples})
        out["psi_fit"]["tube_scale"] = args.tube_scale
        out["psi_fit"]["region_options"] = options
        out["psi_fit"]["networks"] = {"f_nodes": networks.f_layer.size, "mu_weights": networks.mu.n_weights}
        if args.save_weights:
            out["weights_file"] = str(save_weights(args.save_weights, fit, networks))
    return out


def print_report(r: dict[str, Any]) -> None:
    """The human-readable report of ``bounds``."""
    print(f"pinadapt bounds: robot {r['robot']} ({r['dof']} joints: {', '.join(r['joint_names'])}), B = M⁻¹(q)")
    for name, w in r["workspace"].items():
        print(f"  {name}: [{w['lower']:.4f}, {w['upper']:.4f}] rad ({w['source']})")
    print(
        f"  sampled {r['samples']} configurations (uniform, seed {r['seed']}) at {r['rate_per_s']:,.0f} "
        "configurations/s (batched eigvalsh of ½(B+Bᵀ))"
    )
    print(f"  eigenvalues of ½(B+Bᵀ) over the samples: [{r['eig_min']:.6g}, {r['eig_max']:.6g}]")
    if r["definite"] == "indefinite":
        print(f"  NOT uniformly definite: {r['message']}")
        print("  the controller's class (3) needs Assumption 1; no b̲ and no sgn(μ) exist for this plant")
        return
    rf = r["refine"]
    print(f"  uniformly {r['definite']} definite: sgn(μ) = {r['mu_sign']:+d}")
    print(
        f"  b̲ = {r['b_lower_refined']:.6g} (refined; sampled {r['b_lower_sampled']:.6g}; {rf['optimizer']} from the "
        f"{rf['starts']} best samples, {rf['evaluations']} evaluations) at q = {_vec(r['argmin_q'])} rad"
    )
    print(f"  largest |eigenvalue| b_upper = {r['b_upper']:.6g}")
    if r["psi_f"] is None:
        print(f"  ψ_f, ψ_μ: {r['psi_note']}")
        return
    fit = r["psi_fit"]
    print(
        f"  ψ_f = {r['psi_f']:.6g} rad/s² (per joint {_vec(fit['psi_f_per_output'])}), ψ_μ = {r['psi_mu']:.6g}: "
        f"max |residual| of a least-squares fit of the {'default ' if not fit['region_options'] else ''}networks "
        f"({fit['networks']['f_nodes']} f̂ nodes, "
        f"{fit['mu_kind']} μ̂ with {fit['networks']['mu_weights']} weights)"
    )
    print(
        f"    {fit['fit_samples']} fit and {fit['held_out_samples']} held-out samples of the tube around the desired "
        f"trajectory, half-widths {_vec(fit['region']['radius_x_order'])} (x order: rad, rad/s; tube scale "
        f"{fit['tube_scale']:g})"
    )
    three = 3 * r["psi_mu"]
    verdict = (
        "holds"
        if r["b_lower_refined"] > three
        else "FAILS: the design procedure cannot start (more μ̂ nodes or a narrower region make ψ_μ smaller: "
        "--mu-nodes N, --tube-scale S < 1, --width-fraction W)"
    )
    print(f"  step (1) b̲ > 3ψ_μ: {r['b_lower_refined']:.6g} vs {three:.6g} -> {verdict}")
    if r["weights_file"]:
        print(f"  wrote the fitted weights to {r['weights_file']} (controller layout; the default start stays zero)")


def _vec(values: list[float]) -> str:
    return "[" + ", ".join(f"{v:.4g}" if math.isfinite(v) else str(v) for v in values) + "]"
