"""``pinadapt design``: the Design Parameter Procedure, or ``--check`` of a given set.

Exit codes: 0 (designed; or every condition holds), 1 (``--check``: a
condition fails), 2 (bad input, or a condition the procedure cannot meet).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import sys
import unicodedata
from pathlib import Path
from typing import Any

from pinadapt._atomic import check_writable_dir, json_text
from pinadapt.cli._common import (
    MAX_DOF,
    add_lock_option,
    add_sensing_options,
    bound_type,
    finite_float,
    nonnegative_float,
    positive_float,
    rate_type,
    sensing_from_args,
    whole_number,
)
from pinadapt.cli.run import CONSTANT_OPTIONS
from pinadapt.design.paper import DEFAULT_K_F, DEFAULT_K_MU
from pinadapt.design.procedure import DESIGN_DEFAULTS, DesignReport
from pinadapt.errors import ConfigError, DesignConstantError, PinadaptError

#: option dest -> DesignConstants field (those of ``run``, and sgn(μ))
OPTION_FIELDS = {**CONSTANT_OPTIONS, "mu_sign": "mu_sign"}
REQUIRED_FOR_DESIGN = ("b_lower", "psi_f", "psi_mu", "dof", "bound")
CHECKED = ("b_lower", "psi_f", "psi_mu", "delta_mu", "Delta", "Phi", "lambdas", "k_s", "sigma_v", "sigma_f", "sigma_mu")


class MissingOptionError(PinadaptError, ValueError):
    """A value the command needs was given neither as an option nor in the file."""


def add_parser(sub: Any) -> None:
    """Register ``design`` on the subparsers ``sub``."""
    p = sub.add_parser("design", help="design constants for an error bound (the paper's procedure), or --check a set")
    p.add_argument(
        "--check",
        nargs="?",
        const="",
        metavar="PARAMS.json",
        help="check a given set (a JSON file of constants, a summary.json, or every constant as options)",
    )
    p.add_argument("--b-lower", type=positive_float, metavar="B", help="b̲ of (7) (from `pinadapt bounds`)")
    p.add_argument("--psi-f", type=positive_float, metavar="F", help="ψ_f of (25a) [rad/s²]")
    p.add_argument("--psi-mu", type=positive_float, metavar="M", help="ψ_μ of (25b)")
    p.add_argument(
        "--dof",
        type=functools.partial(whole_number, most=MAX_DOF),
        metavar="m",
        help=f"number of joints m (at most {MAX_DOF})",
    )
    p.add_argument("--bound", type=bound_type, metavar="DEG", help="steady-state bound |e_i| <= DEG")
    p.add_argument("--lambda", dest="lam", type=positive_float, metavar="L", help="λ [1/s] (default 20)")
    for flag, dest, meta in (
        ("--delta-mu", "delta_mu", "D"),
        ("--Delta", "Delta", "D"),
        ("--phi", "phi", "PHI"),
        ("--k-s", "k_s", "K"),
        ("--sigma-v", "sigma_v", "S"),
        ("--sigma-f", "sigma_f", "S"),
        ("--sigma-mu", "sigma_mu", "S"),
        ("--k-f", "k_f", "K"),
        ("--k-mu", "k_mu", "K"),
    ):
        p.add_argument(flag, dest=dest, type=finite_float, metavar=meta, help="fix this constant (default: chosen)")
    p.add_argument("--mu-sign", type=int, choices=(1, -1), help="sgn(μ) (default +1)")
    p.add_argument(
        "--margin",
        type=positive_float,
        default=DESIGN_DEFAULTS["margin"],
        help="factor >= 1 on the lower bounds of k_s, σ_v, σ_f, σ_μ (default 1)",
    )
    rate = p.add_argument_group("sample rate (pinadapt.design.sampled: rules (R1)-(R2) for a zero-order-hold loop)")
    rate.add_argument("--rate", type=rate_type, metavar="HZ", help="control loop rate; adapts Φ, λ, k_s to it")
    rate.add_argument("--robot", metavar="NAME|PATH.urdf", help="compute b̄, F̄, Q̄ on the robot's default trajectory")
    rate.add_argument("--b-upper", type=positive_float, metavar="B", help="b̄, max eigenvalue of ½(B+Bᵀ) on the tube")
    rate.add_argument("--f-max", type=finite_float, metavar="F", help="F̄ = max ‖f(x)‖ on the tube [rad/s²]")
    rate.add_argument("--qdd-max", type=finite_float, metavar="Q", help="Q̄ = max ‖q̈_d‖ [rad/s²]")
    robot = p.add_argument_group(
        "for a robot (--robot without --b-lower/--psi-f/--psi-mu: the set-up of `pinadapt run`, pinadapt.setup)"
    )
    robot.add_argument("--design", choices=["paper", "auto"], help="the robot's design (default: paper on two_link)")
    add_lock_option(robot)
    robot.add_argument(
        "--verify",
        type=whole_number,
        metavar="N",
        help="simulate the design offline from N perturbed starts (sampled at --rate) and report worst and median "
        "max |e| and the torques; exit 1 unless every start meets the bound",
    )
    robot.add_argument(
        "--perturb-start",
        type=nonnegative_float,
        metavar="SIGMA",
        help="--verify: std of the perturbation of the initial q per joint [rad] (default 1e-6)",
    )
    robot.add_argument("--seed", type=_count, default=0, metavar="S", help="--verify: seed of the perturbation")
    robot.add_argument(
        "--save",
        metavar="FILE.toml",
        help="with --robot and --rate: write the controller `pinadapt run` would run (constants, P, networks, "
        "limits, sensing, trajectory, label) to FILE.toml and its arrays to FILE.npz; load it with "
        "pinadapt.load_controller(FILE) or `pinadapt run --config FILE`",
    )
    add_sensing_options(p)
    p.add_argument("--no-cache", action="store_true", help="with --robot: design from scratch (no design cache)")
    p.add_argument(
        "--gravity-compensated",
        action="store_true",
        help="with --robot: the arm adds g(q) to the command (Franka): design the plant without its gravity term",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(handler=run_command)


def _count(text: str) -> int:
    return whole_number(text, least=0)


def run_command(args: argparse.Namespace) -> int:
    from pinadapt.design.procedure import check_design, design_constants

    options = {field: getattr(args, dest) for dest, field in OPTION_FIELDS.items() if getattr(args, dest) is not None}
    estimates_given = any(getattr(args, n) is not None for n in ("b_lower", "psi_f", "psi_mu"))
    if args.check is None and args.robot is not None and not estimates_given:
        return _robot_design(args, options)
    if args.verify is not None:
        raise MissingOptionError(
            "--verify needs --robot without --b-lower/--psi-f/--psi-mu (it designs and simulates the robot's set-up)"
        )
    if args.check is not None:
        values, dof, bound = _load(args.check) if args.check else ({}, None, None)
        values.update(options)
        dof = args.dof or dof
        bound = args.bound or bound
        missing = [name for name in CHECKED if name not in values] + (["dof"] if dof is None else [])
        if missing:
            raise MissingOptionError(
                f"--check needs every constant: missing {', '.join(missing)} (give them in the file or as options)"
            )
        from pinadapt.control.constants import DesignConstants

        values.setdefault("k_f", DEFAULT_K_F)  # not part of the procedure: pinadapt's defaults
        values.setdefault("k_mu", DEFAULT_K_MU)
        m = _check_file_values(f"--check {args.check}" if args.check else "--check", values, dof, bound)
        report = check_design(constants=DesignConstants(**values), dof=m, bound_deg=bound)
        warnings: list[str] = []
        sampled: dict[str, Any] | None = None
        if args.rate is not None:
            from pinadapt.design.sampled import check_sampled

            tube = _tube_bounds(args, report.constants.b_lower)
            warnings = check_sampled(report.constants, m=m, rate_hz=args.rate, bounds=tube)
            sampled = {"rate_hz": args.rate, "tube_bounds": tube.to_dict(), "warnings": warnings}
        _emit(report, args.json, "check", sampled)
        _warn(warnings)
        return 0 if report.all_hold and not warnings else 1
    missing = [f"--{name.replace('_', '-')}" for name in REQUIRED_FOR_DESIGN if getattr(args, name) is None]
    if missing:
        raise MissingOptionError(
            f"design needs {', '.join(missing)} (required: --b-lower, --psi-f, --psi-mu, --dof, --bound)"
        )
    fixed = {k: v for k, v in options.items() if k not in ("b_lower", "psi_f", "psi_mu", "lambdas")}
    report = design_constants(
        b_lower=args.b_lower,
        psi_f=args.psi_f,
        psi_mu=args.psi_mu,
        dof=args.dof,
        bound_deg=args.bound,
        lam=args.lam,
        margin=args.margin,
        **fixed,
    )
    if args.rate is None:
        _emit(report, args.json, "design")
        return 0
    from pinadapt.design.sampled import sampled_design

    tube = _tube_bounds(args, args.b_lower)
    sd = sampled_design(report.constants, m=args.dof, rate_hz=args.rate, bounds=tube)
    final = check_design(constants=sd.constants, dof=args.dof, bound_deg=args.bound)
    final = dataclasses.replace(
        final,
        steps=(
            *report.steps,
            f"(6) sample rate {args.rate:g} Hz, T = {1.0 / args.rate:.4g} s (pinadapt.design.sampled): "
            f"Φ >= Φ_min = {sd.phi_min:.4g} (R1), λ <= λ_max = {sd.lambda_max:.4g} (R2); "
            f"keeping Φ/λ and k_sΦ: Φ {report.constants.Phi:g} -> {sd.constants.Phi:.4g}, "
            f"T·K_BL = {sd.loop_gain_T:.3g}, T·K_λ = {sd.lambda_gain_T:.3g}",
        ),
    )
    _emit(final, args.json, "design", {**sd.to_dict(), "tube_bounds": tube.to_dict()})
    _warn(list(sd.warnings))
    return 0 if sd.feasible else 1


def _robot_design(args: argparse.Namespace, options: dict[str, Any]) -> int:
    """``design --robot R [--rate HZ] [--verify N]``: pinadapt.setup, the chain ``pinadapt run`` uses."""
    from pinadapt.design.setup import setup

    flags = {field: dest for dest, field in OPTION_FIELDS.items()}
    sources = {name: f"option --{flags[name].replace('_', '-')}" for name in options}
    if args.no_cache:
        from pinadapt.design import cache as design_cache

        design_cache.set_enabled(False)
    if args.save is not None:
        if args.rate is None:
            raise MissingOptionError("--save needs --rate HZ (the controller is a sampled one)")
        if not str(args.save).endswith(".toml"):
            raise ConfigError(f"--save {args.save}: expected a file name ending in .toml")
        check_writable_dir(str(Path(args.save).absolute().parent), "--save directory")
    s = setup(
        args.robot,
        bound_deg=args.bound if args.bound is not None else 1.0,
        rate_hz=args.rate,
        design=args.design,
        overrides=options,
        override_sources=sources,
        lock=args.lock,
        gravity_compensated=args.gravity_compensated,
        **({"sensing": sensing_from_args(args)} if args.rate is not None else {}),
    )
    if args.dof is not None and args.dof != s.robot.m:
        raise DesignConstantError("--dof", args.dof, f"= {s.robot.m}, the joints of {s.robot.name}")
    ens, verdict = None, None
    if args.verify is not None:
        from pinadapt.studies.ensemble import verify_setup

        ens, verdict = verify_setup(s, starts=args.verify, perturb_start=args.perturb_start, seed=args.seed)
    if args.json:
        out: dict[str, Any] = {"mode": "setup", **s.describe()}
        if ens is not None:
            out["verify"] = {**ens.to_dict(), "verdict": verdict}
        print(json_text(out))
    else:
        rate = "continuous time" if s.rate_hz is None else f"{s.rate_hz:g} Hz"
        print(
            f"pinadapt design --robot {s.robot.name}: m = {s.robot.m} ({', '.join(s.robot.joint_names)}), "
            f"bound ±{s.bound_deg:g}°, {rate}; design {s.design_kind} (pinadapt.setup, as `pinadapt run`)"
        )
        if s.robot.locked:
            print(f"  locked joints: {', '.join(s.robot.locked)}")
        if s.conditioned is not None:
            rec = s.describe()
            c = s.conditioned.constants.to_dict()
            print("  constants in use (the law in z = D^(1/2) q, as `pinadapt run --mode sampled`): ")
            print("    " + ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in c.items()))
            print(f"  {rec['bound_text']}")
            if s.margins is not None:
                print(f"  {s.margins.text()}")
            print("  the paper's law (51) in joint coordinates (`--conditioning none` in run) would use:")
        print("  constants: " + ", ".join(f"{k}={v}" for k, v in s.constants.to_dict().items()))
        for name, src in s.sources.items():
            print(f"    {name}: {src}")
        for line in s.report.lines():
            print(f"  {line}")
        if ens is not None:
            for line in ens.lines():
                print(line)
            print(f"  {verdict}")
    if args.save is not None:
        if s.conditioned is None:
            raise ConfigError("--save: this set-up has no conditioned design (drop the constant overrides/--design)")
        written = s.make_controller().save(args.save)
        print(
            f"  wrote the controller to {written[0]} (arrays in {written[1]})",
            file=sys.stderr if args.json else sys.stdout,
        )
    _warn(list(s.report.rate_warnings))
    return 0 if ens is None or ens.met_all else 1


def _tube_bounds(args: argparse.Namespace, b_lower: float) -> Any:
    """b̲, b̄, F̄, Q̄ for the rate rule: from --robot (its default trajectory) or from the options."""
    from pinadapt.design.sampled import TubeBounds, tube_bounds

    if args.robot is not None:
        from pinadapt.plant.robot import RobotModel
        from pinadapt.studies.experiment import default_trajectory

        plant = RobotModel.load(args.robot)
        trajectory = default_trajectory(plant)
        if trajectory is None:
            raise MissingOptionError(
                f"--rate with --robot {args.robot}: no default trajectory for {plant.m} joints; "
                "give --b-upper, --f-max and --qdd-max instead"
            )
        return tube_bounds(plant, trajectory)
    missing = [
        flag
        for flag, v in (("--b-upper", args.b_upper), ("--f-max", args.f_max), ("--qdd-max", args.qdd_max))
        if v is None
    ]
    if missing:
        raise MissingOptionError(
            f"--rate needs --robot, or all of --b-upper, --f-max, --qdd-max (missing {', '.join(missing)})"
        )
    return TubeBounds(b_lower=b_lower, b_upper=args.b_upper, f_max=args.f_max, qdd_max=args.qdd_max)


def _warn(warnings: list[str]) -> None:
    for text in warnings:
        print(f"pinadapt: warning: {text}", file=sys.stderr)


def _load(path: str) -> tuple[dict[str, Any], int | None, Any]:
    """Constants, m and bound from a JSON file: flat, {"constants": ...}, or a pinadapt summary.json."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise DesignConstantError(f"--check {path}", f"not UTF-8 text (byte {exc.start})", "a JSON object") from None
    except (json.JSONDecodeError, RecursionError) as exc:
        why = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
        raise DesignConstantError(f"--check {path}", f"invalid JSON ({why})", "a JSON object") from None
    if not isinstance(data, dict):
        raise DesignConstantError(f"--check {path}", type(data).__name__, "a JSON object")
    if isinstance(data.get("params"), dict):  # a summary.json of `pinadapt run`
        constants = data["params"].get("controller", {})
        constants = constants.get("constants") if isinstance(constants, dict) else None
        if not isinstance(constants, dict):
            raise DesignConstantError(
                f"--check {path}", "a summary without params.controller.constants", "a JSON object of constants"
            )
        return dict(constants), data.get("dof"), data.get("bound_deg")
    source = data.get("constants", data)
    if not isinstance(source, dict):
        raise DesignConstantError(f"--check {path}: constants", type(source).__name__, "a JSON object")
    known = {*CHECKED, "k_f", "k_mu", "mu_sign"}
    allowed = known if "constants" in data else {*known, "dof", "bound_deg"}
    unknown = sorted(str(k) for k, v in source.items() if k not in allowed and not _is_note(k, v))
    if unknown:
        raise DesignConstantError(
            f"--check {path}", f"unknown key(s) {', '.join(unknown)}", f"one of {', '.join(sorted(allowed))}"
        )
    values = {k: v for k, v in source.items() if k in known}
    return values, data.get("dof"), data.get("bound_deg")


#: Keys of a --check file that hold text for its reader (e.g. where the constants come from).
NOTE_KEYS = ("source", "note", "notes", "comment", "description")


def _is_note(key: Any, value: Any) -> bool:
    return key in NOTE_KEYS and isinstance(value, str)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_file_values(where: str, values: dict[str, Any], dof: Any, bound: Any) -> int:
    """The checks the options get from argparse, applied to values read from a ``--check`` file; returns m.

    dof: a whole number in [1, MAX_DOF]; bound_deg: a number > 0 or one per joint; every constant a
    finite number (``lambdas``, ``k_f``: or a list of ``dof`` numbers), ``mu_sign`` +1 or -1.
    """
    if isinstance(dof, bool) or not isinstance(dof, int) or not 1 <= dof <= MAX_DOF:
        raise DesignConstantError(f"{where}: dof", dof, f"a whole number in [1, {MAX_DOF}]")
    if bound is not None:
        items = bound if isinstance(bound, list) else [bound]
        if not (len(items) in (1, dof) and all(_is_number(b) and b > 0 for b in items)):
            raise DesignConstantError(f"{where}: bound_deg", bound, f"a number > 0 or a list of {dof} (one per joint)")
    for name, value in values.items():
        if name == "mu_sign":
            if isinstance(value, bool) or value not in (1, -1):
                raise DesignConstantError(f"{where}: mu_sign", value, "+1 or -1")
        elif name in ("lambdas", "k_f") and isinstance(value, list):
            if len(value) != dof or not all(_is_number(v) for v in value):
                need = f"a number or a list of {dof} numbers (one per joint)"
                raise DesignConstantError(f"{where}: {name}", value, need)
        elif not _is_number(value):
            what = "a number or a list of numbers" if name in ("lambdas", "k_f") else "a finite number"
            raise DesignConstantError(f"{where}: {name}", value, what)
    return dof


def _emit(report: DesignReport, as_json: bool, mode: str, sampled: dict[str, Any] | None = None) -> None:
    if as_json:
        extra = {} if sampled is None else {"sampled": sampled}
        print(json_text({"mode": mode, **report.to_dict(), **extra}))
        return
    c = report.constants
    bound = "" if report.bound_deg is None else f", bound ±{_vec(report.bound_deg)}°"
    print(f"pinadapt design{' --check' if mode == 'check' else ''}: m = {report.dof}{bound}")
    for line in report.steps:
        print(f"  {line}")
    print("  constants: " + ", ".join(f"{k}={v}" for k, v in c.to_dict().items()))
    for name, how in report.chosen:
        print(f"    {name}: {how}")
    d = report.deltas
    print(f"  δ_1 = {d.delta_1:.6g}, δ_2 = {d.delta_2:.6g}, δ_3 = {d.delta_3:.6g} by (65a-c)")
    print(f"  guaranteed steady-state bound λ^(1-r)Φ: {_vec(report.guaranteed_bound_deg)}°")
    rows = [(i.label, i.text, f"{i.lhs:.6g}", f"{i.rhs:.6g}", "yes" if i.holds else "NO") for i in report.inequalities]
    head = ("eq.", "condition", "left side", "right side", "holds")
    widths = [max(_width(r[k]) for r in [head, *rows]) for k in range(5)]
    for r in [head, *rows]:
        print("  " + "  ".join(_pad(cell, w) for cell, w in zip(r, widths, strict=True)).rstrip())
    failed = [i.label for i in report.inequalities if not i.holds]
    n = len(report.inequalities)
    print(f"  {n - len(failed)} of {n} conditions hold" + (f"; FAIL: {', '.join(failed)}" if failed else ""))


def _width(text: str) -> int:
    return sum(0 if unicodedata.combining(ch) else 1 for ch in text)


def _pad(text: str, width: int) -> str:
    return text + " " * (width - _width(text))


def _vec(values: Any) -> str:
    vals = [float(v) for v in values]
    return f"{vals[0]:.4g}" if len(set(vals)) == 1 else "[" + ", ".join(f"{v:.4g}" for v in vals) + "]"
