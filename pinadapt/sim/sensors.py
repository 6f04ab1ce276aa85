"""The measurements a simulated arm gives its controller: the plant side of :class:`~pinadapt.control.sensing.Sensing`.

Per sample, from the true angle q: q_m = Δq round((q + σ_q n)/Δq), n ~ N(0, I)
(numpy's ``default_rng(seed)``), and the velocity a drive reports, the finite
difference q̇_m = (q_m,k - q_m,k-1)/T. Before the first sample the previous
reading is taken as the quantised q(0) - q̇(0) T, so the first difference reads
the initial velocity. The controller low-passes q̇_m
(:class:`~pinadapt.control.sensing.VelocityFilter`). With ideal sensing the true
state is passed through. The latency is the simulator's: the torque computed at
sample k is applied from sample k + d.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.control.sensing import Sensing

FloatArray = NDArray[np.float64]

__all__ = ["SensorModel"]


class SensorModel:
    """Quantised, noisy angles and their finite difference (module docstring).

    Args:
        sensing: the loop's sensing.
        sample_time: T [s].
        seed: the noise generator's seed (None: drawn, then recorded in :attr:`seed`).
    """

    def __init__(self, sensing: Sensing, sample_time: float, seed: int | None = None) -> None:
        self.sensing = sensing
        self.sample_time = float(sample_time)
        if seed is None and not sensing.ideal and sensing.noise_q_rad > 0:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._prev: FloatArray | None = None

    def _quantise(self, q: FloatArray) -> FloatArray:
        dq = self.sensing.encoder_rad
        return q if dq == 0.0 else np.round(q / dq) * dq

    def reset(self, q0: FloatArray, qdot0: FloatArray) -> None:
        """Start at the true (q(0), q̇(0)); the generator restarts from the seed."""
        self._rng = np.random.default_rng(self.seed)
        self._prev = self._quantise(np.asarray(q0, dtype=np.float64) - self.sample_time * np.asarray(qdot0))

    def measure(self, q: FloatArray, qdot: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(q_m, q̇_m), each shape (m,), for the true (q, q̇)."""
        if self.sensing.ideal:
            return q, qdot
        s = self.sensing
        noisy = q + s.noise_q_rad * self._rng.standard_normal(q.size) if s.noise_q_rad > 0 else q
        qm = self._quantise(noisy)
        prev = self._prev if self._prev is not None else self._quantise(q - self.sample_time * qdot)
        vm = (qm - prev) / self.sample_time
        self._prev = qm
        return qm, vm

    def describe(self) -> dict[str, Any]:
        return {**self.sensing.to_dict(), "seed": self.seed}
