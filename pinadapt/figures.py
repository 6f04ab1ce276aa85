"""PNG figures of a run (matplotlib, Agg backend): the paper's Figs. 2-7 and torques.

* ``tracking_error.png``: e_i(t) per joint in degrees with ±bound dashed and
  the steady-state window shaded (Figs. 2, 3, 5, 6).
* ``rho.png``: ρ(t) (Figs. 4, 7).
* ``torque.png``: τ_i(t) [N·m], with the effort limits dashed when given.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinadapt.result import SimulationResult


def _pyplot():  # lazily, with a backend that needs no display
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    tmp = path.with_name(path.stem + ".part.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)
    return path


def write_figures(
    result: SimulationResult,
    out_dir: str | Path,
    *,
    bound_deg: Sequence[float],
    window: tuple[float, float],
    joint_names: Sequence[str] | None = None,
    effort_limit: Sequence[float] | None = None,
    title: str = "",
) -> list[Path]:
    """Write the figures into ``out_dir``; returns their paths."""
    plt = _pyplot()
    out = Path(out_dir)
    m = result.m
    names = list(joint_names) if joint_names else [f"joint {i + 1}" for i in range(m)]
    t = result.t
    paths = []

    fig, axes = plt.subplots(m, 1, figsize=(7.5, 2.2 * m + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        e = np.degrees(result.e[:, i])
        ax.axvspan(window[0], window[1], color="0.92", label="steady-state window")
        ax.plot(t, e, color="C0", lw=1.2, label=f"e{i + 1} = q{i + 1} - q_d{i + 1}")
        ax.axhline(bound_deg[i], color="C3", ls="--", lw=1.0, label=f"±{bound_deg[i]:g}° bound")
        ax.axhline(-bound_deg[i], color="C3", ls="--", lw=1.0)
        lim = 4.0 * bound_deg[i]
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{names[i]}\nerror [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[0, 0].set_title((title + ": " if title else "") + "tracking error (y-axis clipped at ±4× bound)")
    axes[-1, 0].set_xlabel("time [s]")
    paths.append(_save(fig, out / "tracking_error.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7.5, 2.6))
    ax.axvspan(window[0], window[1], color="0.92", label="steady-state window")
    ax.plot(t, result.rho, color="C2", lw=1.2, label="ρ(t) (56)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("ρ [-]")
    ax.set_title((title + ": " if title else "") + "switching function ρ(t)")
    ax.grid(alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    paths.append(_save(fig, out / "rho.png"))
    plt.close(fig)

    fig, axes = plt.subplots(m, 1, figsize=(7.5, 2.0 * m + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(t, result.u[:, i], color="C1", lw=1.0, label=f"τ{i + 1}")
        if effort_limit is not None and np.isfinite(effort_limit[i]) and effort_limit[i] > 0:
            ax.axhline(effort_limit[i], color="k", ls=":", lw=1.0, label="effort limit (URDF)")
            ax.axhline(-effort_limit[i], color="k", ls=":", lw=1.0)
        ax.set_ylabel(f"{names[i]}\ntorque [N·m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[0, 0].set_title((title + ": " if title else "") + "joint torques")
    axes[-1, 0].set_xlabel("time [s]")
    paths.append(_save(fig, out / "torque.png"))
    plt.close(fig)
    return paths
