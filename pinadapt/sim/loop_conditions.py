"""What a real digital loop adds to the ideal sampled loop: measurement noise and latency.

:class:`LoopConditions` is a frozen record of them, with the seed of the noise
generator (drawn and recorded when not given, so every noisy run can be
repeated). Used by :func:`pinadapt.sim.simulate.simulate` in sampled mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import as_array, nonnegative
from pinadapt.errors import DesignConstantError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LoopConditions:
    """Measurement noise, torque delay and seed of one sampled run.

    Attributes:
        noise: (σ_q [rad], σ_q̇ [rad/s]) of white Gaussian noise on q and q̇, or None.
        delay: samples between computing a torque and the plant receiving it.
        seed: seed of the noise generator (None without noise).
    """

    noise: tuple[float, float] | None
    delay: int
    seed: int | None
    delay_given: bool = True
    sensing: Any = None  # a pinadapt.control.sensing.Sensing for the runs, or None (the default sensing)

    def generator(self) -> np.random.Generator | None:
        """A fresh generator seeded with :attr:`seed` (None without noise)."""
        return None if self.noise is None else np.random.default_rng(self.seed)

    def measure(
        self, q: FloatArray, qdot: FloatArray, rng: np.random.Generator | None
    ) -> tuple[FloatArray, FloatArray]:
        """The measured (q, q̇), each shape (m,): the true values plus noise, if any."""
        if self.noise is None or rng is None:
            return q, qdot
        return q + self.noise[0] * rng.standard_normal(q.size), qdot + self.noise[1] * rng.standard_normal(q.size)

    def describe(self) -> dict[str, Any]:
        """Plain data for summaries."""
        return {
            "measurement_noise": None
            if self.noise is None
            else {"q_std_rad": self.noise[0], "qdot_std_rad_s": self.noise[1], "kind": "white Gaussian"},
            "delay_samples": self.delay,
            "seed": self.seed,
        }


def loop_conditions(
    *, mode: str, noise: tuple[float, float] | None = None, delay_samples: int | None = 0, seed: int | None = None
) -> LoopConditions:
    """Validate the options; draw a seed when there is noise and none is given.

    Raises:
        DesignConstantError: a negative or non-integer delay or seed, a
            negative noise level, or noise/delay outside ``mode="sampled"``.
    """
    given = delay_samples is not None
    if delay_samples is None:  # not asked: the loop's sensing decides (pinadapt.control.sensing)
        delay_samples = 0
    if isinstance(delay_samples, bool) or int(delay_samples) != delay_samples or delay_samples < 0:
        raise DesignConstantError("delay_samples", delay_samples, "an integer >= 0")
    sd: tuple[float, float] | None = None
    if noise is not None:
        arr = as_array(noise, (2,), "noise")
        sd = (nonnegative(arr[0], "noise[0] (σ_q)"), nonnegative(arr[1], "noise[1] (σ_q̇)"))
    if mode != "sampled" and (sd is not None or delay_samples):
        raise DesignConstantError("noise/delay_samples", (noise, delay_samples), "used only with mode='sampled'")
    if seed is not None and (isinstance(seed, bool) or int(seed) != seed or seed < 0):
        raise DesignConstantError("seed", seed, "an integer >= 0 or None")
    if sd is not None and seed is None:
        seed = int(np.random.SeedSequence().generate_state(1)[0])  # drawn, then recorded and printed
    return LoopConditions(sd, int(delay_samples), None if seed is None else int(seed), given)
