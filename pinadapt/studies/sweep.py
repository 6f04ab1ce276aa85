"""Monte-Carlo robustness campaigns: one sampled-data run per set of sampled conditions.

:func:`prepare_sweep` checks a campaign before anything runs (the robot loads,
has a default trajectory that stays inside its joint limits, and the sampled
initial states do too). :func:`run_task` is one run, executed in a worker
process (or a Dask worker): it rebuilds run i's conditions from (seed, i)
(:func:`~pinadapt.studies.sweep_config.sample_conditions`), perturbs the plant
(:mod:`pinadapt.plant.perturbation`: payload, friction, step torque; the controller
never sees them), and runs :func:`~pinadapt.studies.experiment.run_tracking` in
sampled mode with measurement noise and the run guard. It never raises: a run
that fails is a row with its error text. :func:`summarize_sweep` gives the
fraction that met the spec and the worst case with its conditions.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinadapt.errors import RobotModelError, TrajectoryError
from pinadapt.studies.sweep_config import RunConditions, SweepConfig, sample_conditions

__all__ = ["SweepSetup", "SweepTask", "prepare_sweep", "run_task", "summarize_sweep"]


@dataclass(frozen=True)
class SweepTask:
    """Everything a worker needs for run ``index`` (small and picklable)."""

    robot: str
    lock: tuple[str, ...] | None
    config: SweepConfig
    seed: int
    index: int


@dataclass
class SweepSetup:
    """A checked campaign: the robot's joints, the columns of its rows and their types."""

    robot: str
    joint_names: tuple[str, ...]
    last_link_kg: float
    columns: list[str]
    kinds: dict[str, str]


def prepare_sweep(*, robot: str, lock: list[str] | None, config: SweepConfig) -> SweepSetup:
    """Check the campaign in this process before any file is written or any run starts.

    Raises:
        RobotModelError: the robot cannot be loaded or has no default trajectory and design.
        TrajectoryError: the desired trajectory, or an initial state the ranges allow,
            leaves the robot's joint limits.
    """
    plant, trajectory, _bounds = _setup(robot, None if lock is None else tuple(lock))
    t = np.linspace(0.0, config.t_final_s, 2001)
    q_d = np.stack([trajectory.sample(float(ti))[:, 0] for ti in t])
    lo, hi = plant.lower_limit, plant.upper_limit
    for j, name in enumerate(plant.joint_names):
        k = int(np.argmax(np.maximum(lo[j] - q_d[:, j], q_d[:, j] - hi[j])))
        if not lo[j] <= q_d[k, j] <= hi[j]:
            raise TrajectoryError(
                f"the desired trajectory leaves the joint limits of {name}: q_d = {q_d[k, j]:.4g} rad at "
                f"t = {t[k]:.4g} s, limits [{lo[j]:.4g}, {hi[j]:.4g}] rad"
            )
        start = q_d[0, j] + np.array(config.initial_error_rad)
        if start.min() < lo[j] or start.max() > hi[j]:
            raise TrajectoryError(
                f"initial_error_rad = {list(config.initial_error_rad)} puts {name} at q(0) in "
                f"[{start.min():.4g}, {start.max():.4g}] rad, outside its limits [{lo[j]:.4g}, {hi[j]:.4g}] rad"
            )
    e0_max = float(np.max(np.abs(config.initial_error_rad)))
    if e0_max >= config.guard.max_error_rad:
        raise TrajectoryError(
            f"initial_error_rad reaches {e0_max:g} rad, not inside the guard's max_error_rad = "
            f"{config.guard.max_error_rad:g} rad: every such run would end at once"
        )
    from pinadapt.plant.perturbation import last_link_mass

    names = plant.joint_names
    columns, kinds = row_columns(names, realism=config.plant == "mujoco")
    return SweepSetup(plant.name, names, last_link_mass(plant), columns, kinds)


def row_columns(joint_names: tuple[str, ...], *, realism: bool = False) -> tuple[list[str], dict[str, str]]:
    """The columns of a row and their types (``int``, ``float``, ``bool``, ``str``); with ``realism``
    (a MuJoCo campaign) the per-joint armature, damping and friction loss too."""

    def per_joint(stem: str) -> list[tuple[str, str]]:
        return [(f"{stem}_{j}", "float") for j in joint_names]

    spec = [
        ("index", "int"),
        ("completed", "bool"),
        ("met", "bool"),
        ("reason", "str"),
        ("error", "str"),
        ("rate_hz", "float"),
        *per_joint("e0_rad"),
        *per_joint("edot0_rad_s"),
        ("payload_fraction", "float"),
        ("payload_kg", "float"),
        *per_joint("friction_Nms_rad"),
        ("step_time_s", "float"),
        *per_joint("step_torque_Nm"),
        ("noise_q_rad", "float"),
        ("noise_qdot_rad_s", "float"),
        ("noise_seed", "int"),
        *(
            [*per_joint("armature_kgm2"), *per_joint("damping_Nms_rad"), *per_joint("friction_loss_Nm")]
            if realism
            else []
        ),
        ("Phi", "float"),
        ("lambda", "float"),
        ("k_s", "float"),
        *per_joint("max_abs_error_deg"),
        *per_joint("peak_torque_Nm"),
        *per_joint("peak_torque_over_effort"),
        *per_joint("peak_torque_rate_over_limit"),
        *per_joint("chatter_over_effort"),
        ("wall_time_s", "float"),
    ]
    return [c for c, _ in spec], dict(spec)


# ---------------------------------------------------------------- one run (in a worker)
_local = threading.local()  # Pinocchio's Data is not shared between threads (Dask may run tasks in threads)


def _setup(robot: str, lock: tuple[str, ...] | None) -> tuple[Any, Any, Any]:
    cache: dict[Any, Any] = _local.__dict__.setdefault("cache", {})
    key = (robot, lock)
    if key not in cache:
        from pinadapt.design.sampled import tube_bounds
        from pinadapt.plant.robot import RobotModel
        from pinadapt.studies.experiment import default_trajectory

        if robot.lower().endswith(".xml"):
            raise RobotModelError(
                f"pinadapt sweep takes a robot name or a URDF, not the MJCF {robot} (its payload needs the URDF's "
                "tool frame); an MJCF arm runs with pinadapt run and rates --plant mujoco"
            )
        plant = RobotModel.load(robot, lock=None if lock is None else list(lock))
        trajectory = default_trajectory(plant)
        if trajectory is None:
            raise RobotModelError(
                f"robot {plant.name!r} has {plant.m} joints; `pinadapt sweep` needs a default trajectory and "
                "design (pinadapt.studies.experiment.default_trajectory), which exist only for the two-link arm so far"
            )
        cache[key] = (plant, trajectory, tube_bounds(plant, trajectory))
    return cache[key]


def run_task(task: SweepTask) -> dict[str, Any]:
    """Run ``task`` and return its row; never raises (a failure is a row with ``error``)."""
    started = time.perf_counter()
    row: dict[str, Any] = {"index": task.index, "completed": False, "met": False, "reason": None, "error": None}
    try:
        plant, trajectory, bounds = _setup(task.robot, task.lock)
        from pinadapt.plant.perturbation import last_link_mass

        cond = sample_conditions(
            task.config, seed=task.seed, index=task.index, m=plant.m, last_link_kg=last_link_mass(plant)
        )
        row.update(condition_cells(cond, plant.joint_names))
        row.update(_simulate(task.config, plant, trajectory, bounds, cond))
    except Exception as exc:  # a failed run is a row, never a crash of the sweep
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["wall_time_s"] = time.perf_counter() - started
    return row


def condition_cells(cond: RunConditions, joint_names: tuple[str, ...]) -> dict[str, Any]:
    """The sampled conditions as row cells."""
    cells: dict[str, Any] = {
        "rate_hz": cond.rate_hz,
        "payload_fraction": cond.payload_fraction,
        "payload_kg": cond.payload_kg,
        "step_time_s": cond.step_time_s,
        "noise_q_rad": cond.noise_q_rad,
        "noise_qdot_rad_s": cond.noise_qdot_rad_s,
        "noise_seed": cond.noise_seed,
    }
    for stem, values in (
        ("e0_rad", cond.initial_error_rad),
        ("edot0_rad_s", cond.initial_error_rate_rad_s),
        ("friction_Nms_rad", cond.friction_Nms_rad),
        ("step_torque_Nm", cond.step_torque_Nm),
        *((name, getattr(cond, name)) for name in ("armature_kgm2", "damping_Nms_rad", "friction_loss_Nm")),
    ):
        if not values:  # a Pinocchio campaign has no realism cells
            continue
        cells.update({f"{stem}_{j}": v for j, v in zip(joint_names, values, strict=True)})
    return cells


def _base_setup(plant: Any, bound_deg: float, rate_hz: float, rule: bool) -> Any:
    """:func:`pinadapt.setup` of the robot (the chain of ``pinadapt run``), designed once per worker."""
    from pinadapt.design.setup import setup

    cache: dict[Any, Any] = _local.__dict__.setdefault("designs", {})
    key = (plant.name, plant.m, float(bound_deg), rule)
    if key not in cache:
        cache[key] = setup(plant, bound_deg=bound_deg, rate_hz=rate_hz, rate_rule=rule)
    return cache[key]


def _simulate(config: SweepConfig, plant: Any, trajectory: Any, bounds: Any, cond: RunConditions) -> dict[str, Any]:
    from pinadapt.plant.perturbation import Payload, Perturbation, StepDisturbance
    from pinadapt.studies.experiment import run_tracking

    rule = config.design == "rule"
    conditioned = config.design == "conditioned"  # the one controller object, as `pinadapt run` runs it
    constants = (
        None
        if conditioned
        else _base_setup(plant, config.bound_deg, cond.rate_hz, rule).at_rate(cond.rate_hz, rate_rule=rule).constants
    )
    d0 = trajectory.sample(0.0)
    perturbation = Perturbation(
        payload=Payload(cond.payload_kg) if cond.payload_kg > 0.0 else None,
        friction_Nms_rad=cond.friction_Nms_rad,
        step=StepDisturbance(cond.step_time_s, cond.step_torque_Nm),
    )
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging run is reported, not warned about
        run = run_tracking(
            robot=plant,
            bound_deg=config.bound_deg,
            constants=constants,
            conditioning="congruence" if conditioned else "none",
            trajectory=trajectory,
            t_final=config.t_final_s,
            window=config.window_s,
            mode="sampled",
            rate_hz=cond.rate_hz,
            q0=d0[:, 0] + np.asarray(cond.initial_error_rad),
            qdot0=d0[:, 1] + np.asarray(cond.initial_error_rate_rad_s),
            noise=(cond.noise_q_rad, cond.noise_qdot_rad_s),
            seed=cond.noise_seed,
            perturbation=perturbation,
            guard=config.guard.guard(),
            plant=_plant_choice(config, cond),
        )
    s = run.summary
    constants = run.controller.constants  # the constants in use (the conditioned design's, in z)
    lam = constants.lambda_vector(plant.m)
    cells = {
        "completed": bool(s["completed"]),
        "met": bool(s["met"]),
        "reason": s["reason"],
        "Phi": constants.Phi,
        "lambda": float(max(lam)),
        "k_s": constants.k_s,
    }
    for j, name in enumerate(plant.joint_names):
        cells[f"max_abs_error_deg_{name}"] = s["max_abs_error_deg"][j]
        cells[f"peak_torque_Nm_{name}"] = s["peak_torque_Nm"][j]
        for key in ("peak_torque_over_effort", "peak_torque_rate_over_limit", "chatter_over_effort"):
            values = s.get(key) or []
            cells[f"{key}_{name}"] = values[j] if j < len(values) else None
    return cells


def _plant_choice(config: SweepConfig, cond: RunConditions) -> Any:
    """The engine of a run: Pinocchio, or MuJoCo with the run's armature, damping and friction loss."""
    from pinadapt.plant.engines import PlantChoice

    if config.plant == "pinocchio":
        return None
    return PlantChoice(
        kind="mujoco",
        armature=cond.armature_kgm2,
        damping=cond.damping_Nms_rad,
        friction_loss=cond.friction_loss_Nm,
        integrator=config.integrator,
    )


# ---------------------------------------------------------------- summary
def severity(row: dict[str, Any], joint_names: tuple[str, ...], bound_deg: float) -> float:
    """max_i max|e_i| / bound; +inf for a run that failed, ended early or has no steady-state figure."""
    if row.get("error") or not row.get("completed"):
        return math.inf
    errs = [row.get(f"max_abs_error_deg_{j}") for j in joint_names]
    if any(e is None or not math.isfinite(e) for e in errs):
        return math.inf
    return max(float(e) for e in errs if e is not None) / bound_deg


def summarize_sweep(
    rows: dict[int, dict[str, Any]], *, n: int, joint_names: tuple[str, ...], bound_deg: float
) -> dict[str, Any]:
    """Fraction met, counts of each way of failing, the worst run and its conditions (plain data)."""
    done = [rows[i] for i in sorted(rows) if i < n]
    met = sum(bool(r["met"]) for r in done)
    errored = [r for r in done if r.get("error")]
    ended = [r for r in done if not r.get("error") and not r.get("completed")]
    worst = max(done, key=lambda r: (severity(r, joint_names, bound_deg), -int(r["index"])), default=None)

    def joint_stat(stem: str, fn: Any) -> list[float] | None:
        cols = [[r[f"{stem}_{j}"] for r in done if r.get(f"{stem}_{j}") is not None] for j in joint_names]
        vals = [[v for v in c if math.isfinite(v)] for c in cols]
        return [float(fn(v)) for v in vals] if all(vals) else None

    return {
        "n": n,
        "rows": len(done),
        "missing": [i for i in range(n) if i not in rows],
        "met": met,
        "fraction_met": met / len(done) if done else math.nan,
        "not_met": len(done) - met,
        "errors": len(errored),
        "ended_early": len(ended),
        "median_max_abs_error_deg": joint_stat("max_abs_error_deg", np.median),
        "max_max_abs_error_deg": joint_stat("max_abs_error_deg", np.max),
        "max_peak_torque_Nm": joint_stat("peak_torque_Nm", np.max),
        "max_peak_torque_over_effort": joint_stat("peak_torque_over_effort", np.max),
        "max_peak_torque_rate_over_limit": joint_stat("peak_torque_rate_over_limit", np.max),
        "max_chatter_over_effort": joint_stat("chatter_over_effort", np.max),
        "run_wall_time_s": float(sum(r.get("wall_time_s") or 0.0 for r in done)),
        "worst": worst,
        "worst_severity": None if worst is None else severity(worst, joint_names, bound_deg),
    }
