"""PNG figures of a run (matplotlib, Agg backend): the paper's Figs. 2-7 and what they leave out.

* ``tracking_error.png``: e_i(t) per joint in degrees with ±bound dashed and
  the steady-state window shaded (Figs. 2, 3, 5, 6).
* ``rho.png``: ρ(t) (Figs. 4, 7).
* ``torque.png``: τ_i(t) [N·m] with the effort limits dotted, and beside it the
  torque rate |Δτ_i|/T [N·m/s] with the rate limit; the title says whether the
  limits were enforced.
* ``norm_S.png``: ‖S‖(t) [rad/s] against the boundary layer Φ (log scale):
  the weights adapt only while ‖S‖ > Φ.
* ``mu.png``: the controller's μ̂(t) against the true μ(X) = S_eᵀ ½(B+Bᵀ) S_e
  (Lemma 1), computed from the plant's B(q) for this plot only (the
  controller never sees it), with b̲ and the ramp of ρ (56).

Every figure shades the steady-state window and carries units and a legend.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._atomic import atomic_file
from pinadapt.control.constants import DesignConstants
from pinadapt.sim.result import SimulationResult

FloatArray = NDArray[np.float64]

WINDOW_STYLE = {"color": "0.92", "label": "steady-state window"}


def true_mu(B: Callable[[FloatArray], FloatArray], q: ArrayLike, S: ArrayLike) -> FloatArray:
    """μ(X) = S_eᵀ ½(B+Bᵀ) S_e along a run (Lemma 1), from the PLANT's B(q): for plots only.

    Args:
        B: the plant's input matrix B(q) = M(q)⁻¹, shape (m, m) [1/(kg·m²)].
        q: joint positions, shape (N, m), rad.
        S: error metric (8), shape (N, m), rad/s. Where ‖S‖ = 0 the direction
            S_e is the controller's default, (1, ..., 1)/√m.

    Returns:
        μ, shape (N,) [1/(kg·m²)].
    """
    qa, Sa = np.asarray(q, dtype=np.float64), np.asarray(S, dtype=np.float64)
    norm = np.linalg.norm(Sa, axis=1, keepdims=True)
    S_e = np.where(norm > 0.0, Sa / np.where(norm > 0.0, norm, 1.0), 1.0 / np.sqrt(Sa.shape[1]))
    out = np.empty(qa.shape[0])
    for k in range(qa.shape[0]):
        Bk = B(qa[k])
        out[k] = S_e[k] @ (0.5 * (Bk + Bk.T)) @ S_e[k]
    return out


def _pyplot() -> Any:  # lazily, with a backend that needs no display
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    with atomic_file(path, "wb") as fh:  # a unique temporary name, no symlink followed (pinadapt._atomic)
        fig.savefig(fh, format="png", dpi=110, bbox_inches="tight")
    return path


def _title(title: str, text: str) -> str:
    return (title + ": " if title else "") + text


#: Every figure :func:`write_figures` can write (a new run removes them all first).
FIGURE_NAMES = ("tracking_error.png", "rho.png", "torque.png", "norm_S.png", "mu.png")


def write_figures(
    result: SimulationResult,
    out_dir: str | Path,
    *,
    bound_deg: Sequence[float],
    window: tuple[float, float],
    joint_names: Sequence[str] | None = None,
    effort_limit: Sequence[float] | None = None,
    title: str = "",
    constants: DesignConstants | None = None,
    mu_true: ArrayLike | None = None,
    rate_limit: Sequence[float] | None = None,
    limits_enforced: bool | None = None,
) -> list[Path]:
    """Write the figures into ``out_dir``; returns their paths.

    ``norm_S.png`` needs ``constants`` (for Φ); ``mu.png`` needs ``constants``
    and ``mu_true`` (shape (N,), see :func:`true_mu`). Each is skipped without.
    """
    plt = _pyplot()
    out = Path(out_dir)
    m = result.m
    names = list(joint_names) if joint_names else [f"joint {i + 1}" for i in range(m)]
    t = result.t
    paths = []

    fig, axes = plt.subplots(m, 1, figsize=(7.5, 2.2 * m + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        e = np.degrees(result.e[:, i])
        ax.axvspan(window[0], window[1], **WINDOW_STYLE)
        ax.plot(t, e, color="C0", lw=1.2, label=f"e{i + 1} = q{i + 1} - q_d{i + 1}")
        ax.axhline(bound_deg[i], color="C3", ls="--", lw=1.0, label=f"±{bound_deg[i]:g}° bound")
        ax.axhline(-bound_deg[i], color="C3", ls="--", lw=1.0)
        lim = 4.0 * bound_deg[i]
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{names[i]}\nerror [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[0, 0].set_title(_title(title, "tracking error (y-axis clipped at ±4× bound)"))
    axes[-1, 0].set_xlabel("time [s]")
    paths.append(_save(fig, out / "tracking_error.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7.5, 2.6))
    ax.axvspan(window[0], window[1], **WINDOW_STYLE)
    ax.plot(t, result.rho, color="C2", lw=1.2, label="ρ(t) (56)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("ρ [-]")
    ax.set_title(_title(title, "switching function ρ(t)"))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2, fontsize=8, frameon=False)  # off the data
    paths.append(_save(fig, out / "rho.png"))
    plt.close(fig)

    fig, axes = plt.subplots(m, 2, figsize=(11.0, 2.0 * m + 0.6), sharex=True, squeeze=False)
    rate = np.abs(np.diff(result.u, axis=0)) / np.diff(t)[:, None] if t.size > 1 else np.zeros((0, m))
    for i in range(m):
        ax, axr = axes[i, 0], axes[i, 1]
        ax.axvspan(window[0], window[1], **WINDOW_STYLE)
        ax.plot(t, result.u[:, i], color="C1", lw=1.0, label=f"τ{i + 1}")
        if effort_limit is not None and np.isfinite(effort_limit[i]) and effort_limit[i] > 0:
            ax.axhline(effort_limit[i], color="k", ls=":", lw=1.0, label="effort limit E (URDF)")
            ax.axhline(-effort_limit[i], color="k", ls=":", lw=1.0)
        ax.set_ylabel(f"{names[i]}\ntorque [N·m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
        axr.axvspan(window[0], window[1], **WINDOW_STYLE)
        if rate.size:
            axr.plot(t[1:], rate[:, i], color="C4", lw=0.8, label=f"|Δτ{i + 1}|/T")
        if rate_limit is not None and np.isfinite(rate_limit[i]) and rate_limit[i] > 0:
            axr.axhline(rate_limit[i], color="k", ls=":", lw=1.0, label="rate limit R")
        axr.set_ylabel("rate [N·m/s]")
        axr.grid(alpha=0.3)
        axr.legend(loc="upper right", fontsize=7, ncol=2)
    state = {True: "limits enforced", False: "limits NOT enforced (unlimited arm)", None: ""}[limits_enforced]
    axes[0, 0].set_title(_title(title, "joint torques" + (f" ({state})" if state else "")))
    axes[0, 1].set_title("torque rate per sample")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    paths.append(_save(fig, out / "torque.png"))
    plt.close(fig)

    if constants is not None:
        paths.append(_norm_s_figure(plt, result, out, window, constants.Phi, title))
        if mu_true is not None:
            paths.append(_mu_figure(plt, result, out, window, constants, np.asarray(mu_true), title))
    return paths


def _norm_s_figure(
    plt: Any, result: SimulationResult, out: Path, window: tuple[float, float], Phi: float, title: str
) -> Path:
    t = result.t
    fig, ax = plt.subplots(figsize=(7.5, 3.0))
    ax.axvspan(window[0], window[1], **WINDOW_STYLE)
    ax.semilogy(t, np.maximum(result.norm_S, 1e-6), color="C0", lw=1.2, label="‖S‖(t), S = ė + λe (8)")
    ax.axhline(Phi, color="C3", ls="--", lw=1.0, label=f"Φ = {Phi:g} rad/s (below: S_Φ = 0, weights frozen)")
    active = result.norm_S > Phi
    if active.any():
        last = float(t[np.nonzero(active)[0][-1]])
        ax.axvline(last, color="0.4", ls=":", lw=1.0, label=f"adaptation last active, t = {last:.3g} s")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("‖S‖ [rad/s] (log)")
    ax.set_title(_title(title, "error metric ‖S‖ against the boundary layer Φ"))
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper right", fontsize=7)
    path = _save(fig, out / "norm_S.png")
    plt.close(fig)
    return path


def _mu_figure(
    plt: Any,
    result: SimulationResult,
    out: Path,
    window: tuple[float, float],
    c: DesignConstants,
    mu_true: FloatArray,
    title: str,
) -> Path:
    """Two panels: the full range, and a zoom on b̲ and the ρ ramp where μ̂ lives."""
    t = result.t
    top = c.b_lower - c.psi_mu
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True, height_ratios=[1, 1.3])
    for ax in axes:
        ax.axvspan(window[0], window[1], **WINDOW_STYLE)
        ramp = f"ρ ramp (56): {top - c.Delta:.3g} < |μ̂| < {top:.3g}"
        ax.axhspan(top - c.Delta, top, color="C2", alpha=0.35, label=ramp)
        ax.plot(t, mu_true, color="C1", lw=1.4, label="true μ(X) = S_eᵀ½(B+Bᵀ)S_e, from the plant model (plot only)")
        ax.plot(t, result.mu_hat, color="C0", lw=1.2, label="μ̂(t), the controller's estimate (47b)")
        ax.axhline(c.b_lower, color="k", ls=":", lw=1.0, label=f"b̲ = {c.b_lower:g} (lower bound of |μ|)")
        ax.set_ylabel("μ [1/(kg·m²)]")
        ax.grid(alpha=0.3)
    lo = min(0.0, float(np.min(result.mu_hat)))
    axes[1].set_ylim(lo - 0.1 * c.b_lower, 2.5 * c.b_lower)
    axes[1].set_title("zoom on b̲ and the ρ ramp", fontsize=9)
    axes[0].legend(loc="upper right", fontsize=7)
    axes[0].set_title(_title(title, "μ̂ against the true μ (which the controller never sees)"))
    axes[-1].set_xlabel("time [s]")
    path = _save(fig, out / "mu.png")
    plt.close(fig)
    return path
