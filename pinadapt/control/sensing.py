"""What a real loop measures, and the controller's filter on it.

:class:`Sensing` is the record of a loop's sensing, shared by the plant side
(:mod:`pinadapt.sim.sensors` makes the measurements of a simulated arm from
it) and the controller side (:class:`VelocityFilter`, inside
:class:`~pinadapt.deploy.controller.ArmController`), so the design, the
simulation and a user's loop all read the same numbers:

* ``delay_samples`` d: the torque computed from the state read at sample k
  takes effect at sample k + d (d = 1: one sample of latency, the least any
  real torque loop has).
* ``encoder_rad`` Δq: joint angles are quantised to multiples of Δq (an
  18-bit encoder: 2π/2¹⁸ = 2.40e-5 rad), after ``noise_q_rad`` of white
  Gaussian noise is added (electrical noise, the encoder's interpolation
  error).
* the velocity a drive reports: the finite difference of the quantised angle,
  (q_k - q_{k-1})/T. Its steps are Δq/T (0.024 rad/s at 1 kHz for 18 bits),
  so the controller low-passes it: a first-order filter of cut-off
  ``velocity_filter_hz`` f_v,

      q̇_f,k = q̇_f,k-1 + α (q̇_k - q̇_f,k-1),   α = 1 - exp(-2π f_v T).

  Why 100 Hz by default: the filter's phase lag at the loop's crossover ω_c
  is atan(ω_c / 2π f_v), which the margin rule of
  :mod:`pinadapt.design.margins` charges to the phase margin; at 100 Hz it
  costs 8.5° at ω_c = 100 rad/s while cutting the white part of the
  differentiated noise to √(α/(2-α)) = 0.55 of its raw level. It is also the
  cut-off libfranka uses by default for its own low-pass filters.
* ``ideal``: the exact state (``Sensing.exact()``: no delay either): the
  reference loop of earlier results, never the default.

No part of the controller differentiates a measured signal: the law uses q
and the filtered q̇, and the gain estimator that differentiated q̇ once more is
not used by the margin design (:mod:`pinadapt.design.margins`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.errors import DesignConstantError

FloatArray = NDArray[np.float64]

__all__ = ["ENCODER_18_BIT_RAD", "SENSING_DEFAULTS", "Sensing", "VelocityFilter"]

#: One count of an 18-bit encoder on the joint [rad].
ENCODER_18_BIT_RAD = 2.0 * math.pi / 2**18

#: The default sensing of every sampled loop (module docstring).
SENSING_DEFAULTS: dict[str, Any] = {
    "delay_samples": 1,
    "encoder_rad": ENCODER_18_BIT_RAD,
    "noise_q_rad": 1e-5,
    "velocity_filter_hz": 100.0,
}


@dataclass(frozen=True)
class Sensing:
    """A loop's sensing (module docstring). Frozen: a design and its controller share one.

    Attributes:
        delay_samples: d >= 0, samples between reading the state and the torque taking effect.
        encoder_rad: Δq > 0 [rad], the angle quantum (0: not quantised).
        noise_q_rad: σ_q >= 0 [rad], white Gaussian noise on the angle before quantisation.
        velocity_filter_hz: f_v [Hz] of the controller's low-pass on q̇ (0: none).
        ideal: the exact state (no quantisation, noise or filter: those fields are 0), after
            ``delay_samples`` (0 for the ideal loop of ``--ideal-sensing``).
    """

    delay_samples: int = SENSING_DEFAULTS["delay_samples"]
    encoder_rad: float = SENSING_DEFAULTS["encoder_rad"]
    noise_q_rad: float = SENSING_DEFAULTS["noise_q_rad"]
    velocity_filter_hz: float = SENSING_DEFAULTS["velocity_filter_hz"]
    ideal: bool = False

    def __post_init__(self) -> None:
        d = self.delay_samples
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 0 or d > 1000:
            raise DesignConstantError("delay_samples", d, "a whole number of samples in [0, 1000]")
        object.__setattr__(self, "delay_samples", int(d))
        for name, hi in (("encoder_rad", 0.1), ("noise_q_rad", 0.1), ("velocity_filter_hz", 1e6)):
            v = getattr(self, name)
            try:
                f = float(v)
            except (TypeError, ValueError):
                raise DesignConstantError(name, v, f"a number in [0, {hi:g}]") from None
            if isinstance(v, bool) or not (math.isfinite(f) and 0.0 <= f <= hi):
                raise DesignConstantError(name, v, f"a number in [0, {hi:g}]")
            object.__setattr__(self, name, f)
        object.__setattr__(self, "ideal", bool(self.ideal))
        if self.ideal and (self.encoder_rad or self.noise_q_rad or self.velocity_filter_hz):
            raise DesignConstantError("ideal", True, "Sensing.exact(delay) (no quantisation, noise or filter)")

    @classmethod
    def exact(cls, delay_samples: int = 0) -> Sensing:
        """The exact state (the ideal loop), ``delay_samples`` late (default none)."""
        return cls(delay_samples, 0.0, 0.0, 0.0, True)

    def with_delay(self, delay_samples: int) -> Sensing:
        """The same sensing with another delay."""
        return Sensing(delay_samples, self.encoder_rad, self.noise_q_rad, self.velocity_filter_hz, self.ideal)

    def filter_alpha(self, sample_time: float) -> float:
        """α = 1 - exp(-2π f_v T) of the velocity filter (1: no filter)."""
        if self.velocity_filter_hz == 0.0:
            return 1.0
        return 1.0 - math.exp(-2.0 * math.pi * self.velocity_filter_hz * float(sample_time))

    def velocity_noise(self, sample_time: float) -> float:
        """σ of the filtered velocity's noise [rad/s]: √2 σ_eq/T (the difference of two angles with
        σ_eq² = σ_q² + Δq²/12, the quantisation taken as uniform) times √(α/(2-α)) of the filter."""
        if self.ideal:
            return 0.0
        sq = math.sqrt(self.noise_q_rad**2 + self.encoder_rad**2 / 12.0)
        a = self.filter_alpha(sample_time)
        return math.sqrt(2.0) * sq / float(sample_time) * math.sqrt(a / (2.0 - a))

    def angle_noise(self) -> float:
        """σ of the angle's noise [rad] (noise and quantisation)."""
        return 0.0 if self.ideal else math.sqrt(self.noise_q_rad**2 + self.encoder_rad**2 / 12.0)

    def to_dict(self) -> dict[str, Any]:
        """The summary's ``sensing`` record."""
        out = asdict(self)
        out["velocity"] = (
            "exact"
            if self.ideal
            else "finite difference of the quantised angle, then the controller's first-order low-pass"
            if self.velocity_filter_hz
            else "finite difference of the quantised angle, unfiltered"
        )
        return out

    def text(self) -> str:
        """One line for reports."""
        if self.ideal:
            late = f", {self.delay_samples} sample(s) late" if self.delay_samples else ", no delay"
            return f"ideal (exact state{late}; --ideal-sensing)"
        enc = f"encoder {self.encoder_rad:.3g} rad" if self.encoder_rad else "angles not quantised"
        vel = (
            f"velocity = finite difference low-passed at {self.velocity_filter_hz:g} Hz"
            if self.velocity_filter_hz
            else "velocity = unfiltered finite difference"
        )
        return f"delay {self.delay_samples} sample(s), {enc}, angle noise σ {self.noise_q_rad:.3g} rad, {vel}"


class VelocityFilter:
    """The first-order low-pass on the measured q̇ (module docstring); its state starts at the first sample.

    Args:
        cutoff_hz: f_v [Hz]; 0 passes q̇ through.
        sample_time: T [s].
        m: joints.
    """

    def __init__(self, cutoff_hz: float, sample_time: float, m: int) -> None:
        self.cutoff_hz = float(cutoff_hz)
        self.alpha = 1.0 if self.cutoff_hz == 0.0 else 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * sample_time)
        self._y = np.zeros(int(m))
        self._set = False

    def reset(self, qdot: FloatArray | None = None) -> None:
        """Forget the state (the next sample starts it), or start it at ``qdot``."""
        if qdot is None:
            self._set = False
        else:
            self._y[:] = qdot
            self._set = True

    def __call__(self, qdot: FloatArray) -> FloatArray:
        """q̇_f for the measured q̇, shape (m,) [rad/s]."""
        if self.alpha == 1.0:
            return qdot
        if not self._set:
            self._y[:] = qdot
            self._set = True
        else:
            self._y += self.alpha * (qdot - self._y)
        return self._y.copy()
