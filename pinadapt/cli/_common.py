"""What every subcommand shares: the one-line-error parser and the argparse number types.

A usage error is one line ``pinadapt: error: ...`` and exit code 2 (see
:mod:`pinadapt.cli.main` for all exit codes).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any, NoReturn

from pinadapt._validate import BOUND_RANGE_DEG, RATE_RANGE_HZ
from pinadapt.errors import ConfigError

PROG = "pinadapt"


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


def check_continuous_mode(args: argparse.Namespace) -> None:
    """--mode continuous: no --rate (it has none), and the limits removed by name (it has no actuator model).

    Raises:
        ConfigError: --rate given, or --no-actuator-limits missing.
    """
    if args.mode != "continuous":
        return
    if args.rate is not None:
        raise ConfigError(f"--rate {args.rate:g} applies to the sampled loop; --mode continuous has no rate")
    if not args.no_actuator_limits:
        raise ConfigError(
            "--mode continuous is the paper's idealised arm, without actuators: add --no-actuator-limits to say "
            "so, or drop --mode for the default sampled loop behind the effort and torque-rate limits"
        )


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


#: Sane ranges of the numbers the subcommands take, checked by argparse before any work
#: (a value outside is a usage error, exit 2). A duration of a day, a loop at 1 MHz
#: and a joint swing of a full turn are far beyond any use of pinadapt.
MAX_T_FINAL_S = 86400.0
MIN_RATE_HZ, MAX_RATE_HZ = RATE_RANGE_HZ  # the library's (pinadapt.setup)
MIN_BOUND_DEG, MAX_BOUND_DEG = BOUND_RANGE_DEG
MAX_AMPLITUDE_DEG = 360.0
MAX_FREQUENCY_HZ = 1e3
#: The largest ``design --dof`` (its procedure allocates O(m²) per sample: 1e9 asked for 7.45 GiB).
MAX_DOF = 100
#: The largest ``sweep --n`` (rows of one sweep file).
MAX_SWEEP_RUNS = 1_000_000
#: The largest ``bounds --samples`` (1e6 take ~10 s on the two-link arm, 1e7 minutes on a 7-joint one),
#: ``--refine-starts`` (each a local search) and ``--fit-samples``/``--held-out-samples`` (the fit's
#: matrix is samples × weights floats: 1e5 × 600 is 0.5 GB).
MAX_BOUNDS_SAMPLES = 10_000_000
MAX_REFINE_STARTS = 1_000
MAX_FIT_SAMPLES = 100_000
MAX_HELD_OUT_SAMPLES = 1_000_000


def bounded_float(high: float, unit: str) -> Callable[[str], float]:
    """argparse type: a finite number in (0, ``high``] (``unit`` names the quantity in the message)."""

    def parse(text: str) -> float:
        value = positive_float(text)
        if value > high:
            raise argparse.ArgumentTypeError(f"expected a number in (0, {high:g}] {unit}, got {text!r}")
        return value

    return parse


def ranged_float(low: float, high: float, unit: str) -> Callable[[str], float]:
    """argparse type: a finite number in [``low``, ``high``] (``unit`` names the quantity in the message)."""

    def parse(text: str) -> float:
        value = positive_float(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected a number in [{low:g}, {high:g}] {unit}, got {text!r}")
        return value

    return parse


t_final_type = bounded_float(MAX_T_FINAL_S, "s")
rate_type = ranged_float(MIN_RATE_HZ, MAX_RATE_HZ, "Hz")
bound_type = ranged_float(MIN_BOUND_DEG, MAX_BOUND_DEG, "deg")


def whole_number(text: str, least: int = 1, most: int | None = None) -> int:
    """argparse type: an int >= ``least`` (default 1)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, got {text!r}")
    if most is not None and value > most:
        raise argparse.ArgumentTypeError(f"expected a whole number in [{least}, {most}], got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def add_plant_arguments(parser: argparse.ArgumentParser) -> None:
    """--plant and MuJoCo's realism knobs (:class:`~pinadapt.plant.engines.PlantChoice`): run, rates, sweep, compare."""
    g = parser.add_argument_group("physics engine (the plant; the design always uses the robot's own model)")
    g.add_argument(
        "--plant",
        choices=["pinocchio", "mujoco"],
        default="pinocchio",
        help="engine that simulates the arm (default pinocchio; mujoco needs pip install 'pinadapt[mujoco]')",
    )
    for flag, unit, what in (
        ("--armature", "KGM2", "rotor inertia added to M's diagonal [kg·m²]"),
        ("--damping", "NMS_RAD", "viscous joint damping [N·m·s/rad]"),
        ("--friction-loss", "NM", "Coulomb joint friction (MuJoCo frictionloss) [N·m]"),
    ):
        g.add_argument(
            flag,
            type=nonnegative_float,
            nargs="+",
            metavar=unit,
            help=f"MuJoCo only: {what}, one value or one per joint (default 0: a model-mismatch experiment when set)",
        )
    g.add_argument(
        "--integrator",
        choices=["rk4", "implicitfast", "implicit", "euler"],
        default="rk4",
        help="MuJoCo's integrator (default rk4, the Pinocchio plant's; step = the hold interval / --substeps)",
    )
    g.add_argument(
        "--mjcf-actuators",
        choices=["refuse", "replace"],
        default="refuse",
        help="an MJCF's position/velocity servos: refuse them (default) or replace every actuator by a torque motor",
    )


def plant_choice(args: argparse.Namespace) -> Any:
    """The :class:`~pinadapt.plant.engines.PlantChoice` of :func:`add_plant_arguments`' options."""
    from pinadapt.plant.engines import PlantChoice, knob_values

    return PlantChoice(
        kind=args.plant,
        armature=knob_values(args.armature),
        damping=knob_values(args.damping),
        friction_loss=knob_values(args.friction_loss),
        integrator=args.integrator,
        mjcf_actuators=args.mjcf_actuators,
    )


def check_run_inputs(args: argparse.Namespace, robot: Any, choice: Any) -> None:
    """What ``run`` can check on the loaded robot before the design (which takes minutes on a big arm).

    * MuJoCo's realism knobs: one value or one per joint (``--armature``, ``--damping``, ``--friction-loss``).
    * The effort limits the run's drive needs (the default sampled loop behind the effort and
      torque-rate limits, ``--rate-limit``, or ``--saturate``): finite and > 0 on every joint. A
      URDF's ``effort="0"`` or an MJCF joint whose actuators have no ctrl/force range has none.

    Raises:
        ConfigError: a knob list of the wrong length, or joints without an effort limit (named,
            with the options that run without one).
    """
    import numpy as np

    if choice.kind == "mujoco":
        for flag, value in (
            ("--armature", choice.armature),
            ("--damping", choice.damping),
            ("--friction-loss", choice.friction_loss),
        ):
            n = 1 if value is None or np.ndim(value) == 0 else len(value)
            if n not in (1, robot.m):
                raise ConfigError(f"{flag}: {n} values for a {robot.m}-joint arm: give one value or {robot.m}")
    saturate = bool(getattr(args, "saturate", False))
    drive = not args.no_actuator_limits and args.mode == "sampled" and args.robot_server is None
    if not (drive or saturate):
        return
    effort = np.asarray(getattr(robot, "effort_limit", np.full(robot.m, np.nan)), dtype=np.float64)
    bad = ~(np.isfinite(effort) & (effort > 0))
    if not np.any(bad):
        return
    names = [str(n) for n, b in zip(robot.joint_names, bad, strict=True) if b]
    where = (
        "an MJCF actuator ctrlrange/forcerange or joint actuatorfrcrange"
        if is_mjcf_robot(robot)
        else 'a URDF <limit effort="..."> > 0'
    )
    use = "drop --saturate" if saturate and not drive else "run with --no-actuator-limits (the paper's unlimited arm)"
    raise ConfigError(
        f"joint(s) {', '.join(names)} of robot {robot.name!r} have no effort limit (finite, > 0), which the "
        f"actuator limits need: give one ({where}), or {use}"
    )


def is_mjcf_robot(robot: Any) -> bool:
    """True for a robot loaded from an MJCF file (MuJoCo's own model)."""
    return str(getattr(robot, "source", "")).startswith("MJCF")


def plant_lines(s: dict[str, Any]) -> list[str]:
    """Report lines: which engine ran the plant, with every setting, and the model-mismatch label."""
    e = s.get("plant_engine") or {}
    if e.get("plant") != "mujoco":
        return [f"  plant: {e.get('engine', 'Pinocchio (ABA)')} {e.get('version') or ''}".rstrip()]
    r = e["realism"]
    stepping = (
        f"integrator {e['integrator']}, timestep {e['timestep_s']:g} s ({e['substeps']} steps per hold interval)"
        if e.get("timestep_s") is not None
        else str(e["integrator"])
    )
    lines = [
        f"  plant: MuJoCo {e['version']}, {stepping}; armature {_short(r['armature_kgm2'])} kg·m², damping "
        f"{_short(r['damping_Nms_rad'])} N·m·s/rad, friction loss {_short(r['friction_loss_Nm'])} N·m; "
        f"removed URDF/MJCF force clips on {len(e['removed_force_clips_Nm'])} joints (pinadapt applies limits)"
    ]
    if s.get("model_mismatch"):
        lines.append(f"  {s['model_mismatch']}")
    return lines


def _short(values: list[float]) -> str:
    return f"{values[0]:g}" if len(set(values)) == 1 else "[" + ", ".join(f"{v:g}" for v in values) + "]"


class _LockAction(argparse.Action):
    """--lock JOINT ... ; ``--lock none`` keeps every joint (stored as [])."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option_string: Any = None) -> None:
        names = list(values)
        if [n.lower() for n in names] == ["none"]:
            names = []
        elif any(n.lower() == "none" for n in names):
            parser.error(f"--lock: 'none' cannot be combined with joint names, got {' '.join(names)}")
        setattr(namespace, self.dest, names)


LOCK_HELP = (
    "joints to lock at their reference position; default: every gripper/finger joint (a name containing "
    "'gripper' or 'finger': Panda's panda_finger_joint1/2, Z1's jointGripper; UR5 and two_link have none); "
    "'--lock none' keeps them all"
)


def add_lock_option(p: Any) -> None:
    """Add the shared --lock option to the parser ``p``."""
    p.add_argument("--lock", nargs="+", metavar="JOINT", action=_LockAction, help=LOCK_HELP)
