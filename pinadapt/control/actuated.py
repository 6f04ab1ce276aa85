"""A sampled controller that knows what reached the arm: conditioning, a command filter, actuator limits.

:class:`ActuatedLoop` wraps a digital law (the paper's
:class:`~pinadapt.control.digital.DigitalController`, or any law in a
:class:`~pinadapt.control.interface.ForwardEulerLoop`) for an arm whose drive
clips the torque at E_i and limits its rate to R_i
(:class:`~pinadapt.plant.actuators.ActuatorModel` is that drive on the plant
side; this module gets the same limits as plain arrays). Per sample:

1. **Conditioning** (constant congruence scaling, chosen offline from the
   model: :mod:`pinadapt.design.conditioned`). The law sees z = P q, ż = P q̇
   and the reference in the same coordinates, and its output v is the torque
   in those coordinates: τ = P v, P = D^{1/2} symmetric positive definite. The
   plant in z is z̈ = P M⁻¹(q) P v + P f: its input gain B_z = P M⁻¹ P is
   symmetric and, for D near M(q) along the motion, well conditioned. The
   paper's law and its design apply unchanged in z. P = I is no scaling.
2. **Command filter** (optional): a first-order low-pass of time constant
   τ_c on the command, τ_f = τ_{k-1} + α (P v - τ_{k-1}), α = 1 - exp(-T/τ_c),
   with the filter's state the torque last applied (so it cannot wind up).
3. **What reaches the arm**: τ_k = τ_{k-1} + s (clip(τ_f, ±E) - τ_{k-1}) with one
   factor s = min(1, min_i R_i T / |clip(τ_f,i, ±E_i) - τ_{k-1,i}|) for every joint
   (a joint held at its effort limit asks no step, so it does not slow the others): the rate
   limit shortens the step along the commanded direction instead of clipping each
   joint's step on its own, which would turn the increment (in z, P⁻¹Δτ, a vector
   whose joints are coupled through P) towards another direction, one the loop's
   gain analysis does not cover; scaling it only lowers the loop gain, by s ∈ (0, 1].
   Measured: with per-joint clipping ``pinadapt run --robot examples/planar3.urdf
   --starts 2`` diverged in its first member (a start 0.01 rad off); with the common
   factor the gallery (docs/gallery.md) has it within ±1° in all 8 members. Each
   joint's step is still within R_i T, so the drive's own limiter does not act on it.
   Commands reach the plant in order (with or without ``input_delay``), so this is
   exactly the torque the drive will apply for this command; the loop sends τ_k (a
   torque the actuator can give) and tells the gain estimator B̂ the input that was
   applied, v_a = P⁻¹ τ_k, not the unclipped one.
4. **Adaptation frozen while a limit acts** (``adaptation="frozen"``, the
   default): if some joint's τ_k differs from τ_f, the weight update of this
   sample ((54a-b) or the law's own) is undone. Saturation then adds no term
   to the parameter part of the Lyapunov function; it enters the error
   dynamics only, as a bounded input S_1ᵀ B (v_a - v) (docs/actuators.md).
   ``adaptation="free"`` keeps the law's update from the unclipped command.
5. **Learned feedforward** (optional, ``feedforward`` = c_ff > 0): the torque in z
   gets v_ff = -c_ff (f̂(x) - z̈_d), with z̈_d = P q̈_d the desired acceleration and f̂
   the network's estimate of f (47a); the feedback part λė of v (10) stays with the
   law. In z the input gain B_z = P M⁻¹ P is I at the mean mass matrix D, so c_ff = 1
   is the certainty-equivalence feedforward with the nominal gain ĝ = 1: what the
   networks learn reaches the arm in every direction, not only along S as in (51).
   The derivation and what it costs the theorem: docs/real-loop.md.

The wrapped law's recorded terms (S, f̂, μ̂, ...) are in z.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, positive
from pinadapt.control.controller import ControlTerms
from pinadapt.errors import DesignConstantError

FloatArray = NDArray[np.float64]

__all__ = ["ADAPTATION_MODES", "ActuatedLoop", "DigitalLaw"]

#: What the adaptation does while an actuator limit acts.
ADAPTATION_MODES = ("frozen", "free")


class DigitalLaw(Protocol):
    """What :class:`ActuatedLoop` needs of the wrapped digital law."""

    weights: FloatArray
    last: ControlTerms | None

    def _step(self, x: FloatArray, desired: FloatArray) -> FloatArray: ...

    def describe(self) -> dict[str, Any]: ...


class ActuatedLoop:
    """A digital law behind conditioning, a command filter and the arm's actuator limits (module docstring).

    Args:
        law: the digital law (``DigitalController`` or ``ForwardEulerLoop``), working in z.
        sample_time: T [s].
        effort: E_i [N·m], shape (m,).
        rate: R_i [N·m/s], shape (m,).
        enforced: False: the limits are not applied (the unlimited arm).
        scale: P = D^{1/2}, shape (m, m), symmetric positive definite; None = identity.
        filter_time: τ_c [s] of the command low-pass; 0 = none.
        adaptation: ``"frozen"`` or ``"free"`` while a limit acts.
        feedforward: c_ff >= 0 of the learned feedforward v_ff = -c_ff (f̂ - z̈_d) (item 5 of the
            module docstring; c_ff = 1/ĝ with ĝ = 1 the nominal input gain in z); 0 = none.
    """

    def __init__(
        self,
        law: DigitalLaw,
        *,
        sample_time: float,
        effort: ArrayLike,
        rate: ArrayLike,
        enforced: bool = True,
        scale: ArrayLike | None = None,
        filter_time: float = 0.0,
        adaptation: str = "frozen",
        feedforward: float = 0.0,
    ) -> None:
        self.law = law
        self.sample_time = positive(sample_time, "sample_time")
        self.effort = as_array(effort, (np.size(effort),), "effort", finite=False)  # inf: no limit
        m = self.effort.size
        self.rate = as_array(rate, (m,), "rate", finite=False)
        self.enforced = bool(enforced)
        P = np.eye(m) if scale is None else as_array(scale, (m, m), "scale")
        if not np.allclose(P, P.T) or np.linalg.eigvalsh(P)[0] <= 0:
            raise DesignConstantError("scale", "P", "symmetric positive definite (P = D^(1/2))")
        self.scale = P
        self.scale_inv = np.linalg.inv(P)
        self.filter_time = float(filter_time)
        if not self.filter_time >= 0.0:
            raise DesignConstantError("filter_time", filter_time, ">= 0 s")
        self._alpha = 1.0 if self.filter_time == 0.0 else 1.0 - math.exp(-self.sample_time / self.filter_time)
        if adaptation not in ADAPTATION_MODES:
            raise DesignConstantError("adaptation", adaptation, f"one of {ADAPTATION_MODES}")
        self.adaptation = adaptation
        ff = float(feedforward)
        if not (math.isfinite(ff) and ff >= 0.0):
            raise DesignConstantError("feedforward", feedforward, ">= 0 (1/ĝ, the nominal input gain's inverse)")
        self.feedforward = ff
        self._tau = np.zeros(m)
        # [samples, limited samples] and the last sample's limited joints: arrays, so that the compiled
        # step of the controller object (pinadapt.deploy) updates them in place
        self._counts = np.zeros(2, dtype=np.int64)
        self._limited = np.zeros(m, dtype=bool)

    @property
    def samples(self) -> int:
        """Samples stepped since the last reset."""
        return int(self._counts[0])

    @samples.setter
    def samples(self, value: int) -> None:
        self._counts[0] = value

    @property
    def limited_samples(self) -> int:
        """Samples at which a drive limit acted (some joint's τ_k differs from τ_f)."""
        return int(self._counts[1])

    @limited_samples.setter
    def limited_samples(self, value: int) -> None:
        self._counts[1] = value

    @property
    def last_limited(self) -> NDArray[np.bool_]:
        """The joints a limit acted on at the last sample, shape (m,) (a copy)."""
        return self._limited.copy()

    @last_limited.setter
    def last_limited(self, value: ArrayLike) -> None:
        self._limited[:] = value

    @property
    def weights(self) -> FloatArray:
        """θ of the wrapped law."""
        return self.law.weights

    @property
    def last(self) -> ControlTerms | None:
        """The wrapped law's terms at the last step (in z)."""
        return self.law.last

    @property
    def estimator(self) -> Any:
        """The wrapped law's gain estimator, if any."""
        return getattr(self.law, "estimator", None)

    def step(self, t: float, x: ArrayLike, desired: ArrayLike) -> FloatArray:
        """One sample: the torque [N·m] to send (one the actuator can give), shape (m,)."""
        m = self.effort.size
        xa = as_array(x, (2 * m,), "x", finite=False)
        da = np.asarray(desired, dtype=np.float64)
        return self._step(xa, da)

    def _step(self, x: FloatArray, desired: FloatArray) -> FloatArray:
        P = self.scale
        z = np.empty_like(x)
        z[0::2] = P @ x[0::2]
        z[1::2] = P @ x[1::2]
        dz = P @ desired
        frozen = self.law.weights.copy() if self.adaptation == "frozen" else None
        v = self.law._step(z, dz)
        if self.feedforward:
            terms = self.law.last
            if terms is not None:
                v = v - self.feedforward * (terms.f_hat - dz[:, -1])  # -c_ff (f̂ - ÿ_d) in z
        tau_v = P @ v
        command = tau_v if self._alpha == 1.0 else self._tau + self._alpha * (tau_v - self._tau)
        tau = self.apply_limits(command, self._tau)
        limited = np.abs(tau - command) > 1e-12 * self.effort
        self.samples += 1
        self.last_limited = limited
        if limited.any():
            self.limited_samples += 1
            if frozen is not None:
                self.law.weights[:] = frozen
        self._tell_applied(self.scale_inv @ tau)
        self._tau[:] = tau  # in place: the compiled step of the controller object holds this array
        return tau.copy()

    def apply_limits(self, command: FloatArray, previous: FloatArray) -> FloatArray:
        """The torque the drive applies for ``command`` after ``previous`` (module docstring, item 3)."""
        if not self.enforced:
            return np.array(command, dtype=np.float64)
        step = self.rate * self.sample_time
        d = np.clip(command, -self.effort, self.effort) - previous  # towards the command the drive can hold
        s = 1.0  # the common factor of item 3 (one loop, in the compiled step's order)
        for i in range(d.size):
            a = abs(float(d[i]))
            if a > step[i] and step[i] / a < s:
                s = step[i] / a
        return previous + s * d

    def _tell_applied(self, v_applied: FloatArray) -> None:
        """Replace the input the wrapped law's gain estimator was told by the one applied (in z)."""
        est = self.estimator
        if est is None:
            return
        pending = getattr(self.law, "_pending", None)
        if pending:  # input_delay > 0: the newest queued input is this sample's
            pending[-1] = v_applied
        else:
            est.replace_last_applied(v_applied)

    def reset(self) -> None:
        """Back to rest: zero torque, the law's own reset."""
        self._tau[:] = 0.0
        self.limited_samples = self.samples = 0
        reset = getattr(self.law, "reset", None)
        if callable(reset):
            reset()

    def describe(self) -> dict[str, Any]:
        """The loop's settings as plain data."""
        return {
            **self.law.describe(),
            "actuated": {
                "applied_torque_feedback": "the gain estimator learns from the torque the actuator applies",
                "adaptation_while_limited": self.adaptation,
                "command_filter_s": self.filter_time,
                "feedforward": "none"
                if not self.feedforward
                else f"v_ff = -{self.feedforward:g} (f_hat - zdd_d): the learned f_hat and the desired acceleration "
                "through the nominal input gain in z",
                "scaling": "none" if np.allclose(self.scale, np.eye(self.effort.size)) else "congruence z = P q",
                "scale_P": self.scale.tolist(),
                "limits_enforced": self.enforced,
                "limited_fraction": self.limited_samples / self.samples if self.samples else 0.0,
            },
        }
