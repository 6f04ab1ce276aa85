"""Per-joint facts of a run on an arm, as plain data for summary.json and the printed report.

* :func:`joint_table`: which joint is which: index, name, limits, units, and
  where each sits in the state x and in the torque u.
* :func:`torque_report`: peak and RMS |τ_i| against the URDF's effort limits,
  and, when torques were saturated at those limits, the fraction of samples
  at the limit per joint.
* :func:`region_report`: did x(t) stay inside the operating region Ω (the
  tube the networks were placed for and ψ_f, ψ_μ were estimated over)?
  Theorem 2's guarantee assumes it does.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt.sim.result import SimulationResult

FloatArray = NDArray[np.float64]

#: The state layout, spelled out once for every summary.
STATE_LAYOUT = (
    "x = [q_1, qdot_1, q_2, qdot_2, ..., q_m, qdot_m] (the paper's order; joint i as in joint_names[i-1]); "
    "q in rad, qdot in rad/s; torque u = [tau_1, ..., tau_m] in N*m; errors e = q - q_d reported in degrees"
)


def _finite_or_none(values: ArrayLike) -> list[float | None]:
    return [float(v) if math.isfinite(v) and v > 0 else None for v in np.asarray(values, dtype=np.float64)]


def joint_table(robot: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per joint from :meth:`RobotModel.describe`: index (1-based), name, limits, indices in x and u."""
    rows = []
    continuous = robot.get("continuous") or [False] * len(robot["joint_names"])
    for i, name in enumerate(robot["joint_names"]):
        rows.append(
            {
                "index": i + 1,
                "name": name,
                "x_index_q": 2 * i,
                "x_index_qdot": 2 * i + 1,
                "u_index": i,
                "continuous": bool(continuous[i]),
                "lower_rad": None if continuous[i] else robot["lower_limit_rad"][i],  # continuous: no limits
                "upper_rad": None if continuous[i] else robot["upper_limit_rad"][i],
                "velocity_limit_rad_s": _finite_or_none(robot["velocity_limit_rad_s"])[i],
                "effort_limit_Nm": _finite_or_none(robot["effort_limit_Nm"])[i],
            }
        )
    return rows


def torque_report(result: SimulationResult, effort_limit: ArrayLike, *, saturated: bool) -> dict[str, Any]:
    """Peak and RMS |τ_i| [N·m] against the effort limits, and how often each joint sat at its limit.

    Args:
        result: the run (``u`` is the torque the plant received, after any saturation).
        effort_limit: per joint [N·m]; 0, negative or non-finite means none.
        saturated: whether the run clipped torques at the limits (``--saturate``).
    """
    u = result.u
    limit = np.asarray(effort_limit, dtype=np.float64)
    has = np.isfinite(limit) & (limit > 0)
    if u.shape[0] == 0:  # a run stopped before its first sample
        u = np.full((1, limit.size), np.nan)
    peak = np.abs(u).max(axis=0)
    rms = np.sqrt(np.mean(u**2, axis=0))
    ratio = [float(p / lim) if h else None for p, lim, h in zip(peak, limit, has, strict=True)]
    over = [float(np.mean(np.abs(u[:, i]) > limit[i])) if has[i] else None for i in range(u.shape[1])]
    out: dict[str, Any] = {
        "peak_Nm": peak.tolist(),
        "rms_Nm": rms.tolist(),
        "effort_limit_Nm": _finite_or_none(limit),
        "peak_over_limit": ratio,
        "fraction_above_limit": over,
        "saturate": bool(saturated),
        "saturated_fraction": None,
        "samples": int(result.u.shape[0]),
    }
    if saturated:
        at = np.abs(u) >= limit[None, :] * (1.0 - 1e-12)
        out["saturated_fraction"] = [float(np.mean(at[:, i])) if has[i] else None for i in range(u.shape[1])]
        out["fraction_above_limit"] = [0.0 if h else None for h in has]
    return out


def region_report(result: SimulationResult, tube_radius: ArrayLike | None) -> dict[str, Any] | None:
    """How far x(t) strayed from y_d(t), in units of the tube half-widths ρ_k (<= 1: inside Ω).

    Returns None for networks without a tube (user layouts).
    """
    if tube_radius is None or result.t.size == 0:  # no tube, or no sample
        return None
    rho = np.asarray(tube_radius, dtype=np.float64)
    dev = np.empty((result.t.size, rho.size))
    dev[:, 0::2] = np.abs(result.q - result.q_d) / rho[0::2]
    dev[:, 1::2] = np.abs(result.qdot - result.qdot_d) / rho[1::2]
    outside = np.any(dev > 1.0, axis=1)
    last = float(result.t[np.nonzero(outside)[0][-1]]) if outside.any() else None
    return {
        "tube_radius_x_order": rho.tolist(),
        "max_deviation_over_radius": dev.max(axis=0).tolist(),
        "fraction_outside": float(np.mean(outside)),
        "last_outside_s": last,
        "inside_throughout": not bool(outside.any()),
    }
