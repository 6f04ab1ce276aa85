"""``pinadapt run``: simulate the controller on an arm and check the steady-state bound."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from pinadapt.cli._common import finite_float, positive_float
from pinadapt.studies.experiment import RUN_DEFAULTS
from pinadapt.studies.run_report import joint_lines, network_line, region_line, trajectory_lines

#: CLI option -> DesignConstants field, for ``run``'s overrides.
CONSTANT_OPTIONS = {
    "b_lower": "b_lower",
    "psi_f": "psi_f",
    "psi_mu": "psi_mu",
    "delta_mu": "delta_mu",
    "Delta": "Delta",
    "phi": "Phi",
    "lam": "lambdas",
    "k_s": "k_s",
    "sigma_v": "sigma_v",
    "sigma_f": "sigma_f",
    "sigma_mu": "sigma_mu",
    "k_f": "k_f",
    "k_mu": "k_mu",
}


def add_parser(sub: Any) -> None:
    """Register ``run`` on the subparsers ``sub``."""
    run = sub.add_parser("run", help="simulate the controller on an arm and check the error bound")
    run.add_argument("--robot", default="two_link", help="two_link (default), an example-robot-data name, or PATH.urdf")
    run.add_argument(
        "--bound",
        type=positive_float,
        default=1.0,
        metavar="DEG",
        help="steady-state bound |e_i| <= DEG; 1 and 0.5 are the paper's cases (default 1)",
    )
    run.add_argument(
        "--design",
        choices=["paper", "auto"],
        default=None,
        help="constants: the paper's Section 4 set (default for two_link), or auto: bounds -> design procedure "
        "for --bound (default for every other arm)",
    )
    run.add_argument("--mode", choices=["continuous", "sampled"], default=RUN_DEFAULTS["mode"])
    run.add_argument(
        "--rate",
        type=positive_float,
        default=RUN_DEFAULTS["rate_hz"],
        metavar="HZ",
        help=f"control rate in sampled mode (default {RUN_DEFAULTS['rate_hz']:g})",
    )
    run.add_argument(
        "--t-final",
        type=positive_float,
        default=None,
        metavar="S",
        help="duration (default: the robot's; 2 s for two_link, two periods of the trajectory otherwise)",
    )
    run.add_argument(
        "--window",
        type=finite_float,
        nargs=2,
        metavar=("T0", "T1"),
        help="steady-state window [s] (default: the robot's, the last period; with --t-final the second half)",
    )
    traj = run.add_argument_group("trajectory (arms other than two_link: sinusoids about a home pose)")
    traj.add_argument(
        "--home", type=finite_float, nargs="+", metavar="RAD", help="home pose, one angle per joint [rad]"
    )
    traj.add_argument(
        "--amplitude", type=positive_float, metavar="DEG", help="amplitude of every joint [deg] (default: the rule)"
    )
    traj.add_argument("--frequency", type=positive_float, metavar="HZ", help="frequency [Hz] (default: the rule)")
    traj.add_argument(
        "--q0",
        type=finite_float,
        nargs="+",
        metavar="RAD",
        help="start at rest here, one angle per joint [rad] (default: q_d(0); the paper's q = 0 for two_link)",
    )
    traj.add_argument(
        "--accel-limit",
        type=positive_float,
        nargs="+",
        metavar="RAD_S2",
        help="acceleration limits to check q̈_d against (one, or one per joint) [rad/s²]; URDF has none, so by "
        "default the torque the motion needs is checked against the effort limits",
    )
    run.add_argument(
        "--saturate",
        action="store_true",
        help="clip torques at the URDF effort limits; the summary says how often. A long saturated transient makes "
        "the continuous loop stiff (Panda from its home pose: 251 s wall); --mode sampled runs it in seconds",
    )
    act = run.add_argument_group("actuators and conditioning (sampled mode)")
    act.add_argument(
        "--no-actuator-limits",
        action="store_true",
        help="the paper's unlimited arm: no effort clip, no torque-rate limit (every output says so); by default "
        "sampled runs apply the URDF's effort limits and a rate limit of 10 × effort per second",
    )
    act.add_argument(
        "--rate-limit",
        type=positive_float,
        nargs="+",
        metavar="NM_S",
        help="torque-rate limits [N·m/s], one or one per joint (default 10 × effort)",
    )
    act.add_argument(
        "--conditioning",
        choices=["congruence", "none"],
        default=None,
        help="congruence: the law in z = D^(1/2) q, designed there (default in sampled mode); none: the paper's "
        "law (51) in joint coordinates with the robot's design and the rate rule",
    )
    act.add_argument(
        "--blend",
        type=finite_float,
        default=None,
        metavar="S",
        help="the reference blends from the measured start into q_d over S seconds (default 0.8; 0: unblended)",
    )
    act.add_argument(
        "--command-filter",
        type=finite_float,
        default=None,
        metavar="S",
        help="first-order low-pass on the command [s] (default 0.005 with congruence conditioning, else 0)",
    )
    act.add_argument(
        "--adaptation",
        choices=["frozen", "free"],
        default="frozen",
        help="while an actuator limit acts: freeze the adaptation (default) or let it run on the unclipped command",
    )
    run.add_argument(
        "--perturb-start",
        type=finite_float,
        default=0.0,
        metavar="SIGMA",
        help="perturb the initial q by N(0, SIGMA²) rad per joint (the loop is sensitive to rounding; see --seed)",
    )
    run.add_argument("--seed", type=int, default=0, metavar="S", help="seed of --perturb-start (default 0)")
    run.add_argument(
        "--mu-network",
        choices=["structured", "direct"],
        default="structured",
        help="μ̂ form: Remark 5's structured form (default) or (47b) on X = [x, y_d]",
    )
    run.add_argument("--lock", nargs="+", metavar="JOINT", help="joints to lock (default: the robot's gripper)")
    run.add_argument("--out", default="pinadapt-out", metavar="DIR", help="output directory (default ./pinadapt-out)")
    run.add_argument("--json", action="store_true", help="print summary.json to stdout instead of the report")
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument(
        "--view",
        action="store_true",
        help="after the run, play it in meshcat in real time (server on 127.0.0.1; open the printed URL)",
    )
    run.add_argument(
        "--record",
        type=html_path,
        metavar="FILE.html",
        help="write the run as one standalone HTML page (meshcat animation; plays offline in any browser)",
    )
    run.add_argument(
        "--no-rate-rule",
        action="store_true",
        help="sampled mode: run the constants as given, without adapting Φ, λ, k_s to --rate by (R1)-(R2)",
    )
    grp = run.add_argument_group("design constants (override the paper's values)")
    grp.add_argument("--b-lower", type=positive_float, metavar="B")
    grp.add_argument("--psi-f", type=finite_float, metavar="F")
    grp.add_argument("--psi-mu", type=finite_float, metavar="M")
    grp.add_argument("--delta-mu", type=finite_float, metavar="D")
    grp.add_argument("--Delta", type=finite_float, metavar="D")
    grp.add_argument("--phi", type=finite_float, metavar="PHI")
    grp.add_argument("--lambda", dest="lam", type=finite_float, metavar="L")
    grp.add_argument("--k-s", type=finite_float, metavar="K")
    grp.add_argument("--sigma-v", type=finite_float, metavar="S")
    grp.add_argument("--sigma-f", type=finite_float, metavar="S")
    grp.add_argument("--sigma-mu", type=finite_float, metavar="S")
    grp.add_argument("--k-f", type=finite_float, metavar="K")
    grp.add_argument("--k-mu", type=finite_float, metavar="K")
    run.set_defaults(handler=run_command)


def run_command(args: argparse.Namespace) -> int:
    from pinadapt.plant.robot import RobotModel
    from pinadapt.studies.experiment import run_tracking, write_outputs
    from pinadapt.trajectories.robot_defaults import default_setup

    if args.record or args.view:  # fail before the run, not after it
        from pinadapt.viz.meshcat_server import require_meshcat

        require_meshcat()
    overrides = {field: getattr(args, opt) for opt, field in CONSTANT_OPTIONS.items() if getattr(args, opt) is not None}
    sources = {field: f"option {_flag(opt)}" for opt, field in CONSTANT_OPTIONS.items() if field in overrides}
    bound = float(args.bound)
    robot = RobotModel.load(args.robot, lock=args.lock)
    custom = args.home is not None or args.amplitude is not None or args.frequency is not None
    setup = default_setup(robot, home=args.home, rule=_sinusoid_rule(args)) if custom else default_setup(robot)
    base, design = None, None
    conditioning = args.conditioning
    if conditioning is None:
        plain = not overrides and args.design is None and not args.no_rate_rule
        conditioning = "congruence" if args.mode == "sampled" and plain else "none"
    if conditioning == "congruence" and args.mode != "sampled":
        raise SystemExit("pinadapt run: --conditioning congruence needs --mode sampled")
    drive: Any = None
    if args.no_actuator_limits:
        drive = False
    elif args.rate_limit is not None:
        from pinadapt.plant.actuators import actuator_model

        rl = args.rate_limit if len(args.rate_limit) > 1 else args.rate_limit[0]
        drive = actuator_model(robot.effort_limit, rate=rl)
    if args.mode == "sampled" and not args.no_rate_rule and conditioning == "none":
        base, sources, design = _apply_rate_rule(args, robot, setup, bound, overrides, sources)
        overrides = {}
    window = tuple(args.window) if args.window else None
    run = run_tracking(
        robot=robot,
        bound_deg=bound,
        constants=base,
        design_kind=args.design,
        overrides=overrides,
        sources=sources,
        design=design,
        setup=setup,
        q0=args.q0,
        mu_kind=args.mu_network,
        t_final=args.t_final,
        window=window,
        mode=args.mode,
        rate_hz=args.rate,
        saturate=args.saturate,
        acceleration_limit=args.accel_limit,
        actuators=drive,
        conditioning=conditioning,
        blend_s=args.blend,
        filter_s=args.command_filter,
        adaptation=args.adaptation,
        perturb_start=args.perturb_start,
        start_seed=args.seed,
    )
    write_outputs(run, args.out, figures=not args.no_figures)
    s = run.summary
    if args.json:
        print(json.dumps(s, indent=2, default=str))
    else:
        _print_report(s, args.out, figures=not args.no_figures)
    if args.record or args.view:
        _view_and_record(run, record=args.record, view=args.view, report=sys.stderr if args.json else sys.stdout)
    return 0 if s["met"] else 1


def _sinusoid_rule(args: argparse.Namespace) -> dict[str, float] | None:
    """--amplitude (deg, every joint) and --frequency (Hz) as a SINUSOID_RULE override."""
    rule: dict[str, float] = {}
    if args.amplitude is not None:
        rule.update({"amplitude_max_rad": math.radians(args.amplitude), "limit_fraction": math.inf})
    if args.frequency is not None:
        rule.update(
            {"frequency_max_hz": args.frequency, "velocity_fraction": math.inf, "acceleration_fraction": math.inf}
        )
    return rule or None


def _apply_rate_rule(
    args: argparse.Namespace,
    robot: Any,
    setup: Any,
    bound: float,
    overrides: dict[str, Any],
    sources: dict[str, str],
) -> tuple[Any, dict[str, str], dict[str, Any]]:
    """The robot's design adapted to the loop rate by pinadapt.design.sampled (R1)-(R2); what changed and why."""
    from pinadapt.design.auto import choose_design
    from pinadapt.design.sampled import sampled_design, tube_bounds
    from pinadapt.trajectories.limits import JointLimits, check_trajectory

    t_final = setup.t_final if args.t_final is None else args.t_final  # refuse a bad trajectory before designing
    limits = JointLimits.from_robot(robot, acceleration=args.accel_limit)
    check_trajectory(setup.trajectory, limits, t_final=t_final, inverse_dynamics=robot.inverse_dynamics)
    chosen = choose_design(
        robot=robot,
        trajectory=setup.trajectory,
        kind=args.design or setup.design,
        bound_deg=bound,
        mu_kind=args.mu_network,
        overrides=overrides,
        override_sources=sources,
    )
    given, sources = chosen.constants, dict(chosen.sources)
    sd = sampled_design(given, m=robot.m, rate_hz=args.rate, bounds=tube_bounds(robot, setup.trajectory))
    for name in ("Phi", "lambdas", "k_s"):
        if getattr(sd.constants, name) != getattr(given, name):
            sources[name] = f"sampled_design (R1)-(R2) at {args.rate:g} Hz, from {sources.get(name, 'given')}"
    for text in sd.warnings:
        print(f"pinadapt: warning: {text}", file=sys.stderr)
    return sd.constants, sources, {**(chosen.record or {}), "sampled": sd.to_dict()}


def _flag(opt: str) -> str:
    return "--lambda" if opt == "lam" else "--" + opt.replace("_", "-")


def html_path(text: str) -> Path:
    """argparse type of --record: FILE.html whose directory exists or can be made (as --out's)."""
    path = Path(text).expanduser()
    if path.suffix.lower() not in (".html", ".htm"):
        raise argparse.ArgumentTypeError(f"expected a file name ending in .html, got {text!r}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"expected a file, got the directory {text!r}")
    base = path.absolute().parent
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise argparse.ArgumentTypeError(f"cannot make a directory for {text!r}: {str(base)!r} is a file")
    if not os.access(base, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"directory {str(base)!r} is not writable, needed for {text!r}")
    return path


def _view_and_record(run: Any, *, record: Path | None, view: bool, report: Any) -> None:
    """--record writes the HTML page (reported on ``report``); --view plays the run in meshcat (stderr)."""
    from pinadapt.viz.viewer import record_html, view_live

    r = run.result
    motion = {"t": r.t, "q": r.q, "q_d": r.q_d}
    if record is not None:
        rec = record_html(run.robot, **motion)
        record.parent.mkdir(parents=True, exist_ok=True)
        rec.save(record)
        print(
            f"  recorded {record}: {rec.frames} frames at {rec.fps:g} fps over {rec.duration_s:g} s, "
            f"{rec.size_bytes / 1e6:.2f} MB (standalone HTML, opens offline in any browser)",
            file=report,
        )
    if view:
        view_live(run.robot, **motion, log=lambda line: print(line, file=sys.stderr, flush=True))


def _print_report(s: dict[str, Any], out: str, *, figures: bool = True) -> None:
    p = s["params"]
    c = p["controller"]["constants"]
    sim = p["simulation"]
    print(f"pinadapt run: robot {s['robot']} ({s['dof']} joints: {', '.join(s['joint_names'] or [])})")
    print("  design constants: " + ", ".join(f"{k}={v}" for k, v in c.items()))
    print(f"  guaranteed steady-state bound λ^(1-r)Φ: {_fmt(p['guaranteed_bound_deg'])} deg")
    d = p.get("design") or {}
    if "procedure" in d:
        src = p["constants_source"]
        procedure = d["procedure"]
        n_ok = sum(i["holds"] for i in procedure["inequalities"])
        for name, symbol in (("b_lower", "b̲"), ("psi_f", "ψ_f"), ("psi_mu", "ψ_μ")):
            print(f"  design auto: {symbol} = {src[name]['value']:.6g} from {src[name]['source']}")
        print(
            f"  design auto: δ_1..3 = {', '.join(f'{v:.4g}' for v in procedure['deltas'].values())} (65a-c); "
            f"{n_ok} of {len(procedure['inequalities'])} conditions hold (every constant's source in summary.json)"
        )
    if "sampled" in d:
        sd = d["sampled"]
        print(
            f"  rate rule at {sd['rate_hz']:g} Hz (pinadapt.design.sampled): Φ >= Φ_min = {sd['phi_min']:.4g} (R1), "
            f"λ <= λ_max = {sd['lambda_max']:.4g} (R2), Φ/λ and k_sΦ kept; "
            + ("feasible" if sd["feasible"] else "NOT feasible: " + "; ".join(sd["warnings"]))
        )
    print(network_line(s))
    nets = p["controller"]["networks"]
    f_sig = ", ".join(f"{v:.3g}" for v in nets["f"]["sigma"])
    b_sig = ", ".join(f"{v:.3g}" for v in nets["mu"]["layer"]["sigma"])
    rule = p.get("network_defaults")
    if isinstance(rule, dict):
        print(
            f"  placement (pinadapt.design.placement): f̂ Sobol over the tube (n_f={rule['n_f']}); b̂ "
            + (
                f"grid over the tube's q box ({rule['n_b_grid']}+2 per axis)"
                if rule["b_placement"] == "grid"
                else f"Sobol over the tube's q part (n_b_tube={rule['n_b_tube']}, + constant node)"
            )
            + f"; width_fraction {rule['width_fraction']}; σ f̂ [{f_sig}], σ μ̂ [{b_sig}] (all centres in summary.json)"
        )
    for line in trajectory_lines(s):
        print(line)
    if sim["mode"] == "continuous":
        solver = sim["solver"]
        print(
            f"  simulation: continuous, solve_ivp {solver['method']} rtol={solver['rtol']} atol={solver['atol']} "
            f"max_step={solver['max_step_s']} s, {sim['nfev']} evaluations; seed: none (deterministic)"
        )
    else:
        print(f"  simulation: {sampled_settings(sim)}")
    print(f"  steady-state window: {s['window_s'][0]:g}-{s['window_s'][1]:g} s, bound ±{_fmt(s['bound_deg'])} deg")
    print(f"  max |e| in window: {_fmt(s['max_abs_error_deg'])} deg  ->  spec {'MET' if s['met'] else 'NOT met'}")
    if s["reason"]:
        print(f"  reason: {s['reason']}")
    print(f"  peak |τ|: {_fmt(s['peak_torque_Nm'], 1)} N·m, RMS τ: {_fmt(s['rms_torque_Nm'], 1)} N·m")
    for line in actuator_lines(s):
        print(line)
    for line in joint_lines(s):
        print(line)
    region = region_line(s)
    if region:
        print(region)
    last = s["adaptation_last_active_s"]
    where = (
        "after the last adaptation, so ρ·S_Φ = 0 there and the flips act on nothing"
        if last is not None and last < s["window_s"][0]
        else "adaptation still acts in the window"
    )
    print(
        f"  adaptation (S_Φ > 0) last active at t = {last:.3g} s; ρ final {s['rho_final']:.3g}, "
        f"{s['rho_switches_in_window']} switches of ρ in the window ({where})"
    )
    print(f"  simulated {s['sim_time_s']:.3g} s in {s['wall_time_s']:.3g} s wall")
    print(f"  wrote {out}/summary.json, timeseries.npz" + (" and figures" if figures else ""))


def actuator_lines(s: dict[str, Any]) -> list[str]:
    """The actuator limits and the torque figures per joint (peak |τ|/E, peak |Δτ|/T / R, chatter / E)."""
    lim = s.get("actuator_limits") or {}
    act = (s.get("params") or {}).get("actuated") or {}
    if lim.get("enforced"):
        head = (
            f"  actuator limits ENFORCED: effort {_fmt(lim['effort_Nm'], 1)} N·m, rate {_fmt(lim['rate_Nm_per_s'], 0)} "
            "N·m/s"
        )
    else:
        head = "  actuator limits NOT enforced: " + lim.get("note", "unlimited arm")
    lines = [
        head,
        f"  conditioning {act.get('conditioning')}, blended start {act.get('blend_s')} s, command filter "
        f"{act.get('command_filter_s')} s, adaptation {act.get('adaptation_while_limited')} while limited"
        + (
            f", start perturbed σ={act['perturb_start_rad']:g} rad (seed {act['start_seed']})"
            if act.get("start_seed") is not None
            else ""
        ),
        "  torque per joint: peak |τ|/E "
        + _ratios(s.get("peak_torque_over_effort"))
        + "; peak |Δτ|/T / rate limit "
        + _ratios(s.get("peak_torque_rate_over_limit"))
        + "; chatter / E in window "
        + _ratios(s.get("chatter_over_effort"), pct=True),
    ]
    return lines


def _ratios(values: Any, *, pct: bool = False) -> str:
    if not values:
        return "n/a"
    if pct:
        return "[" + ", ".join("n/a" if v is None else f"{100 * v:.3f}%" for v in values) + "]"
    return "[" + ", ".join("n/a" if v is None else f"{v:.3f}" for v in values) + "]"


def sampled_settings(sim: dict[str, Any]) -> str:
    """One line with every setting of a sampled run (rate, hold, integrator, gain limit, noise, delay, seed)."""
    dig = sim.get("digital") or {}
    est = dig.get("estimator") or {}
    limit = (
        f"ZOH gain limit kappa={dig['kappa']} (gain estimator: NLMS step={est.get('step')}, du_ref={est.get('du_ref')})"
        if dig.get("gain_limit")
        else "no ZOH gain limit"
    )
    noise = sim.get("measurement_noise")
    noise_txt = (
        "no noise" if not noise else f"noise σ_q={noise['q_std_rad']:g} rad, σ_q̇={noise['qdot_std_rad_s']:g} rad/s"
    )
    seed = sim.get("seed")
    return (
        f"sampled at {sim['rate_hz']:g} Hz (zero-order hold), plant RK4 with "
        f"{sim['plant_integrator']['substeps']} substeps; {limit}; {noise_txt}; delay {sim.get('delay_samples', 0)} "
        f"samples; seed: {'none (deterministic)' if seed is None else seed}"
    )


def _fmt(values: Any, digits: int = 3) -> str:
    if values is None:
        return "n/a"
    return "[" + ", ".join("n/a" if v is None else f"{v:.{digits}f}" for v in values) + "]"
