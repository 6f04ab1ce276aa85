"""Every controller on the same arm, trajectory, loop and perturbations: the comparison table.

:func:`compare_controllers` is the library function behind ``pinadapt compare``;
it writes nothing. Each controller of :mod:`pinadapt.studies.compare_setup` runs on
the robot's default trajectory from rest at q = 0, with the same loop
(:class:`~pinadapt.studies.compare_runs.LoopSettings`: continuous time with
``pinadapt run``'s solver settings, or a zero-order hold at one rate), on two
plants:

* **nominal**: the URDF arm;
* **perturbed**: a payload on the last link, viscous joint friction and a step
  torque disturbance (:mod:`pinadapt.plant.perturbation`, with the numbers of
  :func:`~pinadapt.studies.compare_runs.default_perturbation`).
  The controllers keep their nominal design; computed torque keeps the
  nominal model.

A run whose input reaches the input limit (default 100 × the largest effort
limit) is stopped and counted as **blown up**
(:func:`~pinadapt.studies.compare_runs.input_blowup`); the run up to then is kept.
:func:`ce_demonstration` runs (50) and (51) side by side from the same
initial weights: the paper's headline claim, measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinadapt._validate import positive
from pinadapt.baselines.ce import CertaintyEquivalenceController
from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.interface import Controller
from pinadapt.control.layout import OutputLayout
from pinadapt.design.placement import default_networks
from pinadapt.errors import DesignConstantError, RobotModelError
from pinadapt.plant.base import plant_engine
from pinadapt.plant.engines import PlantChoice, load_robot
from pinadapt.plant.robot import RobotModel
from pinadapt.sim.result import SimulationResult
from pinadapt.sim.summary import summarize
from pinadapt.sim.torque import torque_metrics
from pinadapt.studies.compare_runs import (
    PERTURBATION_DEFAULTS,
    LoopSettings,
    default_input_limit,
    default_perturbation,
    input_blowup,
)
from pinadapt.studies.compare_setup import CONTROLLER_KEYS, DEFAULT_GAMMA, Entry, build_entries, prior_weights
from pinadapt.studies.experiment import RUN_DEFAULTS, default_trajectory
from pinadapt.trajectories.base import Trajectory

CONDITIONS = ("nominal", "perturbed")

#: μ̂(0)/b̲ of the (50)-vs-(51) demonstration: 0 is the paper's zero start.
DEMO_STARTS = (0.0, 0.1, 1.0)

MODES = ("continuous", "sampled")


@dataclass
class Comparison:
    """The table: shared settings, the controllers, one row per (controller, condition), the runs."""

    robot: str
    settings: dict[str, Any]
    entries: list[Entry]
    rows: list[dict[str, Any]]
    results: dict[tuple[str, str], SimulationResult] = field(default_factory=dict)
    demo: list[dict[str, Any]] = field(default_factory=list)
    demo_results: dict[tuple[str, float], SimulationResult] = field(default_factory=dict)


def compare_controllers(
    *,
    robot: str | RobotModel = "two_link",
    bound_deg: float = 1.0,
    constants: DesignConstants | None = None,
    trajectory: Trajectory | None = None,
    controllers: tuple[str, ...] = CONTROLLER_KEYS,
    mode: str = "sampled",
    rate_hz: float = 1000.0,
    rate_rule: bool = True,
    t_final: float = RUN_DEFAULTS["t_final"],
    window: tuple[float, float] | None = None,
    gamma: float = DEFAULT_GAMMA,
    payload_fraction: float | None = None,
    friction: float | None = None,
    step_torque: float | None = None,
    step_time: float | None = None,
    input_limit: float | None = None,
    demo: bool = True,
    lock: list[str] | None = None,
    plant: str | PlantChoice | None = None,
    actuators: bool | None = None,
    blend_s: float | None = None,
    filter_s: float | None = None,
    conditioned: bool = True,
) -> Comparison:
    """Run every controller nominal and perturbed, and tabulate the results.

    Args:
        robot: a :class:`RobotModel` or a name/path; it needs a default trajectory.
        bound_deg: spec |e_i| <= bound in the window [deg]; picks the paper's case (1 or 0.5).
        constants: design constants of (51); default the paper's case (as ``pinadapt run``).
        trajectory: y_d(t); default :func:`~pinadapt.studies.experiment.default_trajectory`.
        controllers: keys of :data:`~pinadapt.studies.compare_setup.CONTROLLER_KEYS`.
        mode: ``"sampled"`` (default: ZOH at ``rate_hz`` [Hz] behind the actuator limits; with
            ``rate_rule`` the constants are adapted to the rate as by ``pinadapt run``) or
            ``"continuous"`` (the paper's idealised loop; needs ``actuators=False``).
        t_final, window: duration and steady-state window [s] (default the second half).
        gamma: Slotine-Li's Γ = γI.
        payload_fraction, friction, step_torque, step_time: override the perturbation
            (fraction of the last link's mass; D [N·m·s/rad] and τ_d [N·m] for every joint; t0 [s]).
        input_limit: |u_i| [N·m] that ends a run as blown up; default 100 × max effort limit.
        demo: also run :func:`ce_demonstration`.
        lock: joints to lock when loading by name.
        plant: the engine that simulates the arm, nominal and perturbed (``"pinocchio"``,
            ``"mujoco"`` or a :class:`~pinadapt.plant.engines.PlantChoice`); the designs and the
            model-based baselines use the robot's model (knobs make every run a model mismatch).
        actuators: None/True: every law behind the same drive (the URDF's effort limits,
            10 × effort per second); False: the unlimited arm (required in continuous mode).
        blend_s: every law's reference blends from the start (default 0.8 s; 0: none).
        filter_s: sampled mode: command low-pass for every law (default 5 ms with actuators, else 0).
        conditioned: sampled mode: add the conditioned design's law (51) and the fixed-gain
            (k_s/b̲)·S feedback alone, both in z = D^(1/2) q (:mod:`pinadapt.design.conditioned`).

    Raises:
        RobotModelError: the robot has no default trajectory.
        DesignConstantError: a setting is out of range.
    """
    if mode not in MODES:
        raise DesignConstantError("mode", mode, f"one of {MODES}")
    if mode == "continuous" and actuators is not False:
        raise DesignConstantError(
            "actuators", actuators, "False in continuous mode (the paper's idealised arm, with no actuator model)"
        )
    choice = PlantChoice.of(plant)
    arm: RobotModel = load_robot(robot, lock=lock, choice=choice)
    traj = trajectory or default_trajectory(arm)
    if traj is None:
        raise RobotModelError(
            f"robot {arm.name!r} has {arm.m} joints and no default trajectory yet; "
            "`pinadapt compare` runs the robots `pinadapt run` supports"
        )
    t_final = positive(t_final, "t_final")
    win = (t_final / 2.0, t_final) if window is None else (float(window[0]), float(window[1]))
    if not (math.isfinite(win[0]) and math.isfinite(win[1]) and 0.0 <= win[0] < win[1] <= t_final):
        raise DesignConstantError("window", list(win), f"0 <= t0 < t1 <= t_final = {t_final}")
    sampled = None
    at_rate = mode == "sampled" and rate_rule
    if constants is None:  # the constants of `pinadapt run` for the same question (pinadapt.setup)
        from pinadapt.design.setup import setup

        s = setup(
            arm,
            bound_deg=bound_deg,
            rate_hz=rate_hz if at_rate else None,
            trajectory=trajectory,
            t_final=t_final,
            window=win,
        )
        constants = s.constants
        sampled = None if s.report.sampled is None else s.report.sampled.to_dict()
    elif at_rate:
        from pinadapt.design.sampled import sampled_design, tube_bounds
        from pinadapt.design.setup import SETUP_DEFAULTS

        sd = sampled_design(
            constants,
            m=arm.m,
            rate_hz=rate_hz,
            bounds=tube_bounds(arm, traj),
            kappa_layer=SETUP_DEFAULTS["kappa_layer"],
            rules=SETUP_DEFAULTS["rate_rules"],
        )
        constants, sampled = sd.constants, sd.to_dict()
    limit = default_input_limit(arm) if input_limit is None else positive(input_limit, "input_limit")
    drive = None
    if mode == "sampled" and actuators is not False:
        from pinadapt.plant.actuators import actuator_model
        from pinadapt.studies.compare_runs import effort_or_fallback

        drive = actuator_model(effort_or_fallback(arm))
    blend = 0.8 if blend_s is None else float(blend_s)
    filt = (0.005 if drive is not None else 0.0) if filter_s is None else float(filter_s)
    loop = LoopSettings(mode, positive(rate_hz, "rate_hz"), t_final, limit, drive, blend, filt)
    pert, pert_info = default_perturbation(
        arm, win, payload_fraction=payload_fraction, friction=friction, step_torque=step_torque, step_time=step_time
    )
    networks = default_networks(traj)
    entries = build_entries(
        robot=arm, trajectory=traj, constants=constants, networks=networks, keys=controllers, gamma=gamma
    )
    scales: dict[str, Any] = {}
    cond_info = None
    if mode == "sampled" and conditioned:
        cond_entries, scale, cond_info = _conditioned_entries(arm, traj, bound_deg, rate_hz)
        entries = [*entries, *cond_entries]
        scales = {e.key: scale for e in cond_entries}
    nominal, heavy, step = choice.build(arm), choice.build(arm, pert), pert.disturbance(arm.m)
    cmp = Comparison(arm.name, {}, entries, [])
    for entry in entries:
        for condition in CONDITIONS:
            sc = scales.get(entry.key)
            arm_ctl = FACTORIES[entry.key]() if entry.key in scales and entry.key in FACTORIES else None
            if condition == "nominal":
                res = loop.run(nominal, entry.controller, traj, scale=sc, arm_controller=arm_ctl)
            else:
                res = loop.run(heavy, entry.controller, traj, disturbance=step, scale=sc, arm_controller=arm_ctl)
            cmp.results[(entry.key, condition)] = res
            cmp.rows.append(
                _row(entry.key, entry.label, condition, res, bound_deg, win, limit, constants.mu_sign, loop.actuators)
            )
    if demo:
        cmp.demo, cmp.demo_results = ce_demonstration(
            robot=nominal, trajectory=traj, constants=constants, bound_deg=bound_deg, window=win, loop=loop
        )
    cmp.settings = {
        "robot": arm.describe(),
        "plant": next(iter(cmp.results.values())).info["plant"] if cmp.results else plant_engine(nominal),
        "model_mismatch": choice.mismatch_note(nominal),
        "bound_deg": float(bound_deg),
        "window_s": list(win),
        "trajectory": traj.describe(),
        "initial_state": "rest at q = 0, qdot = 0",
        "constants_51": constants.to_dict(),
        "networks": networks.describe(),
        "sampled_design": sampled,
        "conditioned_design": cond_info,
        "perturbation": pert_info,
        "loop": loop.describe(),
        "defaults": dict(PERTURBATION_DEFAULTS),
        "demo_starts_mu0_over_b_lower": list(DEMO_STARTS) if demo else None,
    }
    return cmp


def ce_demonstration(
    *,
    robot: Any,
    trajectory: Trajectory,
    constants: DesignConstants,
    bound_deg: float,
    window: tuple[float, float],
    loop: LoopSettings,
    starts: tuple[float, ...] = DEMO_STARTS,
) -> tuple[list[dict[str, Any]], dict[tuple[str, float], SimulationResult]]:
    """(50) and (51) on the nominal arm from the same θ(0): Θ_f = 0, μ̂(0) ≈ s·b̲ for each s in ``starts``.

    s = 0 is the paper's start, θ(0) = 0 exactly; s > 0 fits θ_0 to
    b̂_ij = s·b̲·δ_ij (:func:`~pinadapt.studies.compare_setup.prior_weights`). Returns
    one row per (law, s) and the runs, keyed ("ce" or "robust_adaptive", s).
    """
    networks = default_networks(trajectory)
    layout = OutputLayout.manipulator(robot.m)
    rows, results = [], {}
    for s in starts:
        rac = RobustAdaptiveController(constants, networks, layout)
        w0 = prior_weights(networks, trajectory, robot.m, s * constants.b_lower) if s > 0 else rac.initial_weights()
        laws: dict[str, Controller] = {
            "ce": CertaintyEquivalenceController(constants, networks, layout, weights0=w0),
            "robust_adaptive": rac,
        }
        for key, ctl in laws.items():
            res = loop.run(robot, ctl, trajectory, weights0=w0)
            results[(key, s)] = res
            label = "(50) CE" if key == "ce" else "(51) robust adaptive"
            limit = math.inf if loop.input_limit is None else loop.input_limit
            row = _row(key, label, "nominal", res, bound_deg, window, limit, constants.mu_sign)
            rows.append({"mu0_over_b_lower": s, "mu_hat_0": float(res.mu_hat[0]), **row})
    return rows, results


def _row(
    key: str,
    label: str,
    condition: str,
    res: SimulationResult,
    bound_deg: float,
    win: tuple[float, float],
    limit: float,
    mu_sign: int,
    drive: Any = None,
) -> dict[str, Any]:
    s = summarize(res, bound_deg=bound_deg, window=win)
    tq = torque_metrics(
        res.t,
        res.u,
        window=win,
        effort=None if drive is None else drive.effort,
        rate=None if drive is None else drive.rate,
        enforced=drive is not None and drive.enforced,
    )
    return {
        "controller": key,
        "label": label,
        "condition": condition,
        "max_abs_error_deg": s["max_abs_error_deg"],
        "rms_error_deg": s["rms_error_deg"],
        "peak_torque_Nm": s["peak_torque_Nm"],
        "rms_torque_Nm": s["rms_torque_Nm"],
        "met": s["met"],
        "reason": s["reason"],
        **input_blowup(res, limit, mu_sign),
        "completed": res.completed,
        "t_end_s": float(res.t[-1]),
        "wall_time_s": s["wall_time_s"],
        "nfev": res.info.get("nfev"),
        **{k: tq[k] for k in ("peak_torque_over_effort", "peak_torque_rate_over_limit", "chatter_over_effort")},
        "actuator_limits": tq["actuator_limits"],
    }


def _conditioned_entries(
    plant: RobotModel, traj: Trajectory, bound_deg: float, rate_hz: float
) -> tuple[list[Entry], Any, dict[str, Any]]:
    """(51) and the fixed-gain (k_s/b̲)·S feedback, both designed in z = D^(1/2) q at ``rate_hz``."""
    from pinadapt.design.setup import setup

    s = setup(plant, bound_deg=bound_deg, rate_hz=rate_hz, trajectory=traj, t_final=2.0 * _period(traj))
    cd = s.conditioned
    if cd is None:
        raise DesignConstantError("conditioned", None, "a design pinadapt.setup can condition")
    out = []
    for key, learning, label in (
        ("robust_adaptive_z", True, "the controller of `pinadapt run` ((51)-(56) in z, margins, learned feedforward)"),
        ("fixed_gain_z", False, "its fixed-gain part: the same controller with the learning off (k_f = k_mu = 1e-12)"),
    ):
        ctrl = s.make_controller(learning=learning)
        out.append(Entry(key, label, ctrl.law, ctrl.describe(), "pinadapt.setup(...).make_controller()"))
        FACTORIES[key] = lambda _s=s, _l=learning: _s.make_controller(learning=_l)
    return out, cd.scale, {**cd.to_dict(), "margins": None if s.margins is None else s.margins.to_dict()}


#: key -> a fresh controller object for each run of the conditioned entries (the one `pinadapt run` runs).
FACTORIES: dict[str, Any] = {}


def _period(traj: Trajectory) -> float:
    return float(getattr(traj, "period", None) or 1.0)


def finite_or_none(values: Any) -> Any:
    """NaN/inf → None, recursively (JSON has no NaN)."""
    if isinstance(values, float):
        return values if math.isfinite(values) else None
    if isinstance(values, (list, tuple)):
        return [finite_or_none(v) for v in values]
    if isinstance(values, dict):
        return {k: finite_or_none(v) for k, v in values.items()}
    if isinstance(values, np.generic):
        return finite_or_none(values.item())
    return values
