"""Steady-state tracking error against the loop rate: the sampled-data loop at several rates.

:func:`rate_sweep` is the library function behind ``pinadapt rates``; it
writes nothing. Each rate is one :func:`~pinadapt.studies.experiment.run_tracking` in
sampled mode (torque held over T, plant integrated by RK4 between samples),
from the robot's default set-up, with the design constants either the
continuous-time ones (``design="paper"``) or adapted to the rate by
:func:`~pinadapt.design.sampled.sampled_design` (``design="rule"``). A rate
whose run fails or diverges is a row with ``met = False`` and a reason.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinadapt.control.constants import DesignConstants
from pinadapt.design.sampled import TubeBounds, sdot_max
from pinadapt.design.setup import setup
from pinadapt.errors import DesignConstantError, PinadaptError
from pinadapt.plant.engines import PlantChoice, load_robot
from pinadapt.plant.robot import RobotModel
from pinadapt.sim.loop_conditions import loop_conditions
from pinadapt.studies.experiment import RUN_DEFAULTS, run_tracking
from pinadapt.trajectories.robot_defaults import RobotSetup

#: The rates of the table [Hz] (real arms run at 1 kHz, some at 500 Hz).
DEFAULT_RATES = (250.0, 500.0, 1000.0, 2000.0, 5000.0)
DESIGNS = ("conditioned", "rule", "paper")


@dataclass
class RateSweep:
    """The table: shared settings and one row (plain data) per rate."""

    robot: str
    bound_deg: float
    design: str
    base_constants: DesignConstants
    bounds: TubeBounds
    min_rate_hz: float
    settings: dict[str, Any]
    rows: list[dict[str, Any]]


def rate_sweep(
    *,
    robot: str | RobotModel = "two_link",
    bound_deg: float = 1.0,
    rates: tuple[float, ...] = DEFAULT_RATES,
    design: str = "conditioned",
    noise: tuple[float, float] | None = None,
    delay_samples: int | None = None,
    seed: int | None = None,
    gain_limit: bool = True,
    t_final: float | None = None,
    window: tuple[float, float] | None = None,
    substeps: int = RUN_DEFAULTS["substeps"],
    lock: list[str] | None = None,
    plant: str | PlantChoice | None = None,
    actuators: bool | None = None,
    sensing: Any = None,
) -> RateSweep:
    """Run the sampled-data loop at each rate and report the steady-state error.

    Args:
        robot: a :class:`RobotModel` or a name/path for :meth:`RobotModel.load`; its
            default set-up (:func:`~pinadapt.trajectories.robot_defaults.default_setup`) gives the
            trajectory, start, duration and window.
        bound_deg: spec |e_i| <= bound in the window [deg]; the constants are those of
            :func:`pinadapt.setup` at each rate (``pinadapt run --mode sampled --rate R`` runs
            the same): the robot's default design, adapted to the rate by the rate rule.
        rates: loop rates [Hz].
        design: ``"conditioned"`` (the congruence-scaled design of
            :mod:`pinadapt.design.conditioned` at each rate, behind the actuator
            model, the blended start and the command filter), ``"rule"`` (the law (51)
            in joint coordinates, constants adapted to each rate) or ``"paper"``.
        actuators: None/True: the URDF's effort limits and 10 × effort per second;
            False: the unlimited arm.
        noise, delay_samples, seed, gain_limit: see :func:`~pinadapt.sim.simulate.simulate`;
            with noise and no seed one seed is drawn and used for every rate.
        t_final, window, substeps: duration [s] (default the robot's), steady-state window [s]
            (default the robot's, or the second half of a given t_final), RK4 steps per sample.
        plant: the engine that simulates the arm (``"pinocchio"``, ``"mujoco"`` or a
            :class:`~pinadapt.plant.engines.PlantChoice`); the design uses ``robot``'s model.
        lock: joints to lock when loading by name.

    Raises:
        RobotModelError: the robot cannot be loaded.
        InfeasibleDesignError: the robot's default design cannot be met.
        DesignConstantError: a setting is out of range.
    """
    if design not in DESIGNS:
        raise DesignConstantError("design", design, f"one of {DESIGNS}")
    if not rates:
        raise DesignConstantError("rates", rates, "at least one rate")
    choice = PlantChoice.of(plant)
    arm: RobotModel = load_robot(robot, lock=lock, choice=choice)  # the offline model (the design's)
    rule = design == "rule"
    # the same chain as pinadapt.setup / `pinadapt run --mode sampled --rate R` (steps 1-2 once, step 3 per rate)
    first = setup(
        arm,
        bound_deg=bound_deg,
        rate_hz=float(rates[0]),
        rate_rule=rule,
        t_final=t_final,
        window=window,
        conditioning="none",  # the conditioned rows design in z themselves, per rate
    )
    t_final, window = first.t_final, first.window
    rs = first.robot_setup
    bounds = first.tube
    base = first.base.constants
    loop = loop_conditions(mode="sampled", noise=noise, delay_samples=delay_samples, seed=seed)
    if sensing is not None:
        loop = dataclasses.replace(loop, sensing=sensing)
    rows = []
    min_rate = float("nan")
    for rate in rates:
        if design == "conditioned":
            rows.append(
                _conditioned_row(
                    arm, rs, float(rate), bound_deg, loop, gain_limit, t_final, window, substeps, actuators, choice
                )
            )
            rows[-1]["tube_bounds"] = bounds.to_dict()  # joint coordinates, as the other designs' rows
            continue
        s = first.at_rate(float(rate), rate_rule=rule)
        if s.report.sampled is not None:
            min_rate = s.report.sampled.min_rate_hz
        row = _row(
            arm,
            rs,
            s.constants,
            bounds,
            float(rate),
            bound_deg,
            list(s.report.rate_warnings),
            loop,
            gain_limit,
            t_final,
            window,
            substeps,
            design,
            choice,
            actuators,
        )
        row["bound_status"] = s.bound_status
        rows.append(row)
    settings = {
        "mode": "sampled (zero-order-hold torque, plant RK4 between samples)"
        if choice.kind == "pinocchio"
        else f"sampled (zero-order-hold torque, MuJoCo {choice.integrator} between samples)",
        "plant": choice.describe(),
        "substeps": substeps,
        "t_final_s": t_final,
        "start": rs.notes.get("q0", "at rest"),
        "gain_limit": gain_limit,
        **loop.describe(),
    }
    return RateSweep(arm.name, float(bound_deg), design, base, bounds, min_rate, settings, rows)


def _run_at_rate(
    plant: RobotModel,
    setup: RobotSetup,
    rate: float,
    bound_deg: float,
    loop: Any,
    gain_limit: bool,
    t_final: float,
    window: tuple[float, float] | None,
    substeps: int,
    actuators: bool | None,
    choice: PlantChoice | None,
    *,
    conditioning: str,
    constants: DesignConstants | None = None,
) -> Any:
    """One sampled run at ``rate`` [Hz] under the sweep's loop conditions (a diverging run is reported, not warned)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return run_tracking(
            robot=plant,
            bound_deg=bound_deg,
            constants=constants,
            setup=setup,
            t_final=t_final,
            window=window,
            mode="sampled",
            rate_hz=rate,
            substeps=substeps,
            noise=loop.noise,
            delay_samples=loop.delay if loop.delay_given else None,
            sensing=loop.sensing,
            seed=loop.seed,
            gain_limit=gain_limit,
            plant=choice,
            actuators=actuators,
            conditioning=conditioning,
        )


def _row(
    plant: RobotModel,
    setup: RobotSetup,
    constants: DesignConstants,
    bounds: TubeBounds,
    rate: float,
    bound_deg: float,
    warnings: list[str],
    loop: Any,
    gain_limit: bool,
    t_final: float,
    window: tuple[float, float] | None,
    substeps: int,
    design: str,
    choice: PlantChoice | None = None,
    actuators: bool | None = None,
) -> dict[str, Any]:
    c = constants
    row: dict[str, Any] = {
        "rate_hz": rate,
        "design": design,
        "constants": c.to_dict(),
        "loop_gain_T": sdot_max(bounds, ks_phi=c.k_s * c.Phi, sigma_v=c.sigma_v, sigma_f=c.sigma_f) / (rate * c.Phi),
        "design_warnings": warnings,
        "tube_bounds": bounds.to_dict(),
    }
    try:
        run = _run_at_rate(
            plant, setup, rate, bound_deg, loop, gain_limit, t_final, window, substeps, actuators, choice,
            constants=c, conditioning="none",
        )  # fmt: skip
    except PinadaptError as exc:
        failed = {"max_abs_error_deg": None, "peak_torque_Nm": None, "peak_torque_window_Nm": None}
        return {**row, **failed, "met": False, "reason": str(exc)}
    s = run.summary
    sim = s["params"]["simulation"]
    res = run.result
    in_window = res.window(*s["window_s"])
    peak_window = np.abs(res.u[in_window]).max(axis=0).tolist() if in_window.any() else None
    row.update(
        {
            "max_abs_error_deg": s["max_abs_error_deg"],
            "rms_error_deg": s["rms_error_deg"],
            "peak_torque_Nm": s["peak_torque_Nm"],
            "peak_torque_window_Nm": peak_window,
            "met": s["met"],
            "reason": s["reason"],
            "bound_deg": s["bound_deg"],
            "window_s": s["window_s"],
            "guaranteed_bound_deg": s["params"]["guaranteed_bound_deg"],
            "gain_limit_active_fraction": sim.get("gain_limit_active_fraction"),
            "seed": sim.get("seed"),
            "wall_time_s": s["wall_time_s"],
            "plant": s["plant"],
            "model_mismatch": s["model_mismatch"],
            **_torque_columns(s),
        }
    )
    return row


def _torque_columns(s: dict[str, Any]) -> dict[str, Any]:
    """The per-joint torque figures of a run's summary (pinadapt.sim.torque)."""
    keys = ("peak_torque_over_effort", "peak_torque_rate_over_limit", "chatter_over_effort", "actuator_limits")
    return {k: s.get(k) for k in keys}


def _conditioned_row(
    plant: RobotModel,
    setup: RobotSetup,
    rate: float,
    bound_deg: float,
    loop: Any,
    gain_limit: bool,
    t_final: float,
    window: tuple[float, float] | None,
    substeps: int,
    actuators: bool | None,
    choice: PlantChoice | None = None,
) -> dict[str, Any]:
    """One rate with the conditioned design; the rule's verdict is checked against the run."""
    row: dict[str, Any] = {"rate_hz": rate, "design": "conditioned"}
    try:
        run = _run_at_rate(
            plant, setup, rate, bound_deg, loop, gain_limit, t_final, window, substeps, actuators, choice,
            conditioning="congruence",
        )  # fmt: skip
    except PinadaptError as exc:
        failed = {"max_abs_error_deg": None, "peak_torque_Nm": None, "peak_torque_window_Nm": None}
        return {**row, **failed, "met": False, "reason": str(exc), "design_warnings": [], "rule_feasible": None}
    s = run.summary
    sim = s["params"]["simulation"]
    cd = s["params"]["design"]["conditioned"]
    sd = cd["sampled"] or {}
    c = cd["constants"]
    res = run.result
    in_window = res.window(*s["window_s"])
    feasible = bool(sd.get("feasible"))
    row.update(
        {
            "constants": c,
            "loop_gain_T": sd.get("loop_gain_T"),
            "design_warnings": sd.get("warnings", []),
            "rule_feasible": feasible,
            "bound_status": s["bound_status"],
            "plant": s["plant"],
            "model_mismatch": s["model_mismatch"],
            "rule_checked": "consistent"
            if feasible == bool(s["met"]) or not feasible
            else "rule said feasible, run missed",
            "max_abs_error_deg": s["max_abs_error_deg"],
            "rms_error_deg": s["rms_error_deg"],
            "peak_torque_Nm": s["peak_torque_Nm"],
            "peak_torque_window_Nm": np.abs(res.u[in_window]).max(axis=0).tolist() if in_window.any() else None,
            "met": s["met"],
            "reason": s["reason"],
            "bound_deg": s["bound_deg"],
            "window_s": s["window_s"],
            "guaranteed_bound_deg": s["params"]["guaranteed_bound_deg"],
            "gain_limit_active_fraction": sim.get("gain_limit_active_fraction"),
            "seed": sim.get("seed"),
            "wall_time_s": s["wall_time_s"],
            **_torque_columns(s),
        }
    )
    return row
