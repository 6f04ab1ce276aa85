"""``pinadapt robot-server``: a simulated torque-controlled arm on 127.0.0.1, stepped in real time.

See :mod:`pinadapt.realtime.server` for what it does and docs/realtime.md for the protocol.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from pinadapt.cli._common import nonnegative_float, positive_float, rate_type, whole_number


def add_parser(sub: Any) -> None:
    """Register ``robot-server`` on the subparsers ``sub``."""
    from pinadapt.realtime.server import SERVER_DEFAULTS

    p = sub.add_parser(
        "robot-server",
        help="a simulated arm behind a real-time UDP interface on 127.0.0.1 (drive it with run --robot-server)",
        description="Step a plant in real time at 1 kHz and serve its state over UDP on 127.0.0.1 only: state out, "
        "torque in, sequence numbers, effort and rate limits, refusal of non-finite torques, and a watchdog that "
        "zeroes the torque when commands stop. Serves until killed (or --once / --timeout). "
        "Protocol: docs/realtime.md.",
    )
    p.add_argument("--robot", default="two_link", help="two_link (default), an example-robot-data name, or PATH.urdf")
    p.add_argument(
        "--config",
        metavar="FILE.toml",
        help="serve the arm of a controller file (`pinadapt design --save`): its robot, joints and rate "
        "(--robot and --rate, when given, must agree with it)",
    )
    p.add_argument(
        "--plant", choices=["pinocchio", "mujoco"], default="pinocchio", help="the simulator (default %(default)s)"
    )
    p.add_argument("--port", type=port_number, required=True, metavar="P", help="UDP port on 127.0.0.1 (0: any free)")
    p.add_argument("--lock", nargs="+", metavar="JOINT", help="joints to lock (default: the robot's gripper)")
    p.add_argument(
        "--rate", type=rate_type, default=SERVER_DEFAULTS["rate_hz"], metavar="HZ", help="tick rate (default 1000)"
    )
    p.add_argument(
        "--watchdog-ms",
        type=positive_float,
        default=SERVER_DEFAULTS["watchdog_s"] * 1e3,
        metavar="MS",
        help="zero the torque after this long without a valid command (default %(default)g ms)",
    )
    p.add_argument(
        "--rate-limit-factor",
        type=positive_float,
        default=SERVER_DEFAULTS["rate_limit_factor_per_s"],
        metavar="F",
        help="torque rate limit = F x effort limit per second (default %(default)g)",
    )
    p.add_argument(
        "--no-limits",
        action="store_true",
        help="apply the torque as commanded (no effort or rate limit): the unlimited arm of `run --no-actuator-limits`",
    )
    p.add_argument(
        "--position-margin-deg",
        type=nonnegative_float,
        default=0.0,
        metavar="DEG",
        help="position reflex: stop the arm when a joint comes within DEG of its URDF position limits "
        "(default %(default)g: at the limits)",
    )
    p.add_argument(
        "--no-position-reflex", action="store_true", help="do not stop the arm at the joints' position limits"
    )
    p.add_argument(
        "--velocity-factor",
        type=positive_float,
        default=1.0,
        metavar="F",
        help="velocity reflex: stop the arm when a joint moves faster than F x its URDF velocity limit "
        "(default %(default)g)",
    )
    p.add_argument(
        "--no-velocity-reflex", action="store_true", help="do not stop the arm at the joints' velocity limits"
    )
    p.add_argument("--once", action="store_true", help="exit after the first session ends (BYE or watchdog)")
    p.add_argument("--timeout", type=positive_float, metavar="S", help="exit after S seconds of serving")
    p.add_argument(
        "--json",
        action="store_true",
        help="print the server's summary at exit (settings, reflexes, the counters of its last 64 sessions)",
    )
    p.set_defaults(handler=robot_server_command)


def port_number(text: str) -> int:
    """argparse type: a UDP port, 0-65535 (0: the OS picks a free one)."""
    value = whole_number(text, 0)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"expected a port 0-65535, got {text!r}")
    return value


def fraction_type(text: str) -> float:
    """argparse type: a number in (0, 1]."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a fraction in (0, 1], got {text!r}") from None
    if not (math.isfinite(value) and 0.0 < value <= 1.0):
        raise argparse.ArgumentTypeError(f"expected a fraction in (0, 1], got {text!r}")
    return value


def degrees_or_off(text: str) -> float:
    """argparse type: an angle in (0, 3600] deg, or ``off`` (returned as 0.0)."""
    if text.strip().lower() == "off":
        return 0.0
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an angle in deg or 'off', got {text!r}") from None
    if not 0.0 < value <= 3600.0:
        raise argparse.ArgumentTypeError(f"expected an angle in (0, 3600] deg or 'off', got {text!r}")
    return value


def robot_server_command(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from pinadapt.plant.robot import RobotModel
    from pinadapt.realtime.reflexes import JointReflexes
    from pinadapt.realtime.server import RobotServer, TorqueLimits, plant_stepper, write_summary
    from pinadapt.trajectories.robot_defaults import default_setup

    if args.config is not None:  # the arm and rate the saved controller was designed for
        from pinadapt.deploy.files import read_controller
        from pinadapt.errors import ConfigError

        _, saved = read_controller(args.config)
        name = saved["info"].get("robot")
        if not name:
            raise ConfigError(f"--config {args.config}: the file names no robot")
        if args.robot not in ("two_link", name):
            raise ConfigError(f"--robot {args.robot}: {args.config} was designed for {name}")
        args.robot = name
        file_rate = 1.0 / saved["sample_time"]
        if abs(args.rate - file_rate) > 1e-9 * file_rate and args.rate != 1000.0:
            raise ConfigError(f"--rate {args.rate:g}: {args.config} runs at {file_rate:g} Hz")
        args.rate = file_rate
    robot = RobotModel.load(args.robot, lock=args.lock)
    if args.config is not None and list(robot.joint_names) != list(saved["joint_names"]):
        raise ConfigError(f"--config {args.config}: its joints are not {args.robot}'s {list(robot.joint_names)}")
    T = 1.0 / args.rate
    substeps = 4
    limits = (  # a joint without a positive, finite effort limit is refused here, before anything runs
        TorqueLimits(np.full(robot.m, np.inf), np.full(robot.m, np.inf), T)
        if args.no_limits
        else TorqueLimits.from_effort(robot.effort_limit, T, args.rate_limit_factor, robot.joint_names)
    )
    reflexes = JointReflexes.from_model(
        robot,
        position=not args.no_position_reflex,
        margin_rad=math.radians(args.position_margin_deg),
        velocity_factor=None if args.no_velocity_reflex else args.velocity_factor,
    )
    stepper, what = plant_stepper(robot, args.plant, T, substeps)
    q_default = default_setup(robot).q0
    stepper(q_default.copy(), 0.0 * q_default, 0.0 * q_default, 0.0)  # compile/load the RK4 kernels now
    server = RobotServer(
        stepper,
        robot.m,
        q_default,
        limits,
        port=args.port,
        rate_hz=args.rate,
        watchdog_s=args.watchdog_ms / 1e3,
        reflexes=reflexes,
        description={"robot": robot.name, "dof": robot.m, "joint_names": list(robot.joint_names), "plant": what},
    )
    summary = server.serve(once=args.once, timeout_s=args.timeout)
    if args.json:
        write_summary(summary, sys.stdout)
    return 0
