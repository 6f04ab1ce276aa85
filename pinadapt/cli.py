"""The ``pinadapt`` command: a thin layer over the library's keyword-only functions.

``main(argv) -> int`` never raises for bad input: it prints one line
``pinadapt: error: ...`` on stderr and returns 2. Exit codes: 0 success (and,
for ``run``, spec met), 1 the run finished but the spec was not met, 2 bad
input or a failure to set the run up.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from pinadapt.errors import PinadaptError
from pinadapt.experiment import RUN_DEFAULTS

PROG = "pinadapt"


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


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


def get_argument_parser() -> argparse.ArgumentParser:
    """The parser of the ``pinadapt`` command (for docs and tests)."""
    parser = _Parser(prog=PROG, description="Robust adaptive control of robot arms with unknown dynamics.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    run = sub.add_parser("run", help="simulate the controller on an arm and check the error bound")
    run.add_argument("--robot", default="two_link", help="two_link (default), an example-robot-data name, or PATH.urdf")
    run.add_argument(
        "--bound",
        type=_positive_float,
        default=1.0,
        metavar="DEG",
        help="steady-state bound |e_i| <= DEG; 1 and 0.5 are the paper's cases (default 1)",
    )
    run.add_argument("--mode", choices=["continuous", "sampled"], default=RUN_DEFAULTS["mode"])
    run.add_argument(
        "--rate",
        type=_positive_float,
        default=RUN_DEFAULTS["rate_hz"],
        metavar="HZ",
        help=f"control rate in sampled mode (default {RUN_DEFAULTS['rate_hz']:g})",
    )
    run.add_argument("--t-final", type=_positive_float, default=RUN_DEFAULTS["t_final"], metavar="S")
    run.add_argument(
        "--window",
        type=_float,
        nargs=2,
        metavar=("T0", "T1"),
        help="steady-state window [s] (default: the second half of the run)",
    )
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
    grp = run.add_argument_group("design constants (override the paper's values)")
    grp.add_argument("--b-lower", type=_positive_float, metavar="B")
    grp.add_argument("--psi-f", type=_float, metavar="F")
    grp.add_argument("--psi-mu", type=_float, metavar="M")
    grp.add_argument("--delta-mu", type=_float, metavar="D")
    grp.add_argument("--Delta", type=_float, metavar="D")
    grp.add_argument("--phi", type=_float, metavar="PHI")
    grp.add_argument("--lambda", dest="lam", type=_float, metavar="L")
    grp.add_argument("--k-s", type=_float, metavar="K")
    grp.add_argument("--sigma-v", type=_float, metavar="S")
    grp.add_argument("--sigma-f", type=_float, metavar="S")
    grp.add_argument("--sigma-mu", type=_float, metavar="S")
    grp.add_argument("--k-f", type=_float, metavar="K")
    grp.add_argument("--k-mu", type=_float, metavar="K")
    return parser


def _cmd_run(args: argparse.Namespace) -> int:
    from pinadapt.experiment import run_tracking, write_outputs
    from pinadapt.scenarios import PAPER_CASES, paper_constants

    overrides = {field: getattr(args, opt) for opt, field in CONSTANT_OPTIONS.items() if getattr(args, opt) is not None}
    bound = float(args.bound)
    base = paper_constants(bound if bound in PAPER_CASES else 1.0)
    window = tuple(args.window) if args.window else None
    run = run_tracking(
        robot=args.robot,
        bound_deg=bound,
        constants=base,
        overrides=overrides,
        mu_kind=args.mu_network,
        t_final=args.t_final,
        window=window,
        mode=args.mode,
        rate_hz=args.rate,
        lock=args.lock,
    )
    write_outputs(run, args.out, figures=not args.no_figures)
    s = run.summary
    if args.json:
        print(json.dumps(s, indent=2, default=str))
    else:
        _print_report(s, args.out)
    return 0 if s["met"] else 1


def _print_report(s: dict[str, Any], out: str) -> None:
    p = s["params"]
    c = p["controller"]["constants"]
    sim = p["simulation"]
    print(f"pinadapt run: robot {s['robot']} ({s['dof']} joints: {', '.join(s['joint_names'] or [])})")
    print("  design constants: " + ", ".join(f"{k}={v}" for k, v in c.items()))
    print(f"  guaranteed steady-state bound λ^(1-r)Φ: {_fmt(p['guaranteed_bound_deg'])} deg")
    nets = p["controller"]["networks"]
    print(
        f"  networks: f̂ {nets['f']['nodes']} nodes on x; μ̂ {nets['mu']['kind']} "
        f"({nets['mu']['weights']} weights); weights start at zero"
    )
    if sim["mode"] == "continuous":
        solver = sim["solver"]
        print(
            f"  simulation: continuous, solve_ivp {solver['method']} rtol={solver['rtol']} atol={solver['atol']} "
            f"max_step={solver['max_step_s']} s, {sim['nfev']} evaluations; seed: none (deterministic)"
        )
    else:
        print(
            f"  simulation: sampled at {sim['rate_hz']:g} Hz (zero-order hold), plant RK4 with "
            f"{sim['plant_integrator']['substeps']} substeps; seed: none (deterministic)"
        )
    print(f"  steady-state window: {s['window_s'][0]:g}-{s['window_s'][1]:g} s, bound ±{_fmt(s['bound_deg'])} deg")
    print(f"  max |e| in window: {_fmt(s['max_abs_error_deg'])} deg  ->  spec {'MET' if s['met'] else 'NOT met'}")
    if s["reason"]:
        print(f"  reason: {s['reason']}")
    print(f"  peak |τ|: {_fmt(s['peak_torque_Nm'], 1)} N·m, RMS τ: {_fmt(s['rms_torque_Nm'], 1)} N·m")
    last = s["adaptation_last_active_s"]
    print(
        f"  adaptation (S_Φ > 0) last active at t = {last:.3g} s; ρ final {s['rho_final']:.3g}, "
        f"{s['rho_switches_in_window']} switches of ρ in the window (in the dead zone, where ρ has no effect)"
    )
    print(f"  simulated {s['sim_time_s']:.3g} s in {s['wall_time_s']:.3g} s wall")
    print(f"  wrote {out}/summary.json, timeseries.npz and figures")


def _fmt(values: Any, digits: int = 3) -> str:
    if values is None:
        return "n/a"
    return "[" + ", ".join("n/a" if v is None else f"{v:.{digits}f}" for v in values) + "]"


COMMANDS = {"run": _cmd_run}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0, 1 or 2, see the module docstring)."""
    parser = get_argument_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return COMMANDS[args.command](args)
    except PinadaptError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{PROG}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: one line, unless debugging
        if os.environ.get("PINADAPT_DEBUG"):
            raise
        print(
            f"{PROG}: internal error: {type(exc).__name__}: {exc} (set PINADAPT_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return 1


def main_entry() -> None:
    """Console-script entry point."""
    sys.exit(main())
