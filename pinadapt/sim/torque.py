"""What the torque asked of the drive: peak |τ|/E, peak |Δτ|/T over the rate limit, chatter in the window.

Per joint i, over the applied torque samples τ_k (one per control sample, held over T):

* ``peak_torque_over_effort``: max_k |τ_k,i| / E_i;
* ``peak_torque_rate_over_limit``: max_k |τ_{k+1,i} - τ_k,i| / T / R_i;
* ``chatter_over_effort``: max over the steady-state window of
  |τ_{k+1,i} - 2τ_k,i + τ_{k-1,i}| / E_i. A smooth torque that follows the
  motion has almost none; a torque that zig-zags has twice its swing.

Without an effort (or rate) limit the ratio is None. In continuous mode the
recorded samples are the solver's output grid, not a held torque: the rate and
chatter then describe that grid and are reported as such.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["torque_metrics"]


def _ratio(values: FloatArray, limit: FloatArray | None) -> list[float | None]:
    if limit is None:
        return [None] * values.size
    return [float(v / L) if np.isfinite(L) and L > 0 else None for v, L in zip(values, limit, strict=True)]


def torque_metrics(
    t: ArrayLike,
    tau: ArrayLike,
    *,
    window: tuple[float, float],
    effort: ArrayLike | None,
    rate: ArrayLike | None,
    enforced: bool,
) -> dict[str, Any]:
    """The per-joint torque figures (module docstring) of one run, JSON-ready."""
    ts = np.asarray(t, dtype=np.float64)
    u = np.asarray(tau, dtype=np.float64)
    m = u.shape[1]
    E = None if effort is None else np.asarray(effort, dtype=np.float64)
    R = None if rate is None else np.asarray(rate, dtype=np.float64)
    peak = np.abs(u).max(axis=0) if len(u) else np.zeros(m)
    if len(u) > 1:
        dt = np.diff(ts)
        step = np.abs(np.diff(u, axis=0)) / dt[:, None]
        peak_rate = step.max(axis=0)
    else:
        peak_rate = np.zeros(m)
    inside = (ts >= window[0] - 1e-9) & (ts <= window[1] + 1e-9)
    w = u[inside]
    chatter = np.abs(w[2:] - 2 * w[1:-1] + w[:-2]).max(axis=0) if len(w) >= 3 else np.zeros(m)
    return {
        "actuator_limits": {
            "effort_Nm": None if E is None else E.tolist(),
            "rate_Nm_per_s": None if R is None else R.tolist(),
            "enforced": bool(enforced),
        },
        "peak_torque_Nm": peak.tolist(),
        "peak_torque_rate_Nm_per_s": peak_rate.tolist(),
        "chatter_Nm": chatter.tolist(),
        "peak_torque_over_effort": _ratio(peak, E),
        "peak_torque_rate_over_limit": _ratio(peak_rate, R),
        "chatter_over_effort": _ratio(chatter, E),
    }
