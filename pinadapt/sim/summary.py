"""What a run achieved against its spec, as plain data (summary.json).

Errors are reported in degrees for revolute joints; the steady-state window
[t0, t1] is where the spec |e_i| <= bound_i is checked.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from pinadapt._validate import as_array
from pinadapt.errors import DesignConstantError
from pinadapt.sim.result import SimulationResult


def rho_settle_time(t: np.ndarray, rho: np.ndarray, tol: float = 1e-3) -> float:
    """The time [s] after which ρ stays within ``tol`` of its final value (0 if always)."""
    off = np.nonzero(np.abs(rho - rho[-1]) > tol)[0]
    if off.size == 0:
        return float(t[0])
    return float(t[min(int(off[-1]) + 1, t.size - 1)])


def covers_window_end(t: ArrayLike, t1: float) -> bool:
    """True when the record ``t`` (shape (N,) [s], increasing) holds every sample of its grid up to ``t1`` [s].

    The comparison is in samples, not in seconds: a run on the grid t_k = t_0 + kΔ
    (Δ the median sample step) reaches ``t1`` when its last index is at least
    ⌊(t1 - t_0)/Δ⌋, the last grid sample at or before ``t1`` (with a tolerance
    of 10⁻⁶ sample for the rounding of the division). So a window that ends
    between two samples (t1 = 4.28399 s on a 1 ms grid, whose last sample is
    4.283 s) is reached, and a run that stopped one sample short is not. A
    record of one sample reaches ``t1`` only at t[0] >= t1 (within 10⁻⁹ s).
    """
    ts = np.asarray(t, dtype=np.float64)
    if ts.size == 0:
        return False
    if ts.size < 2:
        return bool(ts[-1] >= t1 - 1e-9)
    step = float(np.median(np.diff(ts)))
    if not (math.isfinite(step) and step > 0.0):
        return bool(ts[-1] >= t1 - 1e-9)
    last_needed = math.floor((t1 - float(ts[0])) / step + 1e-6)
    last_held = round((float(ts[-1]) - float(ts[0])) / step)
    return bool(last_held >= last_needed)


def summarize(
    result: SimulationResult,
    *,
    bound_deg: ArrayLike,
    window: tuple[float, float],
    robot: dict[str, Any] | None = None,
    params: dict[str, Any] | None = None,
    Phi: float | None = None,
) -> dict[str, Any]:
    """Summary of one run: the spec, the measured errors, torques, ρ, and every setting.

    Args:
        result: the run.
        bound_deg: |e_i| bound per joint, shape (m,) or scalar [deg].
        window: steady-state window (t0, t1) [s], t0 < t1.
        robot: the plant's description (name, joints, limits).
        params: every design constant, gain and setting used.
        Phi: the boundary layer Φ; with it the summary reports when the
            adaptation (S_Φ > 0) last acted.
    """
    m = result.m
    b = np.broadcast_to(np.asarray(bound_deg, dtype=np.float64), (m,)).copy()
    as_array(b, (m,), "bound_deg")
    t0, t1 = float(window[0]), float(window[1])
    if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1):
        raise DesignConstantError("window", [t0, t1], "0 <= t0 < t1")
    mask = result.window(t0, t1)
    reached = bool(result.completed and mask.any() and covers_window_end(result.t, t1))
    if mask.any():
        max_err = np.degrees(np.abs(result.e[mask]).max(axis=0))
        rms_err = np.degrees(np.sqrt(np.mean(result.e[mask] ** 2, axis=0)))
    else:
        max_err = np.full(m, np.nan)
        rms_err = np.full(m, np.nan)
    met_joint = (max_err <= b) & reached
    reason = None
    if not result.completed:
        reason = result.failure
    elif not reached:
        last = float(result.t[-1])
        reason = f"the run ended at t={last:.6g} s, before the last sample of the window (end {t1:.6g} s)"
    elif not bool(met_joint.all()):
        names = (robot or {}).get("joint_names") or [f"q{i + 1}" for i in range(m)]
        bad = [f"{names[i]} (#{i + 1})" for i in range(m) if not met_joint[i]]
        reason = "joint(s) " + ", ".join(bad) + " exceed the bound in the window"
    info = dict(result.info)
    empty = result.t.size == 0  # a run stopped before its first sample (a robot that never sent a state)
    if empty and reason is None:
        reason = "the run has no samples"
    nan_m = [math.nan] * m
    rho_w = result.rho[mask] if mask.any() else result.rho[-1:]
    adapt_last = None
    if Phi is not None:
        active = np.nonzero(result.norm_S > Phi)[0]
        adapt_last = float(result.t[active[-1]]) if active.size else 0.0
    return {
        "robot": (robot or {}).get("name"),
        "dof": m,
        "joint_names": (robot or {}).get("joint_names"),
        "units": {"error": "deg", "torque": "N*m", "time": "s", "state": "q [rad], qdot [rad/s]"},
        "bound_deg": b.tolist(),
        "window_s": [t0, t1],
        "max_abs_error_deg": max_err.tolist(),
        "rms_error_deg": rms_err.tolist(),
        "met_per_joint": met_joint.tolist(),
        "met": bool(met_joint.all()),
        "reason": reason,
        "peak_torque_Nm": nan_m if empty else np.abs(result.u).max(axis=0).tolist(),
        "rms_torque_Nm": nan_m if empty else np.sqrt(np.mean(result.u**2, axis=0)).tolist(),
        "rho_final": math.nan if empty else float(result.rho[-1]),
        "rho_settled_after_s": math.nan if empty else rho_settle_time(result.t, result.rho),
        "rho_switches_in_window": int(np.sum(np.abs(np.diff(rho_w)) > 0.5)),
        "rho_mean_in_window": math.nan if empty else float(np.mean(rho_w)),
        "adaptation_last_active_s": adapt_last,
        # ‖θ(t_f)‖ of every weight (f̂ and μ̂): zero means the law ran as its fixed-gain part throughout
        "weights_norm_final": float(np.linalg.norm(result.weights_final)) if result.weights_final.size else 0.0,
        "weights_adapted": bool(result.weights_final.size and np.any(result.weights_final != 0.0)),
        "mu_hat_window": [float(result.mu_hat[mask].min()), float(result.mu_hat[mask].max())] if mask.any() else None,
        "max_norm_S_window": float(result.norm_S[mask].max()) if mask.any() else None,
        "completed": result.completed,
        "sim_time_s": info.pop("sim_time_s", None),
        "wall_time_s": info.pop("wall_time_s", None),
        "robot_model": robot,
        "params": {**(params or {}), "simulation": info},
    }
