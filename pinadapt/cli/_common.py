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
    lines += [f"  MuJoCo model: {note}" for note in e.get("loading_notes") or []]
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
    "'gripper' or 'finger': Panda's panda_finger_joint1/2, Z1's jointGripper; UR5 and two_link have none; an "
    "MJCF: also every joint a fixed tendon couples with one); '--lock none' keeps them all"
)


def add_lock_option(p: Any) -> None:
    """Add the shared --lock option to the parser ``p``."""
    p.add_argument("--lock", nargs="+", metavar="JOINT", action=_LockAction, help=LOCK_HELP)


def _bounded_nonneg(high: float, unit: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        value = nonnegative_float(text)
        if value > high:
            raise argparse.ArgumentTypeError(f"expected a number in [0, {high:g}] {unit}, got {text!r}")
        return value

    return parse


def add_sensing_options(p: Any) -> None:
    """The loop's sensing (pinadapt.control.sensing): on by default, each part set by name, all removed by one flag."""
    from pinadapt.control.sensing import SENSING_DEFAULTS

    g = p.add_argument_group(
        "sensing (sampled mode; default: what a real torque loop has; every output prints the sensing in use)"
    )
    g.add_argument(
        "--ideal-sensing",
        action="store_true",
        help="the exact state with no latency (the ideal loop, for reference): removes the delay, the encoder, the "
        "noise and the velocity filter",
    )
    g.add_argument(
        "--delay",
        type=lambda t: whole_number(t, 0, 1000),
        default=None,
        metavar="N",
        help="samples between reading the state and the torque taking effect "
        f"(default {SENSING_DEFAULTS['delay_samples']})",
    )
    g.add_argument(
        "--encoder-bits",
        type=lambda t: whole_number(t, 8, 40),
        default=None,
        metavar="B",
        help="joint angles quantised to 2π/2^B rad (default 18 bits: 2.40e-5 rad)",
    )
    g.add_argument(
        "--noise-q",
        type=_bounded_nonneg(0.1, "rad"),
        default=None,
        metavar="RAD",
        help=f"white Gaussian noise on the angle before quantisation (default {SENSING_DEFAULTS['noise_q_rad']:g} rad)",
    )
    g.add_argument(
        "--velocity-filter",
        type=_bounded_nonneg(1e5, "Hz"),
        default=None,
        metavar="HZ",
        help="cut-off of the controller's low-pass on the finite-difference velocity (default "
        f"{SENSING_DEFAULTS['velocity_filter_hz']:g} Hz; 0: unfiltered)",
    )


def sensing_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~pinadapt.control.sensing.Sensing` the options ask for.

    Raises:
        ConfigError: --ideal-sensing together with an option that sets a part of the sensing.
    """
    import math as _math

    from pinadapt.control.sensing import SENSING_DEFAULTS, Sensing

    parts = {
        "--encoder-bits": args.encoder_bits,
        "--noise-q": args.noise_q,
        "--velocity-filter": args.velocity_filter,
    }
    if args.ideal_sensing:
        given = [k for k, v in parts.items() if v is not None]
        if given:
            raise ConfigError(f"--ideal-sensing removes the sensing model: drop {', '.join(given)} (or drop it)")
        return Sensing.exact(0 if args.delay is None else args.delay)
    return Sensing(
        SENSING_DEFAULTS["delay_samples"] if args.delay is None else args.delay,
        SENSING_DEFAULTS["encoder_rad"] if args.encoder_bits is None else 2.0 * _math.pi / 2**args.encoder_bits,
        SENSING_DEFAULTS["noise_q_rad"] if args.noise_q is None else args.noise_q,
        SENSING_DEFAULTS["velocity_filter_hz"] if args.velocity_filter is None else args.velocity_filter,
    )


def add_perturbation_options(p: Any) -> None:
    """--payload, --viscous, --coulomb, --step-torque/--step-at: how the simulated arm differs from the model."""
    g = p.add_argument_group("perturbation (the simulated arm only; the design and the controller keep the model)")
    g.add_argument(
        "--payload", type=_bounded_nonneg(1e4, "kg"), default=None, metavar="KG", help="a point mass at the tool [kg]"
    )
    g.add_argument(
        "--viscous",
        type=_bounded_nonneg(10.0, "× effort per rad/s"),
        default=None,
        metavar="F",
        help="viscous joint friction: F × each joint's effort limit per rad/s (e.g. 0.01)",
    )
    g.add_argument(
        "--coulomb",
        type=_bounded_nonneg(1.0, "× effort"),
        default=None,
        metavar="F",
        help="Coulomb joint friction: F × each joint's effort limit (e.g. 0.02), smoothed over 0.01 rad/s",
    )
    g.add_argument(
        "--step-torque",
        type=_bounded_nonneg(1.0, "× effort"),
        default=None,
        metavar="F",
        help="a constant torque of F × effort on every joint from --step-at S seconds",
    )
    g.add_argument(
        "--step-at", type=_bounded_nonneg(MAX_T_FINAL_S, "s"), default=None, metavar="S", help="when the step starts"
    )


def perturbation_from_args(args: argparse.Namespace, effort: Any) -> Any:
    """The :class:`~pinadapt.plant.perturbation.Perturbation` of the options (None: none), ``effort`` [N·m] per joint.

    Raises:
        ConfigError: --step-torque and --step-at not given together, or a fraction of an unlimited effort.
    """
    import numpy as np

    from pinadapt.plant.perturbation import Payload, Perturbation, StepDisturbance

    if (args.step_torque is None) != (args.step_at is None):
        raise ConfigError("--step-torque F and --step-at S go together (a torque of F × effort from S seconds)")
    fractions = {"--viscous": args.viscous, "--coulomb": args.coulomb, "--step-torque": args.step_torque}
    if all(v is None for v in fractions.values()) and args.payload is None:
        return None
    E = np.asarray(effort, dtype=np.float64)
    if any(v for v in fractions.values()) and not np.all(np.isfinite(E)):
        raise ConfigError("--viscous/--coulomb/--step-torque are fractions of the effort limits; a joint has none")
    return Perturbation(
        payload=None if args.payload is None else Payload(args.payload),
        friction_Nms_rad=None if args.viscous is None else tuple((args.viscous * E).tolist()),
        coulomb_Nm=None if args.coulomb is None else tuple((args.coulomb * E).tolist()),
        step=None
        if args.step_torque is None
        else StepDisturbance(args.step_at, tuple((args.step_torque * E).tolist())),
    )
