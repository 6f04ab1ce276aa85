"""``pinadapt compare``: every controller on the same arm, nominal and perturbed, side by side."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from pinadapt._atomic import atomic_write_text, json_text
from pinadapt.cli._common import (
    add_lock_option,
    add_plant_arguments,
    bound_type,
    check_continuous_mode,
    finite_float,
    plant_choice,
    positive_float,
    rate_type,
    t_final_type,
)
from pinadapt.cli._common import nonnegative_float as _nonneg_float
from pinadapt.studies.experiment import RUN_DEFAULTS

OUTPUT_FILES = ("compare_error.png", "ce_vs_51.png", "compare.md", "compare.json")


def add_parser(sub: Any) -> None:
    """Register ``compare`` on the subparsers ``sub``."""
    from pinadapt.studies.compare_setup import CONTROLLER_KEYS, DEFAULT_GAMMA

    p = sub.add_parser("compare", help="run the paper's law and the baselines side by side, nominal and perturbed")
    p.add_argument("--robot", default="two_link", help="two_link (default), an example-robot-data name, or PATH.urdf")
    p.add_argument("--bound", type=bound_type, default=1.0, metavar="DEG", help="spec |e_i| <= DEG (default 1)")
    p.add_argument(
        "--mode",
        choices=["continuous", "sampled"],
        default="sampled",
        help="default sampled (ZOH at --rate, every law behind the same actuator limits); continuous: the paper's "
        "idealised loop, which has no actuator model and so needs --no-actuator-limits",
    )
    p.add_argument("--rate", type=rate_type, default=None, metavar="HZ", help="sampled mode (default 1000)")
    p.add_argument(
        "--no-actuator-limits",
        action="store_true",
        help="the unlimited arm for every law (every output says so); by default the URDF's effort limits and "
        "10 × effort per second",
    )
    p.add_argument("--no-rate-rule", action="store_true", help="sampled mode: keep the constants as given")
    p.add_argument("--t-final", type=t_final_type, default=RUN_DEFAULTS["t_final"], metavar="S")
    p.add_argument("--window", type=finite_float, nargs=2, metavar=("T0", "T1"), help="default: second half")
    p.add_argument(
        "--controllers",
        nargs="+",
        choices=CONTROLLER_KEYS,
        default=list(CONTROLLER_KEYS),
        metavar="NAME",
        help="which controllers (default all: " + ", ".join(CONTROLLER_KEYS) + ")",
    )
    p.add_argument("--gamma", type=positive_float, default=DEFAULT_GAMMA, help="Slotine-Li Γ = γI (default 1)")
    p.add_argument("--payload-fraction", type=_nonneg_float, metavar="F", help="payload / last link mass (0.3)")
    p.add_argument("--friction", type=_nonneg_float, metavar="D", help="viscous friction, every joint [N·m·s/rad]")
    p.add_argument("--step-torque", type=finite_float, metavar="NM", help="step disturbance, every joint [N·m]")
    p.add_argument("--step-time", type=_nonneg_float, metavar="S", help="time of the step [s]")
    p.add_argument("--input-limit", type=positive_float, metavar="NM", help="|u| that counts as blown up")
    p.add_argument("--no-demo", action="store_true", help="skip the (50)-vs-(51) demonstration")
    add_lock_option(p)
    p.add_argument(
        "--out", default="pinadapt-compare", metavar="DIR", help="output directory (default ./pinadapt-compare)"
    )
    p.add_argument("--json", action="store_true", help="print compare.json to stdout instead of the tables")
    add_plant_arguments(p)
    p.set_defaults(handler=compare_command)


def compare_command(args: argparse.Namespace) -> int:
    from pinadapt.studies.compare import compare_controllers
    from pinadapt.studies.compare_report import markdown, to_json

    check_continuous_mode(args)
    out = _writable_dir(args.out)  # fail before the runs, not after them
    cmp = compare_controllers(
        robot=args.robot,
        bound_deg=float(args.bound),
        controllers=tuple(dict.fromkeys(args.controllers)),
        mode=args.mode,
        rate_hz=1000.0 if args.rate is None else args.rate,
        actuators=False if args.no_actuator_limits else None,
        rate_rule=not args.no_rate_rule,
        t_final=args.t_final,
        window=tuple(args.window) if args.window else None,
        gamma=args.gamma,
        payload_fraction=args.payload_fraction,
        friction=args.friction,
        step_torque=args.step_torque,
        step_time=args.step_time,
        input_limit=args.input_limit,
        demo=not args.no_demo,
        lock=args.lock,
        plant=plant_choice(args),
    )
    data = to_json(cmp)
    text = markdown(cmp)
    write_outputs(cmp, out, data, text)
    if args.json:
        print(json_text(data))
    else:
        print(text, end="")
        print(f"wrote {out}/compare.md, compare.json, compare_error.png" + (", ce_vs_51.png" if cmp.demo else ""))
    return 0


def write_outputs(cmp: Any, out: Path, data: dict[str, Any], text: str) -> list[Path]:
    """The figures, compare.md and compare.json (last), each under a temporary name renamed when complete."""
    from pinadapt.studies.compare_report import ce_figure, error_figure

    written = [error_figure(cmp, out / "compare_error.png")]
    if cmp.demo:
        written.append(ce_figure(cmp, out / "ce_vs_51.png"))
    for name, content in (("compare.md", text), ("compare.json", json_text(data) + "\n")):
        written.append(atomic_write_text(out / name, content))
    return written


def _writable_dir(text: str) -> Path:
    """--out: make the directory (and parents) now, and check that it can be written."""
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(20, "--out is not a directory", str(path))
    path.mkdir(parents=True, exist_ok=True)
    if not os.access(path, os.W_OK | os.X_OK):
        raise PermissionError(13, "--out directory is not writable", str(path))
    return path
