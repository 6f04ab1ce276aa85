"""The interface every controller offers the simulator, and a zero-order-hold loop for any of them.

:func:`~pinadapt.sim.simulate.simulate` drives a controller through two
protocols, the ones :class:`~pinadapt.control.controller.RobustAdaptiveController`
(the paper's (51)) and :class:`~pinadapt.control.digital.DigitalController` already
satisfy:

* :class:`Controller` (continuous time): an immutable law with an internal
  state vector θ (adaptive weights or parameter estimates; empty for a law
  without one). ``weight_rate(x, desired, θ) -> (u, θ̇)`` is the fast path
  the ODE right-hand side calls; ``evaluate(x, desired, θ) -> ControlTerms``
  records what the law computed at a stored sample.
* :class:`SampledController` (a digital loop): ``step(t, x, desired) -> u``
  once per sample period, the torque held until the next call, with the
  mutable θ inside. :class:`ForwardEulerLoop` turns any :class:`Controller`
  into one: u_k from the law at the sample, θ_{k+1} = θ_k + T θ̇_k. The paper's
  controller uses its own :class:`~pinadapt.control.digital.DigitalController`
  (backward-Euler μ̂ step, ZOH gain limit) instead.

A law that has no μ̂, ρ or f̂ (PD, computed torque, Slotine-Li) reports NaN
for them in its :class:`~pinadapt.control.controller.ControlTerms`, and the metric
S = ė + λe of its own λ (for a law without one, the paper's λ), so every
result has the same columns.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, positive
from pinadapt.control.controller import ControlTerms
from pinadapt.control.error_metric import ErrorMetric
from pinadapt.control.layout import OutputLayout
from pinadapt.errors import NonFiniteError

FloatArray = NDArray[np.float64]

__all__ = ["Controller", "ForwardEulerLoop", "SampledController", "Stateless", "model_free_terms"]


class Controller(Protocol):
    """A control law u(x, desired, θ) with θ̇(x, desired, θ): what ``simulate(mode="continuous")`` drives."""

    @property
    def layout(self) -> OutputLayout:
        """Outputs and relative degrees (a manipulator's: every r_i = 2)."""
        ...

    @property
    def n_weights(self) -> int:
        """Length of θ (0 for a law without internal state)."""
        ...

    def initial_weights(self) -> FloatArray:
        """θ(0), shape (n_weights,)."""
        ...

    def weight_rate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(u, θ̇): u shape (m,) [N·m], θ̇ shape (n_weights,). No input checks (fast path).

        Args:
            x: measured state [q_1, q̇_1, ...], shape (2m,) [rad, rad/s].
            desired: [q_d, q̇_d, q̈_d] per joint, shape (m, 3).
            weights: θ, shape (n_weights,).
        """
        ...

    def evaluate(self, x: FloatArray, desired: FloatArray, weights: FloatArray) -> ControlTerms:
        """Everything the law computes at one instant (for the recorded time series). No checks."""
        ...

    def describe(self) -> dict[str, Any]:
        """The law, every gain and its initial θ, as plain data."""
        ...


class SampledController(Protocol):
    """A digital loop: what ``simulate(mode="sampled")`` calls once per sample period."""

    weights: FloatArray
    last: ControlTerms | None

    def step(self, t: float, x: ArrayLike, desired: ArrayLike) -> FloatArray:
        """u_k, shape (m,) [N·m], to hold over [t_k, t_k + T); updates θ."""
        ...

    def describe(self) -> dict[str, Any]:
        """The sampled-data settings as plain data."""
        ...


class ForwardEulerLoop:
    """Any :class:`Controller` at a fixed sample time T: u_k = u(x_k), θ_{k+1} = θ_k + T θ̇(x_k).

    The textbook digital implementation of a continuous adaptive law
    (forward Euler on θ, zero-order hold on u). A non-finite u raises
    :class:`~pinadapt.errors.NonFiniteError` before θ moves (the simulator
    then ends the run without applying it).

    Args:
        controller: the law.
        sample_time: T [s].
        weights: θ(0), shape (n_weights,); default ``controller.initial_weights()``.
    """

    def __init__(self, controller: Controller, sample_time: float, *, weights: ArrayLike | None = None) -> None:
        self.controller = controller
        self.sample_time = positive(sample_time, "sample_time")
        n = controller.n_weights
        self.weights = controller.initial_weights() if weights is None else as_array(weights, (n,), "weights").copy()
        self.last: ControlTerms | None = None

    def step(self, t: float, x: ArrayLike, desired: ArrayLike) -> FloatArray:
        """One sample (validated): the torque to hold, shape (m,) [N·m]."""
        layout = self.controller.layout
        return self._step(layout.check_state(x), layout.check_desired(desired))

    def _step(self, x: FloatArray, desired: FloatArray) -> FloatArray:
        self.last = self.controller.evaluate(x, desired, self.weights)
        u, rate = self.controller.weight_rate(x, desired, self.weights)
        if not np.all(np.isfinite(u)):  # before the weights move; as DigitalController's default policy
            raise NonFiniteError(f"controller output not finite: u={u.tolist()} for x={x.tolist()}")
        self.weights = self.weights + self.sample_time * rate
        return u

    def describe(self) -> dict[str, Any]:
        """The sampled-data settings as plain data."""
        return {
            "sample_time_s": self.sample_time,
            "weight_update": "forward Euler on the law's own rate",
            "gain_limit": False,
        }


class Stateless:
    """Mixin for a law without internal state: θ is empty."""

    @property
    def n_weights(self) -> int:
        """No internal state."""
        return 0

    def initial_weights(self) -> FloatArray:
        """θ is empty."""
        return np.zeros(0)


def model_free_terms(metric: ErrorMetric, x: FloatArray, desired: FloatArray, u: FloatArray) -> ControlTerms:
    """ControlTerms for a law without μ̂, ρ or f̂: S (8) and v (10) of ``metric``, NaN for the rest."""
    S, v = metric.s_and_v(x, desired)
    nan = float("nan")
    m = S.size
    return ControlTerms(
        u=u,
        S=S,
        norm_S=float(np.sqrt(S @ S)),
        s_phi=nan,
        v=v,
        f_hat=np.full(m, nan),
        mu_hat=nan,
        u_bar=nan,
        u0=nan,
        u_prime=nan,
        rho=nan,
        mu_law=nan,
    )
