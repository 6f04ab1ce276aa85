"""One tracking experiment end to end: robot → constants → controller → simulation → summary.

:func:`run_tracking` is the library function behind ``pinadapt run``; it
writes nothing. :func:`write_outputs` writes a run's files (summary.json,
timeseries.npz, figures) into a directory.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from pinadapt._atomic import atomic_write_text, json_text
from pinadapt._validate import as_array, positive
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import Networks
from pinadapt.design.auto import choose_design
from pinadapt.design.placement import DEFAULTS as PLACEMENT_DEFAULTS
from pinadapt.design.placement import default_networks, resolved_defaults
from pinadapt.errors import DesignConstantError, RobotModelError
from pinadapt.plant.engines import PlantChoice, load_robot
from pinadapt.plant.robot import RobotModel
from pinadapt.sim.arm_report import STATE_LAYOUT, joint_table, region_report, torque_report
from pinadapt.sim.result import SimulationResult
from pinadapt.sim.simulate import check_sample_count, simulate
from pinadapt.sim.summary import summarize
from pinadapt.trajectories.base import Trajectory
from pinadapt.trajectories.limits import JointLimits, check_trajectory
from pinadapt.trajectories.robot_defaults import RobotSetup, default_setup

if TYPE_CHECKING:
    from pinadapt.design.setup import SetupReport
    from pinadapt.plant.perturbation import Perturbation
    from pinadapt.sim.guard import RunGuard

#: Solver settings of ``pinadapt run`` (printed with every result). ``t_final`` is the paper arm's;
#: run_tracking and rate_sweep take each robot's (:func:`~pinadapt.trajectories.robot_defaults.default_setup`).
RUN_DEFAULTS: dict[str, Any] = {
    "t_final": 2.0,
    "mode": "continuous",
    "rate_hz": 5000.0,
    "substeps": 4,
    "method": "RK45",
    "rtol": 1e-6,
    "atol": 1e-8,
    "max_step": 1e-3,
    "output_dt": 1e-3,
}


def default_trajectory(plant: RobotModel) -> Trajectory:
    """The default y_d(t) of a robot (:func:`~pinadapt.trajectories.robot_defaults.default_setup`).

    The paper's (87) for the shipped two-link arm; sinusoids about a home pose
    for any other arm. :func:`run_tracking`, ``pinadapt run --design auto``,
    ``pinadapt bounds`` (for ψ_f, ψ_μ) and ``pinadapt rates`` take it from here.
    """
    return default_setup(plant).trajectory


def check_window(window: tuple[float, float], t_final: float) -> None:
    """Refuse, before the run, a steady-state window that is reversed or ends after t_final.

    Raises:
        DesignConstantError: unless 0 <= t0 < t1 <= t_final (all finite) [s].
    """
    try:
        t0, t1 = (float(v) for v in window)
    except (TypeError, ValueError):
        raise DesignConstantError("window", window, "two numbers (t0, t1) [s]") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1 <= t_final * (1.0 + 1e-12)):
        raise DesignConstantError("window", [t0, t1], f"0 <= t0 < t1 <= t_final = {t_final:g} s")


@dataclass
class TrackingRun:
    """A finished experiment: the plant, the controller, the time series and the summary."""

    robot: RobotModel
    controller: RobustAdaptiveController
    trajectory: Trajectory
    result: SimulationResult
    summary: dict[str, Any]


def run_tracking(
    *,
    robot: str | RobotModel = "two_link",
    bound_deg: float = 1.0,
    constants: DesignConstants | None = None,
    overrides: dict[str, Any] | None = None,
    trajectory: Trajectory | None = None,
    networks: Networks | None = None,
    mu_kind: str = PLACEMENT_DEFAULTS["mu_kind"],
    t_final: float | None = None,
    window: tuple[float, float] | None = None,
    mode: str = RUN_DEFAULTS["mode"],
    rate_hz: float = RUN_DEFAULTS["rate_hz"],
    substeps: int = RUN_DEFAULTS["substeps"],
    method: str = RUN_DEFAULTS["method"],
    rtol: float = RUN_DEFAULTS["rtol"],
    atol: float = RUN_DEFAULTS["atol"],
    max_step: float = RUN_DEFAULTS["max_step"],
    output_dt: float = RUN_DEFAULTS["output_dt"],
    q0: ArrayLike | None = None,
    lock: list[str] | None = None,
    sources: Mapping[str, str] | None = None,
    design: dict[str, Any] | None = None,
    design_kind: str | None = None,
    noise: tuple[float, float] | None = None,
    delay_samples: int = 0,
    seed: int | None = None,
    gain_limit: bool = True,
    qdot0: ArrayLike | None = None,
    perturbation: Perturbation | None = None,
    guard: RunGuard | None = None,
    saturate: bool = False,
    acceleration_limit: ArrayLike | None = None,
    setup: RobotSetup | None = None,
    plant: str | PlantChoice | None = None,
    robot_server: Any = None,
    overrun_policy: Any = None,
    bound_status: SetupReport | None = None,
) -> TrackingRun:
    """Run the robust adaptive controller on a robot and check the spec.

    Defaults come from the robot's set-up (:func:`~pinadapt.trajectories.robot_defaults.default_setup`):
    the paper's case for the two-link arm, sinusoids about a home pose with the
    design chain (bounds → ψ → procedure) for any other arm.

    Args:
        robot: a :class:`RobotModel` or a name/path for :meth:`RobotModel.load`.
        bound_deg: the spec |e_i| <= bound in the window [deg]; 1.0 and 0.5
            select the paper's cases 1 and 2 when the paper's design is used.
        constants: design constants; default the robot's default design
            (``design_kind``).
        overrides: constants to change (names of :class:`DesignConstants`).
        trajectory: y_d(t); default the robot's. It must stay inside the
            robot's limits over the run (:func:`~pinadapt.trajectories.limits.check_trajectory`).
        networks: RBF layout; default :func:`~pinadapt.design.placement.default_networks`.
        mu_kind: ``"structured"`` or ``"direct"`` for the default networks.
        t_final: duration [s]; default the robot's (2 s two-link, 2 periods otherwise).
        window: steady-state window [s]; default the robot's when t_final is
            default, else [t_final/2, t_final].
        mode, rate_hz, substeps, method, rtol, atol, max_step, output_dt: see
            :func:`~pinadapt.sim.simulate.simulate`.
        q0: initial joint positions, shape (m,) [rad], at rest; default the
            robot's start with its default trajectory (two-link: q = 0), else q_d(0).
        lock: joints to lock when loading by name.
        sources: where each design constant came from (constant name -> text),
            recorded in ``params["constants_source"]``; unnamed constants are
            "paper Section 4 case k", "override" or "given by the caller". With
            the default design, the sources of the overrides.
        design: the design chain's record (``pinadapt run --design auto``),
            stored as ``params["design"]``.
        design_kind: ``"paper"`` or ``"auto"`` when ``constants`` is None;
            default the robot's (:class:`~pinadapt.trajectories.robot_defaults.RobotSetup`).
        noise, delay_samples, seed, gain_limit: sampled mode only, see
            :func:`~pinadapt.sim.simulate.simulate` (measurement noise (σ_q, σ_q̇),
            torque delay in samples, noise seed, the ZOH gain limit).
        qdot0: initial joint velocities [rad/s]; default zeros.
        perturbation: how the simulated arm differs from ``robot`` (payload,
            friction, step torque; :mod:`pinadapt.plant.perturbation`). The
            controller, its constants and networks stay the nominal ones.
        guard: a :class:`~pinadapt.sim.guard.RunGuard` that ends the run when the
            state leaves Ω or the wall time runs out; default none.
        saturate: clip |τ_i| at the URDF effort limits (every joint needs one).
        acceleration_limit: |q̈_d| limits, shape (m,) or scalar [rad/s²], checked
            before the run (URDF has none; without them the torque q_d needs is
            checked against the effort limits instead).
        setup: the set-up whose trajectory, start, duration, window and design
            are the defaults; default :func:`~pinadapt.trajectories.robot_defaults.default_setup`.
        plant: the engine that simulates the arm: ``"pinocchio"`` (default), ``"mujoco"`` or a
            :class:`~pinadapt.plant.engines.PlantChoice` (MuJoCo with armature, damping, friction
            loss, integrator). The design always uses ``robot``'s model (for an MJCF file, MuJoCo's
            own model without knobs), so knobs make a model-mismatch experiment; the summary
            records ``"plant"`` and every engine setting in ``"plant_engine"``.
        robot_server: run against a robot instead of simulating: ``"HOST:PORT"`` of
            ``pinadapt robot-server`` (loopback only) or any
            :class:`~pinadapt.realtime.interface.RobotInterface`; the loop is
            :func:`~pinadapt.realtime.loop.run_loop` at ``rate_hz`` (``mode`` must be
            ``"sampled"``; ``plant`` and ``perturbation`` must be left out: the robot is what it is),
            and the summary gains ``deadline``.
        overrun_policy: with ``robot_server``, the loop's
            :class:`~pinadapt.realtime.loop.OverrunPolicy` (default: hold the last torque, stop
            after 10 consecutive missed deadlines).
        bound_status: the design report of :func:`pinadapt.setup` for these constants; recorded as
            ``summary["bound_status"]`` (guaranteed | conditions-fail | rate-rule-only) with its
            conditions. Without it the bound is recorded as not checked (None).

    Raises:
        RobotModelError: the robot cannot be loaded, or ``saturate`` without effort limits.
        TrajectoryError: the trajectory leaves the robot's limits (names the joint and the limit).
        DesignConstantError: a constant or setting is out of range.
        InfeasibleDesignError: the default design's procedure cannot be met.
    """
    choice = PlantChoice.of(plant)
    arm: RobotModel = load_robot(robot, lock=lock, choice=choice)  # or MuJoCo's model of an MJCF arm
    setup = setup or default_setup(arm)
    if trajectory is None:
        trajectory = setup.trajectory
        start = setup.q0 if q0 is None else q0
    else:
        start = q0 if q0 is not None else trajectory.sample(0.0)[:, 0]
    if trajectory.m != arm.m:
        raise DesignConstantError("trajectory.m", trajectory.m, f"= robot dof {arm.m}")
    start = as_array(start, (arm.m,), "q0")
    if t_final is None:
        t_final = setup.t_final
        window = setup.window if window is None else window
    t_final = positive(t_final, "t_final")
    if window is None:
        window = (t_final / 2.0, t_final)
    check_window(window, t_final)
    check_sample_count(t_final=t_final, mode=mode, rate_hz=rate_hz, output_dt=output_dt, m=arm.m)  # before work
    limits = JointLimits.from_robot(arm, acceleration=acceleration_limit)
    check = check_trajectory(trajectory, limits, t_final=t_final, inverse_dynamics=arm.inverse_dynamics)
    torque_limit = None
    if saturate:
        missing = [n for n, lim in zip(arm.joint_names, limits.effort, strict=True) if not np.isfinite(lim)]
        if missing:
            raise RobotModelError(f"saturate: joint(s) {', '.join(missing)} have no effort limit in the URDF")
        torque_limit = limits.effort
    base_source = "given by the caller"
    if constants is None:  # the robot's default design; overrides enter the procedure (auto) or replace (paper)
        chosen = choose_design(
            robot=arm,
            trajectory=trajectory,
            kind=design_kind or setup.design,
            bound_deg=bound_deg,
            mu_kind=mu_kind,
            overrides=overrides,
            override_sources=sources,
        )
        constants, sources, overrides = chosen.constants, chosen.sources, None
        design = chosen.record if design is None else design
    if overrides:
        unknown = sorted(set(overrides) - set(constants.to_dict()))
        if unknown:
            raise DesignConstantError("overrides", unknown, f"names of design constants {sorted(constants.to_dict())}")
        constants = constants.replace(**overrides)
    nets = networks or default_networks(trajectory, mu_kind=mu_kind)
    controller = RobustAdaptiveController(constants, nets, OutputLayout.manipulator(arm.m))
    guaranteed = controller.metric.error_bound(constants.Phi)
    if robot_server is not None and (perturbation is not None or choice.kind != "pinocchio" or choice.knobs_set):
        raise DesignConstantError("plant/perturbation", "given", "none with a robot server (it runs its own plant)")
    sim_plant: Any = choice.build(arm, perturbation)
    result = (simulate if robot_server is None else _robot_loop(robot_server, arm, window, overrun_policy))(
        plant=sim_plant,
        controller=controller,
        trajectory=trajectory,
        t_final=t_final,
        q0=start,
        qdot0=qdot0,
        disturbance=None if perturbation is None else perturbation.disturbance(arm.m),
        guard=guard,
        mode=mode,
        rate_hz=rate_hz,
        substeps=substeps,
        method=method,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
        output_dt=output_dt,
        torque_limit=torque_limit,
        noise=noise,
        delay_samples=delay_samples,
        seed=seed,
        gain_limit=gain_limit,
    )
    params = {
        "controller": controller.describe(),
        "guaranteed_bound_deg": np.degrees(guaranteed).tolist(),
        "trajectory": trajectory.describe(),
        "trajectory_check": check.to_dict(),
        "setup": setup.describe() if trajectory is setup.trajectory else "trajectory given by the caller",
        "network_defaults": resolved_defaults(arm.m) if networks is None else "user networks",
        "seed": result.info.get("seed"),
        "constants_source": {
            name: {
                "value": value,
                "source": (sources or {}).get(name) or ("override" if name in (overrides or {}) else base_source),
            }
            for name, value in constants.to_dict().items()
        },
    }
    if design is not None:
        params["design"] = design
    if perturbation is not None:
        params["perturbation"] = perturbation.describe()
    if bound_status is not None:
        params["bound_conditions"] = bound_status.to_dict()
    described = arm.describe()
    deadline = result.info.pop("deadline", None)
    summary = summarize(result, bound_deg=bound_deg, window=window, robot=described, params=params, Phi=constants.Phi)
    if deadline is not None:
        summary["deadline"] = deadline
    summary["robot"] = arm.name
    summary["plant"] = result.info["plant"]["plant"]
    summary["plant_engine"] = result.info["plant"]
    summary["model_mismatch"] = choice.mismatch_note(sim_plant)
    summary["bound_status"] = None if bound_status is None else bound_status.bound_status
    summary["bound_text"] = (
        "not checked (the theorem's conditions are checked with fitted bounds by pinadapt.setup)"
        if bound_status is None
        else bound_status.bound_text
    )
    summary["state_layout"] = STATE_LAYOUT
    summary["joints"] = joint_table(described)
    summary["torque"] = torque_report(result, arm.effort_limit, saturated=saturate)
    summary["operating_region"] = region_report(result, nets.tube_radius)
    return TrackingRun(arm, controller, trajectory, result, summary)


def _robot_loop(robot_server: Any, plant: RobotModel, window: tuple[float, float], policy: Any) -> Any:
    """A stand-in for :func:`simulate` that runs the controller against a robot by
    :func:`~pinadapt.realtime.loop.run_loop` (``robot_server``: ``"HOST:PORT"`` or an interface)."""
    from pinadapt.control.digital import DigitalController
    from pinadapt.realtime.interface import UdpRobot
    from pinadapt.realtime.loop import RealtimeSetup, run_loop

    def on_robot(**kw: Any) -> SimulationResult:
        if kw["mode"] != "sampled":
            raise DesignConstantError("mode", kw["mode"], "'sampled' with a robot server (a digital loop)")
        for name in ("noise", "disturbance", "guard", "torque_limit", "qdot0"):
            if kw[name] is not None:
                raise DesignConstantError(name, kw[name], "None with a robot server (the robot applies its own)")
        if kw["plant"] is not plant:
            raise DesignConstantError("perturbation", "given", "None with a robot server (the robot is what it is)")
        if kw["delay_samples"]:
            raise DesignConstantError("delay_samples", kw["delay_samples"], "0 with a robot server")
        rate = positive(kw["rate_hz"], "rate_hz")
        ctl, traj, q0 = kw["controller"], kw["trajectory"], kw["q0"]
        digital = DigitalController(ctl, 1.0 / rate, gain_limit=kw["gain_limit"])
        setup = RealtimeSetup(ctl, digital, traj, plant, q0, kw["t_final"], window)
        interface = (
            UdpRobot(robot_server, plant.m, q0=q0, rate_hz=rate) if isinstance(robot_server, str) else robot_server
        )
        result = run_loop(interface, setup, rate, policy=policy)
        described: dict[str, Any] = interface.describe() if hasattr(interface, "describe") else {}
        where = described.get("address", type(interface).__name__)
        result.info["plant"] = {"plant": "robot-server", "engine": f"the robot at {where} (its own plant and limits)"}
        return result

    return on_robot


def write_outputs(run: TrackingRun, out_dir: str | Path, *, figures: bool = True) -> list[Path]:
    """Write summary.json, timeseries.npz and (optionally) the PNG figures into ``out_dir``.

    Every file is written under a unique temporary name and renamed when
    complete (:mod:`pinadapt._atomic`). The directory never holds a mix of two
    runs: the previous run's summary.json goes first, then its time series and
    every figure (also with ``figures=False``), and the new summary.json is
    written last, so its presence means the set beside it is complete and
    belongs to it.
    """
    from pinadapt.viz.figures import FIGURE_NAMES

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("summary.json", "timeseries.npz", *FIGURE_NAMES):  # summary first: it marks a complete set
        (out / name).unlink(missing_ok=True)
    written = [run.result.save_npz(out / "timeseries.npz")]
    if figures:
        from pinadapt.viz.figures import true_mu, write_figures

        s = run.summary
        written += write_figures(
            run.result,
            out,
            bound_deg=s["bound_deg"],
            window=tuple(s["window_s"]),
            joint_names=run.robot.joint_names,
            effort_limit=run.robot.effort_limit.tolist(),
            title=run.robot.name,
            constants=run.controller.constants,
            mu_true=true_mu(run.robot.B, run.result.q, run.result.S),  # the plant's μ, for mu.png only
        )
    text = json_text(run.summary) + "\n"  # strict JSON: NaN and inf as null
    written.append(atomic_write_text(out / "summary.json", text))
    return written
