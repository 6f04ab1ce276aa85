"""One tracking experiment end to end: robot → constants → controller → simulation → summary.

:func:`run_tracking` is the library function behind ``pinadapt run``; it
writes nothing. :func:`write_outputs` writes a run's files (summary.json,
timeseries.npz, figures) into a directory.
"""

from __future__ import annotations

import json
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
from pinadapt.control.sensing import Sensing
from pinadapt.design.auto import choose_design
from pinadapt.design.conditioned import CONDITIONING_DEFAULTS, ConditionedDesign
from pinadapt.design.placement import DEFAULTS as PLACEMENT_DEFAULTS
from pinadapt.design.placement import default_networks, resolved_defaults
from pinadapt.errors import DesignConstantError, OutputPathError, RobotModelError
from pinadapt.plant.actuators import ActuatorModel, default_drive
from pinadapt.plant.engines import PlantChoice, load_robot
from pinadapt.plant.robot import RobotModel
from pinadapt.sim.arm_report import STATE_LAYOUT, joint_table, region_report, torque_report
from pinadapt.sim.result import SimulationResult
from pinadapt.sim.simulate import check_sample_count, simulate
from pinadapt.sim.summary import summarize
from pinadapt.sim.torque import torque_metrics
from pinadapt.trajectories.base import Trajectory
from pinadapt.trajectories.blend import DEFAULT_BLEND_S
from pinadapt.trajectories.limits import JointLimits, check_trajectory
from pinadapt.trajectories.robot_defaults import RobotSetup, default_setup

if TYPE_CHECKING:
    from pinadapt.deploy.controller import ArmController
    from pinadapt.design.margins import LoopMargins
    from pinadapt.design.setup import SetupReport
    from pinadapt.plant.perturbation import Perturbation
    from pinadapt.sim.guard import RunGuard

#: Command low-pass [s] with congruence conditioning (5 ms: the chatter margin measured in docs/actuators.md).
DEFAULT_FILTER_S = 0.005

#: Solver settings of ``pinadapt run`` (printed with every result). ``t_final`` is the paper arm's;
#: run_tracking and rate_sweep take each robot's (:func:`~pinadapt.trajectories.robot_defaults.default_setup`).
#: The default loop is the sampled one at 1 kHz behind the actuator limits (a rate real torque-controlled
#: arms run at); ``mode="continuous"`` is the paper's idealised loop, reachable only with the limits removed.
RUN_DEFAULTS: dict[str, Any] = {
    "t_final": 10.0,
    "mode": "sampled",
    "rate_hz": 1000.0,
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
    delay_samples: int | None = None,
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
    actuators: bool | ActuatorModel | None = None,
    conditioning: str | None = None,
    blend_s: float | None = None,
    filter_s: float | None = None,
    adaptation: str = "frozen",
    perturb_start: float = 0.0,
    start_seed: int = 0,
    bound_rule: str = CONDITIONING_DEFAULTS["bound_rule"],
    conditioned: ConditionedDesign | None = None,
    sensing: Sensing | None = None,
    arm_controller: ArmController | None = None,
    margins: LoopMargins | None = None,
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
            :func:`~pinadapt.sim.simulate.simulate`; default (:data:`RUN_DEFAULTS`) the
            sampled loop at 1 kHz behind the actuator limits. ``mode="continuous"``
            is the paper's idealised loop and needs ``actuators=False``.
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
        actuators: the arm's drive (:mod:`pinadapt.plant.actuators`): None (default)
            or True = the URDF's effort limits and 10 × effort per second; False = the
            paper's unlimited arm (every output says so; required in continuous mode,
            which has no actuator model); or an :class:`~pinadapt.plant.actuators.ActuatorModel`.
        conditioning: ``"congruence"`` (the law in z = D^{1/2} q, designed there by
            :func:`~pinadapt.design.conditioned.conditioned_design`) or ``"none"`` (the
            paper's law (51) in joint coordinates); default congruence in sampled mode
            when no constants or networks are given, else none.
        blend_s: the reference blends from the measured start into y_d over this
            many seconds (default 0.8; 0 = the unblended start).
        filter_s: command low-pass [s]; default 5 ms with congruence conditioning, else 0.
        adaptation: ``"frozen"`` (default) or ``"free"`` while an actuator limit acts.
        perturb_start: σ [rad]: the initial q is perturbed by N(0, σ²) per joint.
        start_seed: seed of that perturbation.
        bound_rule: the conditioned design's bound rule (:data:`~pinadapt.design.conditioned.BOUND_RULES`).
        conditioned: a conditioned design made beforehand (:attr:`pinadapt.design.setup.Setup.conditioned`);
            its constants and networks replace ``constants``/``networks`` and the law runs in z.
        sensing: sampled mode: the loop's sensing (:class:`~pinadapt.control.sensing.Sensing`, default
            one sample of delay, 18-bit encoder with noise, velocity low-passed at 100 Hz).
        arm_controller: sampled mode: the controller object to run (``Setup.make_controller()``); its
            sensing is the run's. margins: the margin design of that controller, for the summary.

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
    if perturb_start:
        start = start + np.random.default_rng(start_seed).normal(0.0, float(perturb_start), arm.m)
    if delay_samples is not None and mode == "sampled" and robot_server is None:  # the loop's latency, by name
        sensing = (sensing or Sensing()).with_delay(delay_samples)
        delay_samples = None
    if robot_server is not None:  # the robot applies its own limits; the law runs in joint coordinates there
        actuators = False if actuators is None else actuators
        conditioning = "none" if conditioning is None else conditioning
    drive = _drive(arm, actuators, mode)
    loaded = arm_controller is not None and conditioned is None and constants is None
    if loaded or conditioned is not None:  # a controller loaded from a file: its law, networks and scale are the design
        conditioning = "congruence"
    elif conditioning is None:
        conditioning = "congruence" if mode == "sampled" and constants is None and networks is None else "none"
    if conditioning not in ("congruence", "none"):
        raise DesignConstantError("conditioning", conditioning, "'congruence' or 'none'")
    if conditioning == "congruence" and mode != "sampled":
        raise DesignConstantError("conditioning", conditioning, "'none' in continuous mode (congruence: sampled mode)")
    blend = DEFAULT_BLEND_S if blend_s is None else float(blend_s)
    filt = (DEFAULT_FILTER_S if conditioning == "congruence" else 0.0) if filter_s is None else float(filter_s)
    if t_final is None and mode == "continuous" and getattr(trajectory, "period", None):
        # the paper's idealised loop runs as the paper ran it: two periods, the second the window
        period = float(trajectory.period)  # type: ignore[attr-defined]
        t_final, window = 2.0 * period, ((period, 2.0 * period) if window is None else window)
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
    if loaded and arm_controller is not None:
        constants, networks = arm_controller.law.constants, arm_controller.law.networks
        base_source = "controller file (pinadapt.load_controller)"
        design = {"loaded_controller": arm_controller.info}
        sources, overrides = None, None
    elif conditioned is not None:  # a conditioned design made beforehand (pinadapt.setup at a rate)
        constants, networks = conditioned.constants, conditioned.networks
        base_source = "conditioned design in z = D^(1/2) q (pinadapt.design.conditioned, by pinadapt.setup)"
        design = {"conditioned": conditioned.to_dict()}
        sources, overrides = None, None
    elif conditioning == "congruence":
        if constants is not None or networks is not None:
            raise DesignConstantError("conditioning", conditioning, "'none' with given constants or networks")
        from pinadapt.design.setup import setup as design_setup

        # the one route: pinadapt.setup's conditioned design and margins, and its controller object
        made = design_setup(
            arm,
            bound_deg=bound_deg,
            rate_hz=rate_hz,
            trajectory=trajectory,
            q0=start,
            t_final=t_final if t_final is not None else setup.t_final,
            window=window if window is not None else (setup.window if t_final is None else None),
            mu_kind=mu_kind,
            bound_rule=bound_rule,
            sensing=sensing,
            command_filter_s=filter_s,
        )
        conditioned, margins = made.conditioned, made.margins
        if conditioned is None:
            raise DesignConstantError("conditioning", conditioning, "a design pinadapt.setup can condition")
        arm_controller = made.make_controller(
            rate_limit=None if drive is None else drive.rate,
            blend_s=DEFAULT_BLEND_S if blend_s is None else float(blend_s),
            adaptation=adaptation,
            actuators=drive is not None or robot_server is not None,
        )
        constants, networks = conditioned.constants, conditioned.networks
        base_source = "conditioned design in z = D^(1/2) q (pinadapt.design.conditioned, by pinadapt.setup)"
        design = {"conditioned": conditioned.to_dict()}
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
    guaranteed = (
        np.radians(conditioned.guaranteed_bound_deg)
        if conditioned is not None
        else np.radians(arm_controller.info.get("design_bound_deg", [np.nan] * arm.m))
        if loaded and arm_controller is not None
        else controller.metric.error_bound(constants.Phi)
    )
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
        actuators=drive if drive is not None else False,
        blend_s=blend,
        scale=None if conditioned is None else conditioned.scale,
        filter_time=filt,
        adaptation=adaptation,
        wrap_digital=mode == "sampled" and (drive is not None or conditioned is not None or filt > 0),
        **({"sensing": sensing} if robot_server is None else {}),  # type: ignore[arg-type]
        arm_controller=arm_controller,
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
    params["actuated"] = {
        "conditioning": conditioning,
        "blend_s": blend,
        "command_filter_s": filt,
        "adaptation_while_limited": adaptation,
        "perturb_start_rad": float(perturb_start),
        "start_seed": int(start_seed) if perturb_start else None,
        "q0_rad": start.tolist(),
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
    if loaded and arm_controller is not None:  # the label the design gave the saved controller
        summary["params"].pop("bound_conditions", None)
        summary["bound_status"] = arm_controller.info.get("bound_status")
        summary["bound_text"] = str(arm_controller.info.get("bound_text", "the label of the controller file"))
    if conditioned is not None:  # the label belongs to the constants in use: the design in z
        from pinadapt.design.setup import conditioned_label

        summary["params"].pop("bound_conditions", None)
        status, text, failing = conditioned_label(conditioned, margins, bound_deg)
        summary["bound_status"], summary["bound_text"] = status, text
        summary["failing_conditions"] = list(failing)
    if mode == "sampled" and conditioning == "none" and robot_server is None:  # named, never hidden
        summary["bound_status"] = "conditions-fail"
        summary["bound_text"] = (
            f"{summary['bound_text']}; the margin rules (phase margin against the loop's latency and sensing, "
            "torque noise) are NOT applied: the paper's joint-space law (--conditioning none) is not designed "
            "for this loop"
        )
    if mode == "sampled":
        used = arm_controller.sensing if arm_controller is not None else (sensing or Sensing())
        summary["sensing"] = {**used.to_dict(), "seed": (result.info.get("sensing") or {}).get("seed")}
    else:
        summary["sensing"] = {"ideal": True, "note": "continuous time: the exact state, no sampling"}
    summary["margins"] = (
        margins.to_dict()
        if margins is not None
        else (arm_controller.info.get("margins") if loaded and arm_controller is not None else None)
    )
    summary["period_max_error_deg"] = period_errors(result, trajectory)
    summary["perturbation"] = None if perturbation is None else perturbation.describe()  # the plant only
    summary["state_layout"] = STATE_LAYOUT
    summary["joints"] = joint_table(described)
    summary["torque"] = torque_report(result, arm.effort_limit, saturated=saturate)
    act_limits: dict[str, Any] = (
        drive.describe() if drive is not None else {"effort_Nm": None, "rate_Nm_per_s": None, "enforced": False}
    )
    if drive is None or not drive.enforced:
        act_limits["note"] = "unlimited arm (no actuator limits): " + (
            "continuous mode is the paper's idealised setting" if mode == "continuous" else "--no-actuator-limits"
        )
    ref = drive or _drive(arm, True, "sampled", required=False)
    summary.update(
        torque_metrics(
            result.t,
            result.u,
            window=window,
            effort=None if ref is None else ref.effort,
            rate=None if ref is None else ref.rate,
            enforced=bool(drive is not None and drive.enforced),
        )
    )
    summary["actuator_limits"] = act_limits
    summary["operating_region"] = (
        region_report(result, nets.tube_radius) if conditioned is None and not loaded else None
    )
    return TrackingRun(arm, controller, trajectory, result, summary)


def period_errors(result: SimulationResult, trajectory: Trajectory) -> list[list[float]] | None:
    """max |e_i| [deg] per period of the trajectory, one list of m values per whole period run (None: no period)."""
    period = getattr(trajectory, "period", None)
    if not period or result.t.size == 0:
        return None
    T = float(period)
    n = math.floor(float(result.t[-1]) / T + 1e-9)
    e = np.degrees(np.abs(result.e))
    out = []
    for k in range(n):
        sel = (result.t >= k * T - 1e-9) & (result.t < (k + 1) * T - 1e-9)
        if k == n - 1:
            sel = (result.t >= k * T - 1e-9) & (result.t <= (k + 1) * T + 1e-9)
        if sel.any():
            out.append([float(v) for v in e[sel].max(axis=0)])
    return out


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
        arm_ctl = kw.get("arm_controller")  # the controller object run and a user's loop run (the drive modelled)
        digital: Any = (
            arm_ctl if arm_ctl is not None else DigitalController(ctl, 1.0 / rate, gain_limit=kw["gain_limit"])
        )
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


def _gain_of(run: TrackingRun) -> Any:
    """B(q) as the law sees it: M⁻¹(q), or P M⁻¹(q) P in z = P q with congruence conditioning."""
    design = run.summary.get("params", {}).get("design") or {}
    rec = design.get("conditioned") or design.get("loaded_controller") or {}
    if "P" not in rec:
        return run.robot.B
    P = np.asarray(rec["P"])
    return lambda q: P @ run.robot.B(q) @ P


def _default_rates(robot: RobotModel) -> list[float] | None:
    drive = _drive(robot, True, "sampled", required=False)
    return None if drive is None else drive.rate.tolist()


def _drive(
    plant: RobotModel, actuators: bool | ActuatorModel | None, mode: str, *, required: bool = True
) -> ActuatorModel | None:
    """The actuator model of a run (see run_tracking's ``actuators``)."""
    if isinstance(actuators, ActuatorModel):
        return actuators
    if actuators is False:
        return None
    if mode == "continuous":
        raise DesignConstantError(
            "actuators",
            actuators,
            "False in continuous mode (it is the paper's idealised arm, with no actuator model; say so with "
            "actuators=False, or use mode='sampled', where the effort and torque-rate limits apply)",
        )
    try:
        return default_drive(plant)
    except RobotModelError:
        if required:
            raise
        return None


#: Keys every summary.json of a pinadapt run has: a file without them is not one pinadapt wrote.
SUMMARY_KEYS = frozenset({"robot", "dof", "bound_deg", "met", "params"})


def check_replaceable(out_dir: str | Path) -> None:
    """Refuse an output directory whose summary.json pinadapt did not write (a run would replace it).

    A run replaces its own files (summary.json, timeseries.npz, the figures) in ``out_dir``; a
    summary.json that is not a pinadapt run's (not a JSON object with :data:`SUMMARY_KEYS`, a
    directory, a link) is the user's own file, and is not removed without a word.

    Raises:
        OutputPathError: names the file and what to do.
    """
    p = Path(out_dir) / "summary.json"
    if not (p.exists() or p.is_symlink()):
        return
    data: Any = None
    if p.is_file() and not p.is_symlink():
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            data = None
    if not (isinstance(data, dict) and data.keys() >= SUMMARY_KEYS):
        raise OutputPathError(
            f"{p} is not the summary of a pinadapt run, and a run replaces summary.json (with timeseries.npz and "
            "the figures) in its output directory: choose another --out (library: out_dir), or move that file"
        )


def write_outputs(run: TrackingRun, out_dir: str | Path, *, figures: bool = True) -> list[Path]:
    """Write summary.json, timeseries.npz and (optionally) the PNG figures into ``out_dir``.

    Every file is written under a unique temporary name and renamed when
    complete (:mod:`pinadapt._atomic`). The new set is written first, into a
    hidden staging directory inside ``out_dir``; only when all of it is written
    does the previous run's set go (its summary.json first, then its time
    series and every figure, also with ``figures=False``), the new files are
    renamed into place and the new summary.json comes last, so its presence
    means the set beside it is complete and belongs to it. A write that fails
    (a full disk) leaves the previous run's files as they were and names the
    file that failed (:class:`~pinadapt.errors.OutputPathError`).
    """
    import shutil
    import tempfile

    from pinadapt.errors import OutputPathError
    from pinadapt.viz.figures import FIGURE_NAMES

    out = Path(out_dir)
    check_replaceable(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".pinadapt-new-", dir=out))
    current = "timeseries.npz"
    try:
        try:
            staged = [run.result.save_npz(stage / "timeseries.npz")]
            if figures:
                from pinadapt.viz.figures import true_mu, write_figures

                current = "the figures (" + ", ".join(FIGURE_NAMES) + ")"
                s = run.summary
                staged += write_figures(
                    run.result,
                    stage,
                    bound_deg=s["bound_deg"],
                    window=tuple(s["window_s"]),
                    joint_names=run.robot.joint_names,
                    effort_limit=run.robot.effort_limit.tolist(),
                    title=run.robot.name,
                    constants=run.controller.constants,
                    mu_true=true_mu(_gain_of(run), run.result.q, run.result.S),  # the plant's μ, for mu.png only
                    rate_limit=s["actuator_limits"]["rate_Nm_per_s"] or _default_rates(run.robot),
                    limits_enforced=bool(s["actuator_limits"]["enforced"]),
                )
            current = "summary.json"
            text = json_text(run.summary) + "\n"  # strict JSON: NaN and inf as null
            summary = atomic_write_text(stage / "summary.json", text)
        except OSError as exc:
            name = Path(exc.filename).name if isinstance(exc.filename, str) else current
            if name.startswith(".") and name.endswith(".part"):  # the temporary file of one output
                name = name[1:].rsplit(".", 2)[0]
            raise OutputPathError(
                f"could not write {name} in {out}: {exc.strerror or exc}; the previous run's files there are "
                "left as they were"
            ) from None
        for name in ("summary.json", "timeseries.npz", *FIGURE_NAMES):  # summary first: it marks a complete set
            (out / name).unlink(missing_ok=True)
        written = []
        for path in staged:
            written.append(Path(shutil.move(str(path), str(out / path.name))))
        written.append(Path(shutil.move(str(summary), str(out / "summary.json"))))
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return written
