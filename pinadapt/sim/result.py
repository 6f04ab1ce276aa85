"""The time series of one closed-loop run, and its .npz form.

Layout (one for every array): time-major, shape (N,) for scalars and (N, m)
for per-joint signals, N = len(t). Units: t in s, q/q_d/e in rad, q̇ in rad/s,
u in N·m, S in rad/s (for r_i = 2, S = ė + λe); ρ and μ̂ as in the paper.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._atomic import atomic_file, json_text

FloatArray = NDArray[np.float64]

SERIES = ("t", "q", "qdot", "q_d", "qdot_d", "e", "S", "norm_S", "u", "rho", "mu_hat", "f_hat")


@dataclass
class SimulationResult:
    """Time series t, q, q̇, q_d, q̇_d, e = q - q_d, S, ‖S‖, u, ρ, μ̂, f̂.

    ``info`` holds the run's settings (mode, solver, tolerances, rates,
    wall time) as plain data.
    """

    t: FloatArray
    q: FloatArray
    qdot: FloatArray
    q_d: FloatArray
    qdot_d: FloatArray
    e: FloatArray
    S: FloatArray
    norm_S: FloatArray
    u: FloatArray
    rho: FloatArray
    mu_hat: FloatArray
    f_hat: FloatArray
    weights_final: FloatArray
    info: dict[str, Any] = field(default_factory=dict)
    completed: bool = True
    failure: str | None = None

    @property
    def m(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    def window(self, t0: float, t1: float) -> NDArray[np.bool_]:
        """Boolean mask of samples with t0 <= t <= t1."""
        return (self.t >= t0) & (self.t <= t1)

    def save_npz(self, path: str | Path) -> Path:
        """Write every series plus ``info`` (as JSON text) to ``path`` (.npz).

        Written to a temporary name first and renamed, so an interrupted
        write never leaves a complete-looking file.
        """
        p = Path(path)
        arrays = {name: getattr(self, name) for name in SERIES}
        arrays["weights_final"] = self.weights_final
        with atomic_file(p, "wb") as fh:  # a unique temporary name, no symlink followed (pinadapt._atomic)
            # strict JSON (NaN and inf as null, as in summary.json): any JSON reader can parse it
            np.savez_compressed(fh, **arrays, info=np.array(json_text(self.info, indent=None)))
        return p

    @classmethod
    def load_npz(cls, path: str | Path) -> SimulationResult:
        """Read a file written by :meth:`save_npz`."""
        with np.load(path, allow_pickle=False) as data:
            arrays: dict[str, Any] = {name: np.asarray(data[name]) for name in SERIES}
            info = json.loads(str(data["info"]))
            return cls(**arrays, weights_final=np.asarray(data["weights_final"]), info=info)
