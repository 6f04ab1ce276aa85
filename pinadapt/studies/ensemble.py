"""Results as distributions: one set-up run from N perturbed starts, and a design verified by simulation.

A sampled loop is sensitive to rounding: starts 1e-9 rad apart can end with
steady-state errors 0.02° apart at 1 kHz, so one run's max |e| is one draw
from a spread. :func:`run_ensemble` runs a :class:`~pinadapt.design.setup.Setup`
from N starts q0 + δq, δq ~ N(0, σ² I) per joint [rad] (numpy's
``default_rng(seed)``), at rest, and reports per joint the worst, the median,
the best and the spread (worst - best) of max |e_i| in the window, with the
peak and RMS torques. :func:`verify_setup` is the same, worded as the check of
a design: "verified by simulation (N starts)" when every start meets the bound.

Runs go to ``processes`` worker processes (fork; each inherits the set-up, so
nothing is redesigned); with one process or one start they run in this one.
"""

from __future__ import annotations

import multiprocessing
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.design.setup import Setup, setup
from pinadapt.errors import BoundNotHeldError, DesignConstantError, PinadaptError
from pinadapt.studies.experiment import TrackingRun, run_tracking
from pinadapt.trajectories.blend import DEFAULT_BLEND_S

FloatArray = NDArray[np.float64]

#: Defaults of :func:`run_ensemble` (printed with every result).
ENSEMBLE_DEFAULTS: dict[str, Any] = {
    "perturb_start_rad": 0.01,
    "perturb_velocity_rad_s": 0.05,
    "seed": 0,
    "processes": 2,
}


def member_variation(m: int, *, starts: int, sigma_v: float, seed: int) -> tuple[FloatArray, list[int]]:
    """What varies between the members that the blended start does not erase: q̇(0) ~ N(0, σ_v²) per joint
    [rad/s] (``default_rng(seed + 1)``; member 0 at rest) and the sensor-noise seed (``seed + k``)."""
    rng = np.random.default_rng(int(seed) + 1)
    v = rng.normal(0.0, float(sigma_v), size=(int(starts), int(m))) if sigma_v > 0 else np.zeros((int(starts), int(m)))
    v[0] = 0.0
    return v, [int(seed) + k for k in range(int(starts))]


def perturbed_starts(q0: FloatArray, *, starts: int, sigma: float, seed: int) -> FloatArray:
    """N starts q0 + N(0, σ²) per joint [rad], shape (starts, m) (``default_rng(seed)``; σ = 0: all q0)."""
    n = int(starts)
    if isinstance(starts, bool) or n != starts or n < 1:
        raise DesignConstantError("starts", starts, "a whole number >= 1")
    s = float(sigma)
    if not (np.isfinite(s) and s >= 0.0):
        raise DesignConstantError("perturb_start", sigma, ">= 0 and finite [rad]")
    q = np.asarray(q0, dtype=np.float64)
    rng = np.random.default_rng(int(seed))
    return q[None, :] + (rng.normal(0.0, s, size=(n, q.size)) if s > 0 else np.zeros((n, q.size)))


@dataclass
class Ensemble:
    """N runs of one set-up: per-start rows and per-joint statistics (plain data)."""

    robot: str
    joint_names: tuple[str, ...]
    bound_deg: float
    rate_hz: float | None
    starts: int
    perturb_start_rad: float
    seed: int
    rows: list[dict[str, Any]] = field(default_factory=list)

    def _matrix(self, key: str) -> FloatArray:
        m = len(self.joint_names)
        out = np.full((len(self.rows), m), np.nan)
        for k, r in enumerate(self.rows):
            v = r.get(key)
            if v is not None:
                out[k] = [np.nan if x is None else float(x) for x in v]
        return out

    @property
    def n_met(self) -> int:
        return sum(bool(r["met"]) for r in self.rows)

    @property
    def met_all(self) -> bool:
        return self.n_met == len(self.rows)

    def stats(self, key: str = "max_abs_error_deg") -> dict[str, list[float | None]]:
        """Per joint: worst, median, best and spread (worst - best) of ``key`` over the starts (a failed run: inf)."""
        a = self._matrix(key)
        a = np.where(np.isnan(a), np.inf, a)
        worst, best = a.max(axis=0), a.min(axis=0)
        med = np.median(a, axis=0)

        def clean(v: FloatArray) -> list[float | None]:
            return [float(x) if np.isfinite(x) else None for x in v]

        return {"worst": clean(worst), "median": clean(med), "best": clean(best), "spread": clean(worst - best)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the settings, the per-joint statistics and every start's row."""
        return {
            "starts": self.starts,
            "perturb_start_rad": self.perturb_start_rad,
            "perturbation": "q0 + N(0, sigma^2) per joint [rad] (default_rng(seed)); qdot0 ~ N(0, 0.05^2) rad/s per "
            "joint (default_rng(seed + 1), member 0 at rest); sensor-noise seed = seed + member",
            "seed": self.seed,
            "rate_hz": self.rate_hz,
            "bound_deg": self.bound_deg,
            "joint_names": list(self.joint_names),
            "max_abs_error_deg": self.stats("max_abs_error_deg"),
            "peak_torque_Nm": self.stats("peak_torque_Nm"),
            "rms_torque_Nm": self.stats("rms_torque_Nm"),
            "met": self.n_met,
            "met_all": self.met_all,
            "runs": self.rows,
        }

    def lines(self) -> list[str]:
        """The ensemble as printable lines."""
        e = self.stats()
        tq = self.stats("peak_torque_Nm")

        def fmt(v: list[float | None], d: int = 3) -> str:
            return "[" + ", ".join("n/a" if x is None else f"{x:.{d}f}" for x in v) + "]"

        return [
            f"  ensemble: {self.starts} starts, q0 + N(0, σ²) per joint with σ = {self.perturb_start_rad:g} rad, "
            f"seed {self.seed}; {self.n_met} of {self.starts} met ±{self.bound_deg:g} deg",
            f"    max |e| deg per joint: worst {fmt(e['worst'])}, median {fmt(e['median'])}, "
            f"spread {fmt(e['spread'], 4)}",
            f"    peak |τ| N·m per joint: worst {fmt(tq['worst'], 1)}, median {fmt(tq['median'], 1)}",
        ]


_STATE: dict[str, Any] = {}


def _row(run: TrackingRun, k: int, q0: FloatArray) -> dict[str, Any]:
    s = run.summary
    return {
        "start": k,
        "q0_rad": np.asarray(q0).tolist(),
        "qdot0_rad_s": run.result.info.get("qdot0_rad_s"),
        "noise_seed": (s.get("sensing") or {}).get("seed"),
        "max_abs_error_deg": s["max_abs_error_deg"],
        "rms_error_deg": s["rms_error_deg"],
        "peak_torque_Nm": s["peak_torque_Nm"],
        "rms_torque_Nm": s["rms_torque_Nm"],
        "met": bool(s["met"]),
        "reason": s["reason"],
        "wall_time_s": s["wall_time_s"],
    }


def run_setup(s: Setup, *, q0: FloatArray | None = None, **options: Any) -> TrackingRun:
    """One run of ``s`` (its constants, networks, trajectory, window; sampled at ``s.rate_hz``) from ``q0``.

    ``options`` go to :func:`~pinadapt.studies.experiment.run_tracking` (e.g. ``saturate``,
    ``t_final``, ``window``, ``substeps``, ``perturbation``).
    """
    if options.get("t_final") is None:  # the set-up's run (a given t_final without a window: its second half)
        options["t_final"] = s.t_final
        options.setdefault("window", s.window)
    mode = "continuous" if s.rate_hz is None else "sampled"
    kw: dict[str, Any] = {"mode": mode}
    if s.rate_hz is not None:
        kw["rate_hz"] = s.rate_hz
    own = s.trajectory is s.robot_setup.trajectory
    if s.conditioned is not None and options.get("conditioning", "congruence") == "congruence":
        options = {**options, "conditioned": s.conditioned}  # the law in z behind the actuator limits
        options.pop("conditioning", None)
        if s.margins is not None:  # the one controller object (also against a robot: the drive modelled)
            drive = options.get("actuators")
            rate_limit = getattr(drive, "rate", None) if drive not in (None, True, False) else None
            options["arm_controller"] = s.make_controller(
                rate_limit=rate_limit,
                blend_s=DEFAULT_BLEND_S if options.get("blend_s") is None else float(options["blend_s"]),
                adaptation=options.get("adaptation", "frozen"),
                actuators=drive is not False or options.get("robot_server") is not None,
            )
            options["margins"] = s.margins
    return run_tracking(
        robot=s.robot,
        bound_deg=s.bound_deg,
        constants=s.constants,
        sources=s.sources,
        design=s.report.design,
        setup=s.robot_setup,
        trajectory=None if own else s.trajectory,
        mu_kind=s.networks.mu.kind,
        q0=s.q0 if q0 is None else q0,
        bound_status=s.report,
        **kw,
        **options,
    )


def _one(k: int) -> dict[str, Any]:
    s, q0s, options = _STATE["setup"], _STATE["q0s"], dict(_STATE["options"])
    if _STATE.get("qdot0s") is not None:
        options.setdefault("qdot0", _STATE["qdot0s"][k])
        options.setdefault("seed", _STATE["seeds"][k])
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            return _row(run_setup(s, q0=q0s[k], **options), k, q0s[k])
    except PinadaptError as exc:  # a failed start is a row, never a crash of the ensemble
        m = s.robot.m
        empty: list[float | None] = [None] * m
        return {
            "start": k,
            "q0_rad": q0s[k].tolist(),
            "max_abs_error_deg": empty,
            "rms_error_deg": empty,
            "peak_torque_Nm": empty,
            "rms_torque_Nm": empty,
            "met": False,
            "reason": str(exc),
            "wall_time_s": None,
        }


def map_starts(
    s: Setup,
    q0s: FloatArray,
    indices: list[int],
    *,
    processes: int,
    qdot0s: FloatArray | None = None,
    seeds: list[int] | None = None,
    **options: Any,
) -> Any:
    """Start the runs ``indices`` of ``q0s`` (shape (N, m)); returns a callable giving their rows (in order).

    With ``processes`` > 1 the runs go to a fork pool and run while the caller works
    (``pinadapt run`` runs its first start meanwhile); otherwise they run when the
    callable is called.
    """
    _STATE.update(setup=s, q0s=np.asarray(q0s, dtype=np.float64), options=options, qdot0s=qdot0s, seeds=seeds)
    n = min(int(processes), len(indices), os.cpu_count() or 1)
    if n <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        return lambda: [_one(k) for k in indices]
    pool = multiprocessing.get_context("fork").Pool(n)
    pending = pool.map_async(_one, indices, chunksize=1)

    def collect() -> list[dict[str, Any]]:
        try:
            return list(pending.get())
        finally:
            pool.close()
            pool.join()

    return collect


def setup_or_named_bound(robot: Any, *, bound_deg: float, **options: Any) -> tuple[Setup, BoundNotHeldError | None]:
    """``pinadapt.setup(robot, bound_deg=..., **options)``, or, where the design refuses that bound
    (:class:`~pinadapt.errors.BoundNotHeldError`), the set-up at the smallest bound it names, with the refusal."""
    try:
        return setup(robot, bound_deg=bound_deg, **options), None
    except BoundNotHeldError as exc:
        return setup(robot, bound_deg=exc.smallest_bound_deg, **options), exc


def fork_map(fn: Any, tasks: list[Any], processes: int = 2) -> list[Any]:
    """``[fn(t) for t in tasks]`` in a fork pool of ``processes`` workers, in order.

    The pool is closed and joined, never terminated: ``with Pool() as p`` terminates it on exit,
    and terminating can leave a worker waiting forever on the task queue's lock, hanging the
    caller (measured: the test suite once hung there for minutes).
    """
    n = min(int(processes), len(tasks), os.cpu_count() or 1)
    if n <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        return [fn(t) for t in tasks]
    pool = multiprocessing.get_context("fork").Pool(n)
    try:
        return list(pool.map(fn, tasks, chunksize=1))
    finally:
        pool.close()
        pool.join()


def run_ensemble(
    s: Setup,
    *,
    starts: int,
    perturb_start: float | None = None,
    seed: int = ENSEMBLE_DEFAULTS["seed"],
    processes: int = ENSEMBLE_DEFAULTS["processes"],
    **options: Any,
) -> Ensemble:
    """Run ``s`` from ``starts`` perturbed starts (module docstring) and collect the statistics.

    Args:
        s: the set-up (:func:`pinadapt.setup`).
        starts: N >= 1.
        perturb_start: σ [rad] of the per-joint perturbation of q0; default 1e-6 for N > 1, 0 for N = 1.
        seed: the perturbation's seed.
        processes: worker processes (fork), at most N.
        options: for :func:`~pinadapt.studies.experiment.run_tracking`.
    """
    sigma = (ENSEMBLE_DEFAULTS["perturb_start_rad"] if starts > 1 else 0.0) if perturb_start is None else perturb_start
    q0s = perturbed_starts(s.q0, starts=starts, sigma=sigma, seed=seed)
    sv = ENSEMBLE_DEFAULTS["perturb_velocity_rad_s"] if starts > 1 else 0.0
    v0s, seeds = member_variation(s.robot.m, starts=starts, sigma_v=sv, seed=seed)
    rows = map_starts(s, q0s, list(range(int(starts))), processes=processes, qdot0s=v0s, seeds=seeds, **options)()
    return Ensemble(
        s.robot.name,
        tuple(s.robot.joint_names),
        s.bound_deg,
        s.rate_hz,
        int(starts),
        float(sigma),
        int(seed),
        rows,
    )


def verify_setup(
    s: Setup,
    *,
    starts: int,
    perturb_start: float | None = None,
    seed: int = ENSEMBLE_DEFAULTS["seed"],
    processes: int = ENSEMBLE_DEFAULTS["processes"],
    **options: Any,
) -> tuple[Ensemble, str]:
    """Simulate ``s`` offline from N perturbed starts: the ensemble and its verdict as one line.

    The verdict is "verified by simulation (N starts): worst max |e| ... <= bound" when
    every start meets the bound in the window, else "NOT verified: k of N starts miss".
    """
    ens = run_ensemble(s, starts=starts, perturb_start=perturb_start, seed=seed, processes=processes, **options)
    e = ens.stats()
    worst = max((x for x in e["worst"] if x is not None), default=float("inf"))
    if any(x is None for x in e["worst"]):
        worst = float("inf")
    if ens.met_all:
        verdict = f"verified by simulation ({ens.starts} starts): worst max |e| {worst:.3f} deg <= {s.bound_deg:g} deg"
    else:
        verdict = (
            f"NOT verified by simulation: {ens.starts - ens.n_met} of {ens.starts} starts miss "
            f"±{s.bound_deg:g} deg (worst max |e| {worst:.3f} deg)"
        )
    return ens, verdict
