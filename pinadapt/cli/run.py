"""``pinadapt run``: simulate the controller on an arm and check the steady-state bound."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt._atomic import check_writable_dir, json_text
from pinadapt.cli._common import (
    MAX_AMPLITUDE_DEG,
    MAX_FREQUENCY_HZ,
    add_lock_option,
    add_perturbation_options,
    add_plant_arguments,
    add_sensing_options,
    bound_type,
    bounded_float,
    check_continuous_mode,
    check_run_inputs,
    finite_float,
    nonnegative_float,
    perturbation_from_args,
    plant_choice,
    plant_lines,
    positive_float,
    rate_type,
    sensing_from_args,
    t_final_type,
    whole_number,
)
from pinadapt.cli.robot_server import degrees_or_off, fraction_type
from pinadapt.errors import ConfigError
from pinadapt.sim.guard import RunGuard
from pinadapt.studies.experiment import RUN_DEFAULTS
from pinadapt.studies.run_report import joint_lines, network_line, region_line, trajectory_lines

#: ``run --max-wall`` default [s]: a stiff or runaway set of constants ends as "spec not met", never a hang.
DEFAULT_MAX_WALL_S = 600.0
#: ``run --view-timeout`` default [s]: how long the viewer waits for a browser before it closes.
DEFAULT_VIEW_TIMEOUT_S = 120.0
#: A progress bar appears on a terminal when a run has taken this long [s].
PROGRESS_AFTER_S = 3.0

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
    run.add_argument(
        "--robot",
        default="two_link",
        help="two_link (default), an example-robot-data name, or PATH.urdf, or PATH.xml (MJCF; needs --plant mujoco)",
    )
    run.add_argument(
        "--bound",
        type=bound_type,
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
    run.add_argument(
        "--mode",
        choices=["continuous", "sampled"],
        default=None,
        help=f"default {RUN_DEFAULTS['mode']} (a digital loop at --rate behind the actuator limits); continuous: "
        "the paper's idealised continuous-time loop, which has no actuator model and so needs --no-actuator-limits",
    )
    run.add_argument(
        "--rate",
        type=rate_type,
        default=None,
        metavar="HZ",
        help=f"control rate in sampled mode (default {RUN_DEFAULTS['rate_hz']:g}; with --robot-server the server's)",
    )
    run.add_argument(
        "--robot-server",
        metavar="HOST:PORT",
        help="run the controller on the wall clock against `pinadapt robot-server` at HOST:PORT (loopback only) "
        "instead of simulating; the summary gains deadline statistics (docs/realtime.md)",
    )
    run.add_argument(
        "--max-misses",
        type=whole_number,
        default=None,
        metavar="K",
        help="with --robot-server: stop safely after K consecutive missed deadlines (default 10; the last torque "
        "is held on each miss)",
    )
    run.add_argument(
        "--max-miss-rate",
        type=fraction_type,
        default=None,
        metavar="F",
        help="with --robot-server: stop safely when more than F of the last 100 deadlines were missed (default 0.2; "
        "1: K only)",
    )
    run.add_argument(
        "--max-error-deg",
        type=degrees_or_off,
        default=None,
        metavar="DEG",
        help="with --robot-server: tracking-error reflex, stop safely when some |e_i| exceeds DEG (default 90; off)",
    )
    run.add_argument(
        "--no-joint-reflexes",
        action="store_true",
        help="with --robot-server: do not stop at the model's joint position and velocity limits (the server's own "
        "reflexes still act)",
    )
    run.add_argument(
        "--t-final",
        type=t_final_type,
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
        "--amplitude",
        type=bounded_float(MAX_AMPLITUDE_DEG, "deg"),
        metavar="DEG",
        help="amplitude of every joint [deg] (default: the rule)",
    )
    traj.add_argument(
        "--frequency",
        type=bounded_float(MAX_FREQUENCY_HZ, "Hz"),
        metavar="HZ",
        help="frequency [Hz] (default: the rule)",
    )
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
        help="continuous mode: clip torques at the URDF effort limits (no rate limit); the summary says how often. "
        "A long saturated transient makes the continuous loop stiff (Panda from its home pose: 251 s wall)",
    )
    act = run.add_argument_group("actuators and conditioning (sampled mode)")
    act.add_argument(
        "--no-actuator-limits",
        action="store_true",
        help="the paper's unlimited arm: no effort clip, no torque-rate limit (every output says so; needed by "
        "--mode continuous); by default runs apply the URDF's effort limits and a rate limit of 10 × effort per second",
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
        "--bound-rule",
        choices=["auto", "sqrt", "guaranteed", "nominal"],
        default=None,
        help="the conditioned design's bound in z (default auto: the per-joint guarantee where the drive's torque "
        "rate allows it, else sqrt; sqrt measured more robust to noise and delay; docs/actuators.md)",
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
        "--mu-network",
        choices=["structured", "direct"],
        default="structured",
        help="μ̂ form: Remark 5's structured form (default) or (47b) on X = [x, y_d]",
    )
    add_lock_option(run)
    add_sensing_options(run)
    add_perturbation_options(run)
    run.add_argument(
        "--no-cache",
        action="store_true",
        help="design from scratch: neither read nor write the design cache (pinadapt.design.cache)",
    )
    run.add_argument(
        "--gravity-compensated",
        action="store_true",
        help="the arm adds g(q) to the command itself, as Franka's torque interface does: the plant and the design "
        "have no gravity term and the controller's torque excludes it",
    )
    run.add_argument(
        "--config",
        metavar="FILE.toml",
        help="run the controller saved by `pinadapt design --robot R --rate HZ --save FILE.toml` (no redesign); "
        "--robot defaults to the file's; --t-final, --window, --starts and the plant and perturbation options "
        "apply; the sensing options rebuild its filters (the file's margins were designed for its own sensing)",
    )
    run.add_argument("--out", default="pinadapt-out", metavar="DIR", help="output directory (default ./pinadapt-out)")
    run.add_argument("--json", action="store_true", help="print summary.json to stdout instead of the report")
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument(
        "--view",
        action="store_true",
        help="after the run, play it in meshcat in real time (server on 127.0.0.1; open the printed URL)",
    )
    run.add_argument(
        "--view-timeout",
        type=positive_float,
        default=DEFAULT_VIEW_TIMEOUT_S,
        metavar="S",
        help=f"--view: close the viewer if no browser opens it within S seconds (default {DEFAULT_VIEW_TIMEOUT_S:g})",
    )
    run.add_argument(
        "--max-wall",
        type=positive_float,
        default=DEFAULT_MAX_WALL_S,
        metavar="S",
        help=f"end the simulation after S s of wall time, reported as spec not met (default {DEFAULT_MAX_WALL_S:g})",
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
    run.add_argument(
        "--mcap",
        type=Path,
        metavar="FILE",
        help="also write the run as MCAP (ROS 2 JointState on /joint_states, /reference, /tracking_error, "
        "/joint_torque) for Foxglove or PlotJuggler (docs/getting-started.md)",
    )
    add_plant_arguments(run)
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
    add_start_options(run)
    run.set_defaults(handler=run_command)


def run_command(args: argparse.Namespace) -> int:
    if args.config is not None:
        return _run_config(args)
    return _run_designed(args)


def _run_config(args: argparse.Namespace) -> int:
    """``run --config FILE.toml``: the saved controller on the arm it was designed for (no design here)."""
    import dataclasses

    from pinadapt.deploy.controller import ArmController
    from pinadapt.deploy.files import read_controller
    from pinadapt.design.setup import model_hash
    from pinadapt.plant.engines import load_robot
    from pinadapt.studies.experiment import run_tracking, write_outputs
    from pinadapt.trajectories.robot_defaults import RobotSetup

    if args.robot_server is not None:
        raise ConfigError("--config with --robot-server: use `pinadapt robot-server` with the run's own design")
    fixed = {"--design": args.design, "--conditioning": args.conditioning, "--bound-rule": args.bound_rule}
    given = [k for k, v in fixed.items() if v is not None] + [
        _flag(opt) for opt in CONSTANT_OPTIONS if getattr(args, opt) is not None
    ]
    if given:
        raise ConfigError(f"--config carries its design: drop {', '.join(given)}")
    asked_rate = args.rate
    _resolve_robot_server(args)
    check_writable_dir(args.out, "--out directory")
    law, kwargs = read_controller(args.config)
    info = kwargs["info"]
    robot_name = info.get("robot") if args.robot == "two_link" and info.get("robot") else args.robot
    choice = plant_choice(args)
    robot = load_robot(robot_name, lock=args.lock, choice=choice, gravity_compensated=args.gravity_compensated)
    if list(robot.joint_names) != list(kwargs["joint_names"]):
        raise ConfigError(
            f"--config {args.config}: its joints {list(kwargs['joint_names'])} are not the arm's "
            f"{list(robot.joint_names)}"
        )
    digest = info.get("model_sha256")
    if digest is not None and model_hash(robot) not in (None, digest):
        print(
            f"pinadapt: warning: {robot.name}'s model file differs from the one {args.config} was designed for",
            file=sys.stderr,
        )
    sensing_flags = [args.ideal_sensing, args.delay, args.encoder_bits, args.noise_q, args.velocity_filter]
    if any(v not in (None, False) for v in sensing_flags):
        kwargs["sensing"] = sensing_from_args(args)
        print(
            "pinadapt: warning: the sensing options change the saved controller's sensing; its margins were "
            "designed for the file's",
            file=sys.stderr,
        )
    file_rate = 1.0 / kwargs["sample_time"]
    if asked_rate is not None and abs(float(asked_rate) - file_rate) > 1e-9 * file_rate:
        raise ConfigError(f"--rate {asked_rate:g}: the controller in {args.config} runs at {file_rate:g} Hz")
    args.rate = file_rate
    ctrl = ArmController(law, **kwargs)
    t_final = float(info.get("t_final_s", 10.0)) if args.t_final is None else args.t_final
    window = (
        tuple(args.window)
        if args.window
        else (tuple(info["window_s"]) if args.t_final is None and "window_s" in info else (t_final / 2.0, t_final))
    )
    q0 = np.asarray(args.q0 if args.q0 is not None else info.get("q0_rad", ctrl.trajectory.sample(0.0)[:, 0]))
    perturbation = perturbation_from_args(args, robot.effort_limit)
    rs = RobotSetup(ctrl.trajectory, q0, t_final, window, "auto", {"source": f"controller file {args.config}"})
    options: dict[str, Any] = {
        "robot": robot,
        "bound_deg": float(info.get("bound_deg", args.bound)),
        "setup": dataclasses.replace(rs),
        "q0": q0,
        "t_final": t_final,
        "window": window,
        "mode": "sampled",
        "rate_hz": args.rate,
        "plant": choice,
        "perturbation": perturbation,
        "arm_controller": ctrl,
        "guard": RunGuard.wall_time_only(args.max_wall),
    }
    run = run_tracking(**options)
    run.summary["controller_file"] = str(args.config)
    write_outputs(run, args.out, figures=not args.no_figures)
    if args.mcap is not None:
        _write_mcap(run, args.mcap)
    if args.json:
        print(json_text(run.summary))
    else:
        _print_report(run.summary, args.out, figures=not args.no_figures)
    return 0 if run.summary["met"] else 1


def _run_designed(args: argparse.Namespace) -> int:
    from pinadapt.design import cache as design_cache
    from pinadapt.design.setup import setup as make_setup

    if args.no_cache:
        design_cache.set_enabled(False)
    from pinadapt.plant.engines import load_robot
    from pinadapt.sim.simulate import check_sample_count
    from pinadapt.studies.experiment import check_replaceable, write_outputs
    from pinadapt.trajectories.robot_defaults import default_setup

    if args.record or args.view:  # fail before the run, not after it
        from pinadapt.plant.engines import is_mjcf
        from pinadapt.viz.meshcat_server import require_meshcat

        if is_mjcf(args.robot):
            from pinadapt.errors import ViewerError

            raise ViewerError(
                f"--record/--view draw the arm from its URDF geometry (Pinocchio); {args.robot} is an MJCF-only "
                "robot, which pinadapt does not draw: run without them (the joint-space motion is in timeseries.npz)"
            )
        require_meshcat()
    _resolve_robot_server(args)
    check_writable_dir(args.out, "--out directory")  # before the run, not after it
    if args.mcap is not None:
        check_writable_dir(args.mcap, "--mcap file")
    check_replaceable(args.out)  # a summary.json there that pinadapt did not write: refused, not replaced
    overrides = {field: getattr(args, opt) for opt, field in CONSTANT_OPTIONS.items() if getattr(args, opt) is not None}
    sources = {field: f"option {_flag(opt)}" for opt, field in CONSTANT_OPTIONS.items() if field in overrides}
    choice = plant_choice(args)
    robot = load_robot(args.robot, lock=args.lock, choice=choice, gravity_compensated=args.gravity_compensated)
    check_run_inputs(args, robot, choice)  # knob lengths, effort limits: before the design
    if (args.record or args.view) and getattr(robot, "visual_model", None) is None:  # before the run, with why
        from pinadapt.errors import ViewerError

        why = getattr(robot, "visual_error", None) or "the model has none"
        raise ViewerError(f"--record/--view: robot {robot.name!r} has no visual geometry to draw: {why}")
    custom = args.home is not None or args.amplitude is not None or args.frequency is not None
    conditioning = args.conditioning
    if conditioning is None:
        plain = not overrides and not args.no_rate_rule  # --design picks the joint-space report, not the route
        conditioning = "congruence" if args.mode == "sampled" and plain else "none"
    if conditioning == "congruence" and args.mode != "sampled":
        raise ConfigError("--conditioning congruence needs --mode sampled")
    drive: Any = None
    if args.no_actuator_limits:
        if args.rate_limit is not None:
            raise ConfigError("--rate-limit sets a limit and --no-actuator-limits removes them all: give one")
        drive = False
    elif args.rate_limit is not None:
        from pinadapt.plant.actuators import actuator_model

        rl = args.rate_limit if len(args.rate_limit) > 1 else args.rate_limit[0]
        drive = actuator_model(robot.effort_limit, rate=rl)
    robot_setup = default_setup(robot, home=args.home, rule=_sinusoid_rule(args)) if custom else None
    if args.mode == "continuous" and args.t_final is None and args.window is None:
        # the paper's idealised loop runs as the paper ran it: two periods (2 s on its arm), the second the window
        period = float(getattr((robot_setup or default_setup(robot)).trajectory, "period", 1.0))
        args.t_final, args.window = 2.0 * period, [period, 2.0 * period]
    t_final = (robot_setup or default_setup(robot)).t_final if args.t_final is None else args.t_final
    dt = RUN_DEFAULTS["output_dt"]
    check_sample_count(t_final=t_final, mode=args.mode, rate_hz=args.rate, output_dt=dt, m=robot.m)  # before work
    if args.mode == "continuous":
        given = [
            f
            for f, v in (
                ("--delay", args.delay),
                ("--encoder-bits", args.encoder_bits),
                ("--noise-q", args.noise_q),
                ("--velocity-filter", args.velocity_filter),
            )
            if v is not None
        ]
        if given:
            raise ConfigError(
                f"{', '.join(given)}: the sensing model is the sampled loop's; --mode continuous has none"
            )
    sensing = sensing_from_args(args) if args.mode == "sampled" else None
    perturbation = perturbation_from_args(args, robot.effort_limit)
    s = make_setup(
        robot,
        sensing=sensing,
        command_filter_s=args.command_filter,
        bound_deg=float(args.bound),
        rate_hz=args.rate if args.mode == "sampled" else None,
        design=args.design,
        overrides=overrides,
        override_sources=sources,
        rate_rule=not args.no_rate_rule,
        mu_kind=args.mu_network,
        robot_setup=robot_setup,
        q0=args.q0,
        t_final=args.t_final,
        window=tuple(args.window) if args.window else None,
        acceleration_limit=args.accel_limit,
        plant=choice,
        conditioning=conditioning,
        bound_rule=args.bound_rule,
    )
    for text in s.report.rate_warnings:
        print(f"pinadapt: warning: {text}", file=sys.stderr)
    options: dict[str, Any] = {
        "saturate": args.saturate,
        "acceleration_limit": args.accel_limit,
        "plant": choice,
        "actuators": drive,
        "blend_s": args.blend,
        "filter_s": args.command_filter,
        "adaptation": args.adaptation,
        "sensing": sensing,
        "perturbation": perturbation,
    }
    if args.robot_server is not None:  # one run against the robot (no ensemble: a robot has one start)
        if perturbation is not None:
            raise ConfigError(
                "--payload/--viscous/--coulomb/--step-torque change the simulated arm: not with --robot-server"
            )
        if args.starts > 1:
            raise ConfigError("--robot-server runs one start on the robot: drop --starts")
        options = {
            "robot_server": args.robot_server,
            "overrun_policy": _overrun_policy(args),
            "blend_s": args.blend,
            "filter_s": args.command_filter,
        }
    else:  # --max-wall: every start ends as "spec not met" after S s of wall time; a bar on a terminal for the first
        options["guard"] = RunGuard.wall_time_only(args.max_wall)
    progress = None if args.robot_server else _ProgressGuard.for_run(args.max_wall, t_final)
    run, ensemble = _run_starts(args, s, progress=progress, **options)
    if progress is not None:
        progress.close()
    if ensemble is not None:
        run.summary["ensemble"] = ensemble.to_dict()
    run.summary["setup_time"] = dict(s.setup_info)
    write_outputs(run, args.out, figures=not args.no_figures)
    if args.mcap is not None:
        _write_mcap(run, args.mcap)
    summary = run.summary
    if args.json:
        print(json_text(summary))
    else:
        _print_report(summary, args.out, figures=not args.no_figures)
        if ensemble is not None:
            for line in ensemble.lines():
                print(line)
    if args.record or args.view:
        report = sys.stderr if args.json else sys.stdout
        _view_and_record(run, record=args.record, view=args.view, report=report, view_timeout=args.view_timeout)
    met = summary["met"] and (ensemble is None or ensemble.met_all)
    return 0 if met else 1


def add_start_options(run: Any) -> None:
    """--starts, --perturb-start, --seed: run from N perturbed starts (an ensemble)."""
    grp = run.add_argument_group("starts (results as distributions: the sampled loop is sensitive to rounding)")
    grp.add_argument(
        "--starts",
        type=whole_number,
        default=1,
        metavar="N",
        help="run N members and report worst, median and spread of max |e| per joint: start k has the sensor-noise "
        "seed S + k, q0 + N(0, SIGMA²) and q̇(0) ~ N(0, 0.05²) rad/s per joint (start 0 at rest); with --blend 0 "
        "the start's offset stays an error (summary.json: ensemble; the first start is the run written to --out)",
    )
    grp.add_argument(
        "--perturb-start",
        type=nonnegative_float,
        default=None,
        metavar="SIGMA",
        help="std of the perturbation of the initial q [rad] per joint (default 0.01 with --starts > 1, else 0)",
    )
    grp.add_argument("--seed", type=whole_number_or_zero, default=0, metavar="S", help="seed of the perturbation")


def _run_starts(args: argparse.Namespace, s: Any, *, progress: Any = None, **options: Any) -> tuple[Any, Any]:
    """The run written to --out (the first start) and, for --starts > 1, the ensemble of all starts."""
    from pinadapt.studies.ensemble import (
        ENSEMBLE_DEFAULTS,
        Ensemble,
        _row,
        map_starts,
        member_variation,
        perturbed_starts,
        run_setup,
    )

    n = int(args.starts)
    sigma = args.perturb_start
    if sigma is None:
        sigma = ENSEMBLE_DEFAULTS["perturb_start_rad"] if n > 1 else 0.0
    q0s = perturbed_starts(s.q0, starts=n, sigma=sigma, seed=args.seed)
    sv = ENSEMBLE_DEFAULTS["perturb_velocity_rad_s"] if n > 1 else 0.0
    v0s, seeds = member_variation(s.robot.m, starts=n, sigma_v=sv, seed=args.seed)
    extra: dict[str, Any] = {} if args.robot_server else {"qdot0s": v0s, "seeds": seeds}
    collect = map_starts(s, q0s, list(range(1, n)), processes=ENSEMBLE_DEFAULTS["processes"], **extra, **options)
    first = options if progress is None else {**options, "guard": progress}  # the bar follows the first start
    if not args.robot_server:
        first = {**first, "seed": seeds[0]}
    run = run_setup(s, q0=q0s[0], **first)
    if n == 1:
        if sigma > 0:
            run.summary["start_perturbation"] = {
                "perturb_start_rad": sigma,
                "seed": args.seed,
                "q0_rad": q0s[0].tolist(),
            }
        return run, None
    rows = [_row(run, 0, q0s[0]), *collect()]
    ens = Ensemble(s.robot.name, tuple(s.robot.joint_names), s.bound_deg, s.rate_hz, n, float(sigma), args.seed, rows)
    return run, ens


def _overrun_policy(args: argparse.Namespace) -> Any:
    if args.robot_server is None:
        return None
    from pinadapt.realtime.loop import OverrunPolicy

    kw: dict[str, Any] = {}
    if args.max_misses is not None:
        kw["max_consecutive_misses"] = args.max_misses
    if args.max_miss_rate is not None:
        kw["max_miss_rate"] = args.max_miss_rate
    if args.max_error_deg is not None:
        kw["max_error_deg"] = args.max_error_deg or None  # 0.0 is "off"
    if args.no_joint_reflexes:
        kw.update(position_reflex=False, velocity_reflex=False)
    return OverrunPolicy(**kw) if kw else None


def _resolve_robot_server(args: argparse.Namespace) -> None:
    """--mode and --rate defaults (sampled at the server's rate with --robot-server); refuse what cannot apply."""

    if args.robot_server is None:
        for flag in ("max_misses", "max_miss_rate", "max_error_deg", "no_joint_reflexes"):
            if getattr(args, flag) not in (None, False):
                raise ConfigError(f"--{flag.replace('_', '-')} applies with --robot-server only")
        args.mode = args.mode or RUN_DEFAULTS["mode"]
        check_continuous_mode(args)
        args.rate = args.rate or RUN_DEFAULTS["rate_hz"]
        return
    from pinadapt.realtime.interface import loopback_address

    loopback_address(args.robot_server)  # a bad address fails before the design
    if args.mode == "continuous":
        raise ConfigError("--robot-server runs a digital loop: --mode continuous does not apply (use sampled)")
    if args.saturate:
        raise ConfigError("--robot-server: the robot server applies its own effort limits; drop --saturate")
    if args.plant != "pinocchio" or any(getattr(args, k) is not None for k in ("armature", "damping", "friction_loss")):
        raise ConfigError("--robot-server: the server runs its own plant (robot-server --plant); drop --plant, knobs")
    args.mode, args.rate = "sampled", args.rate or 1000.0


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


def whole_number_or_zero(text: str) -> int:
    """argparse type: an int >= 0."""
    return whole_number(text, least=0)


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


def _write_mcap(run: Any, path: Path) -> None:
    """--mcap: the run's measured state, reference, error and applied torque as MCAP, its settings as metadata."""
    from pinadapt.viz.mcap_log import write_mcap

    r, s = run.result, run.summary
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = ("robot", "dof", "bound_deg", "window_s", "met", "max_abs_error_deg", "reason", "params")
    write_mcap(
        path,
        t=r.t,
        q=r.q,
        qdot=r.qdot,
        q_ref=r.q_d,
        tau=r.u,
        joint_names=list(s.get("joint_names") or run.robot.joint_names),
        metadata={k: s[k] for k in keys if k in s},
    )


def _view_and_record(run: Any, *, record: Path | None, view: bool, report: Any, view_timeout: float = 120.0) -> None:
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
        log = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
        view_live(run.robot, **motion, wait_timeout=view_timeout, log=log)


def _print_report(s: dict[str, Any], out: str, *, figures: bool = True) -> None:
    p = s["params"]
    c = p["controller"]["constants"]
    sim = p["simulation"]
    print(f"pinadapt run: robot {s['robot']} ({s['dof']} joints: {', '.join(s['joint_names'] or [])})")
    print("  design constants: " + ", ".join(f"{k}={v}" for k, v in c.items()))
    for line in bound_lines(s):
        print(line)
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
        print(rate_rule_line(sd))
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
    for line in plant_lines(s):
        print(line)
    if sim["mode"] == "continuous":
        solver = sim["solver"]
        print(
            f"  simulation: continuous, solve_ivp {solver['method']} rtol={solver['rtol']} atol={solver['atol']} "
            f"max_step={solver['max_step_s']} s, {sim['nfev']} evaluations; seed: none (deterministic)"
        )
    elif sim["mode"] == "realtime":
        print(f"  {realtime_settings(sim)}")
    else:
        print(f"  simulation: {sampled_settings(sim)}")
    for line in sensing_lines(s):
        print(line)
    st = s.get("setup_time")
    if st:
        print(f"  set-up (pinadapt.setup): {st['wall_s']:.3g} s wall, {st['cpu_s']:.3g} s CPU; cache: {st['cache']}")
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
    if "weights_adapted" in s:
        print(
            f"  weights: ‖θ‖ = {s['weights_norm_final']:.4g} at the end, from zero: "
            + (
                "the weights adapted"
                if s["weights_adapted"]
                else "the weights never moved (the law acted as its fixed-gain part throughout)"
            )
        )
    if "deadline" in s:
        for line in deadline_lines(s["deadline"]):
            print(line)
    print(f"  {'ran' if 'deadline' in s else 'simulated'} {s['sim_time_s']:.3g} s in {s['wall_time_s']:.3g} s wall")
    print(f"  wrote {out}/summary.json, timeseries.npz" + (" and figures" if figures else ""))


def sensing_lines(s: dict[str, Any]) -> list[str]:
    """The sensing in use, the margins of the design in use, and the learning curve (max |e| per period)."""
    from pinadapt.control.sensing import Sensing

    out = []
    sens = s.get("sensing") or {}
    if "delay_samples" in sens:
        fields = {k: sens[k] for k in ("delay_samples", "encoder_rad", "noise_q_rad", "velocity_filter_hz", "ideal")}
        seed = sens.get("seed")
        out.append(f"  sensing: {Sensing(**fields).text()}; noise seed {seed if seed is not None else 'none'}")
    elif sens:
        out.append(f"  sensing: {sens.get('note', 'ideal')}")
    mg = s.get("margins")
    if mg:
        pm = mg["phase_margin_deg_at_gain_bound_and_lower"]
        verdict = "hold" if mg["holds"] else "FAIL: " + ", ".join(mg["failing"])
        out.append(
            f"  margins (pinadapt.design.margins, delay {mg['delay_samples']}): κ = {mg['kappa']:.4g}, gain bound "
            f"ḡ = {mg['gain_bound_z']:.4g} (b̲ {mg['gain_lower_z']:.4g}) along the reference, crossover "
            f"{_fmt(mg['crossover_rad_s_at_gain_bound_and_lower'], 1)} rad/s, k_f = {mg['k_f']:.4g}, learned "
            f"feedforward c_ff = {mg['feedforward']:g}; phase margin {_fmt(pm, 1)}° "
            f"(target {mg['phase_margin_target_deg']:g}°), torque noise {mg['torque_noise_over_rate_step']:.3g} × R·T "
            f"(limit {mg['torque_noise_limit']:g}): {verdict}"
        )
    per = s.get("period_max_error_deg")
    if per:
        worst = [max(row) for row in per]
        shown = ", ".join(f"{v:.3g}" for v in worst)
        out.append(f"  learning curve: max |e| over the joints per period [deg]: {shown}")
    return out


def realtime_settings(sim: dict[str, Any]) -> str:
    """One line with the settings of a run against a robot (interface, rate, the server's limits)."""
    itf = sim.get("interface") or {}
    dig = sim.get("digital") or {}
    if not isinstance(itf, dict):
        itf = {"interface": str(itf)}
    limits = ""
    if itf.get("server_effort_limit_Nm") is not None:
        limits = (
            f"; server: watchdog {itf['server_watchdog_s'] * 1e3:g} ms, effort limits {itf['server_effort_limit_Nm']} "
            f"N*m, rate limits {itf['server_rate_limit_Nm_s']} N*m/s"
        )
    return (
        f"real time: {itf.get('interface', '?')} at {itf.get('address', '?')}, {sim['rate_hz']:g} Hz on the "
        "wall clock, "
        f"{'ZOH gain limit on' if dig.get('gain_limit') else 'no ZOH gain limit'}, kernel {dig.get('kernel')}{limits}"
    )


def deadline_lines(d: dict[str, Any]) -> list[str]:
    """The deadline statistics of a run against a robot (summary["deadline"])."""
    c = d["cycle_us"]

    def us(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.1f}"

    lines = [
        f"  deadline: {d['cycles']} cycles, {d['missed']} missed ({d['missed_late']} over the {d['budget_us']:g} µs "
        f"budget, {d['missed_skipped']} robot ticks unanswered, {d['missed_timeout']} read timeouts); "
        f"worst run {d['max_consecutive_missed']}",
        f"  cycle time µs: median {us(c['median'])}, p99 {us(c['p99'])}, p99.9 {us(c['p99_9'])}, max {us(c['max'])}; "
        f"jitter p99 {us(d['jitter_us'])} µs, max {us(d['jitter_max_us'])} µs; warm-up {d['warm_up_s']:.2f} s, "
        f"{d['compiled_in_loop']} kernel compilations in the loop",
        f"  overrun policy: hold the last torque; stop safely after "
        f"{d['policy']['stop_after_consecutive_misses']} consecutive misses"
        + (f"; STOPPED: {d['stopped']}" if d["stopped"] else ""),
    ]
    rep = d.get("robot_report") or {}
    if rep:
        lines.append(
            f"  robot server: {rep.get('ticks')} ticks, {rep.get('late_ticks')} late (torque held), "
            f"{rep.get('refused_nonfinite')} non-finite torques refused, {rep.get('clipped_ticks')} ticks clipped, "
            f"{rep.get('server_overruns')} server overruns, "
            f"watchdog {'TRIPPED' if rep.get('watchdog_tripped') else 'quiet'}"
        )
    return lines


def bound_lines(s: dict[str, Any]) -> list[str]:
    """The bound λ^(1-r)Φ with its honest label (``bound_status``) and the conditions that fail."""
    p = s["params"]
    lines = [f"  steady-state bound λ^(1-r)Φ: {_fmt(p['guaranteed_bound_deg'])} deg: {s.get('bound_text')}"]
    cond = p.get("bound_conditions")
    if cond:
        f = cond["fitted_bounds"]
        lines.append(
            f"  bound_status {cond['bound_status']}: conditions checked on the constants in use with b̲ = "
            f"{f['b_lower']:.4g} (workspace estimate), ψ_f = {f['psi_f']:.4g}, ψ_μ = {f['psi_mu']:.4g} "
            "(fit over the tube)"
        )
        for i in cond["conditions_with_fitted_bounds"]["inequalities"]:
            if not i["holds"]:
                lines.append(f"    FAILS {i['label']}: {i['condition']}: {i['lhs']:.4g} vs {i['rhs']:.4g}")
    return lines


def rate_rule_line(sd: dict[str, Any]) -> str:
    """The rate rule's record as one report line (:func:`pinadapt.design.setup.rate_rule_text`)."""
    from pinadapt.design.setup import rate_rule_text

    return "  " + rate_rule_text(sd)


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
    method = sim["plant_integrator"]["method"].split(",")[0]  # "RK4" (Pinocchio) or "MuJoCo rk4"
    return (
        f"sampled at {sim['rate_hz']:g} Hz (zero-order hold), plant {method} with "
        f"{sim['plant_integrator']['substeps']} substeps; {limit}; {noise_txt}; delay {sim.get('delay_samples', 0)} "
        f"samples; seed: {'none (deterministic)' if seed is None else seed}"
    )


def _fmt(values: Any, digits: int = 3) -> str:
    if values is None:
        return "n/a"
    return "[" + ", ".join("n/a" if v is None else f"{v:.{digits}f}" for v in values) + "]"


class _ProgressGuard(RunGuard):
    """``--max-wall``'s wall-time guard (no limit on the state), with a tqdm bar on a terminal for a long run.

    The bar (stderr, simulated seconds) shows only when stderr is a terminal
    and the run has taken PROGRESS_AFTER_S seconds; a short run prints nothing.
    """

    @classmethod
    def for_run(cls, max_wall_s: float, t_final: float) -> _ProgressGuard:
        guard = cls(max_error_rad=math.inf, max_velocity_rad_s=math.inf, max_wall_s=max_wall_s)
        object.__setattr__(guard, "_bar", None)
        object.__setattr__(guard, "_tty", sys.stderr.isatty())
        object.__setattr__(guard, "_t_final", float(t_final))
        return guard

    def check(self, t: float, q: Any, qdot: Any, q_d: Any, started: float) -> str | None:
        reason = super().check(t, q, qdot, q_d, started)
        if self._tty:  # type: ignore[attr-defined]
            self._progress(float(t), started)
        return reason

    def _progress(self, t: float, started: float) -> None:
        import time

        bar = self._bar  # type: ignore[attr-defined]
        if bar is None:
            if time.perf_counter() - started < PROGRESS_AFTER_S:
                return
            from tqdm import tqdm

            total = self._t_final  # type: ignore[attr-defined]
            bar = tqdm(total=total, unit="s", desc="simulated", file=sys.stderr, dynamic_ncols=True, leave=False)
            object.__setattr__(self, "_bar", bar)
        if t > bar.n:
            bar.update(t - bar.n)

    def close(self) -> None:
        """Remove the bar (if one was shown)."""
        if self._bar is not None:  # type: ignore[attr-defined]
            self._bar.close()  # type: ignore[attr-defined]
