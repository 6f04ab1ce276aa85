"""The controller in a real loop: ``step(t, x, desired) -> u`` at a fixed sample time T.

:class:`DigitalController` holds the mutable working state (the weights θ,
the gain estimate B̂, the torque history) of a
:class:`~pinadapt.control.controller.RobustAdaptiveController` and integrates the
adaptive laws (54a-b) itself between samples, so a user can call ``step``
from a 1 kHz loop with the measured state and the desired sample. The torque
u_k it returns is held (zero-order hold) over [t_k, t_k + T).

1. Weight update over one sample period (θ_k → θ_{k+1}), with the measured
   x, S, ζ held over the period like the torque:

   * (54a), Θ_f: forward Euler, Θ_f += T Θ̇_f (not stiff: no 1/(μ̂² + δ_μ)).
   * (54b), θ_0: the rate is a scalar times the regressor, θ̇_0 = (g + p) ζ_0(X),
     so θ_0 moves along ζ_0 only and μ̂ = θ_0ᵀζ_0 obeys, with ū (61) held
     (ū does not depend on μ̂), the scalar autonomous ODE

         dμ̂/dt = F(μ̂) = k_μ S_Φ ‖ζ_0‖² [μ̂ ū + ρ(μ̂) σ_μ sgn(μ) |ū| (|μ̂| + 1)] / (μ̂² + δ_μ)

     which is stiff right after t = 0 (rates of order 1e6/s), so
     forward Euler overshoots μ̂ by orders of magnitude at 1 ms. The update
     takes one backward-Euler step of this ODE instead,

         μ̂_{k+1} = μ̂_k + T F(μ̂_{k+1}),   θ_{0,k+1} = θ_{0,k} + (μ̂_{k+1} - μ̂_k) ζ_0/‖ζ_0‖²,

     solved on the scalar by bracketed regula falsi. Backward Euler is
     L-stable and, for a scalar autonomous ODE, cannot step across an
     equilibrium of F, so μ̂ settles on the soft projection's quasi-equilibrium
     (ρ ∈ (0, 1) with μ̂ near b̲ - ψ_μ - Δ) as the continuous law does, instead
     of overshooting it. For T F' small it agrees with forward Euler to O(T²).

2. The zero-order-hold gain limit (replaces μ̂ by μ̂* in (53) and (55);
   ``gain_limit=True``, the default). Inside the boundary layer, S_1 = S/Φ
   (27) and, for μ̂² ≫ δ_μ, u = S_1 u_0 ≈ (S/Φ) ū/μ̂. By (11) the plant answers
   along S_e = S/‖S‖ with μ(X) = S_eᵀBS_e (Lemma 1), so ‖S‖ sees the loop gain

       K = μ(X) |ū| / (Φ |μ̂|)   [1/s].

   With the torque held over T the sampled error obeys ε_{k+1} = (1 - T K) ε_k:
   stable for T K < 2, without overshoot for T K <= 1, and with one sample of
   computational delay (ε_{k+1} = ε_k - T K ε_{k-1}) stable for T K < 1. The
   step keeps T K <= κ (κ = 1/2 by default, half the limit with one sample of
   delay) by using in (53), (55)

       μ̂* = sgn(μ) max(sgn(μ) μ̂, μ̂_T),   μ̂_T = T max(|μ̂_B|, b̲) |ū| / (κ Φ),

   where μ̂_B = S_eᵀ B̂(x) S_e is the plant's gain along S_e measured from the
   sampled response (:mod:`pinadapt.control.gain_estimator`) and b̲ the lower bound of
   |μ| (7), which holds before anything is measured. Outside the layer the
   loop gain is at most the one at its edge, so μ̂_T (with Φ, not ‖S‖) is
   conservative there. sgn(μ) is known (Assumption 1), so an estimate of the
   wrong sign counts as too small: it is replaced by sgn(μ) μ̂_T rather than
   pushing S the wrong way for a whole period. μ̂_T → 0 as T → 0: for
   sgn(μ) μ̂ > 0 the law (51) is recovered exactly (a wrong-signed μ̂ then gives
   u → 0 instead of a wrong-signed u). The limit changes the torque only; (54a-b) integrate the
   networks' own μ̂ as in item 1. Why it is needed: (54b) drives μ̂ down to
   b̲ - ψ_μ - Δ ≈ 0.14 in every direction, while μ reaches 7.66 on the paper's
   two-link arm, so T K reaches ~50 T |ū|/Φ, which at 1 ms diverges.

3. ``input_delay`` d >= 0: the number of samples between computing a torque
   and the plant receiving it (the loop's latency). It does not change the
   torque; it tells the gain estimator which torque was applied over each
   period (the one computed d samples earlier).

An optional ``on_nonfinite`` policy decides what a NaN/inf measurement (or
desired sample) does, and what a non-finite output of the law does (possible
only past float64's range, e.g. |x| or θ of order 1e154 and more):
``"raise"`` (default, :class:`~pinadapt.errors.NonFiniteError`) or
``"hold"`` (return the last finite torque, zero before the first, weights
untouched, the gain estimator's sample history forgotten). Either way
:meth:`DigitalController.step` never returns a NaN or inf torque.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, positive
from pinadapt.control import kernels, law
from pinadapt.control.controller import ControlTerms, RobustAdaptiveController, compiled_obstacle
from pinadapt.control.error_metric import s1
from pinadapt.control.gain_estimator import IncrementalGainEstimator, default_estimator_layer
from pinadapt.control.mu_step import implicit_mu_step, mu_rate_factor
from pinadapt.errors import DesignConstantError, NonFiniteError

__all__ = ["DEFAULT_KAPPA", "DigitalController", "implicit_mu_step", "mu_rate_factor", "zoh_mu_floor"]

FloatArray = NDArray[np.float64]

#: κ of the ZOH gain limit: T K <= κ (module docstring, item 2).
DEFAULT_KAPPA = 0.5


class DigitalController:
    """A sampled-data controller: call :meth:`step` once per sample period.

    Args:
        controller: the (immutable) law and networks.
        sample_time: T [s], e.g. 1e-3 for a 1 kHz loop.
        weights: initial θ, shape (n_weights,); default zero.
        on_nonfinite: ``"raise"`` or ``"hold"`` for a NaN/inf measurement.
        gain_limit: apply the zero-order-hold gain limit (module docstring,
            item 2); False gives the paper's law evaluated at the samples.
        kappa: κ in T K <= κ, 0 < κ < 2.
        estimator: the gain estimator B̂; default an
            :class:`~pinadapt.control.gain_estimator.IncrementalGainEstimator` on μ̂'s
            layer (or f̂'s, for a direct μ̂) when ``gain_limit`` is on.
        input_delay: samples between computing a torque and its reaching the
            plant (your loop's latency), >= 0.
        kernel: what evaluates :meth:`step`: ``"auto"`` (the compiled kernel
            when numba is available), ``"compiled"`` or ``"numpy"`` (the
            reference code of this module); default the controller's
            ``kernel``. See :mod:`pinadapt.control.kernels`.

    Attributes:
        weights: θ (a checked property), updated in place by every :meth:`step`.
        estimator: the gain estimator (None with ``gain_limit=False``).
        last: the :class:`ControlTerms` of the last step (None before).
    """

    def __init__(
        self,
        controller: RobustAdaptiveController,
        sample_time: float,
        *,
        weights: ArrayLike | None = None,
        on_nonfinite: str = "raise",
        gain_limit: bool = True,
        kappa: float = DEFAULT_KAPPA,
        estimator: IncrementalGainEstimator | None = None,
        input_delay: int = 0,
        kernel: str | None = None,
        gain_bound: float | None = None,
    ) -> None:
        self.controller = controller
        self.sample_time = positive(sample_time, "sample_time")
        if on_nonfinite not in ("raise", "hold"):
            raise DesignConstantError("on_nonfinite", on_nonfinite, "'raise' or 'hold'")
        self.on_nonfinite = on_nonfinite
        self.gain_limit = bool(gain_limit)
        self.kappa = positive(kappa, "kappa")
        if self.kappa >= 2.0:
            raise DesignConstantError("kappa", kappa, "< 2 (the ZOH stability limit T K < 2)")
        if isinstance(input_delay, bool) or int(input_delay) != input_delay or input_delay < 0:
            raise DesignConstantError("input_delay", input_delay, "an integer >= 0 (samples)")
        self.input_delay = int(input_delay)
        self.gain_bound = 0.0 if gain_bound is None else positive(gain_bound, "gain_bound")
        if estimator is None and self.gain_limit and gain_bound is None:
            estimator = IncrementalGainEstimator(
                default_estimator_layer(controller.networks), controller.layout, self.sample_time
            )
        if estimator is not None and estimator.sample_time != self.sample_time:
            need = f"= sample_time {self.sample_time}"
            raise DesignConstantError("estimator.sample_time", estimator.sample_time, need)
        self.estimator = estimator
        self._initial = (
            controller.initial_weights()
            if weights is None
            else as_array(weights, (controller.n_weights,), "weights").copy()
        )
        self._weights: FloatArray = self._initial.copy()
        self._last_out: FloatArray | None = None  # a compiled step's output, its ControlTerms made when read
        self._last: ControlTerms | None = None
        self._u_hold = np.zeros(controller.layout.m)
        self._pending: deque[FloatArray] = deque()
        self._reset_pending()
        self.kernel = kernels.check_kernel(controller.kernel if kernel is None else kernel)
        self._kernel_args: tuple[Any, ...] | None = None
        use = kernels.use_compiled(self.kernel, compiled_obstacle(controller, estimator))
        self._kernel_module = kernels.compiled_module() if use else None
        if self._kernel_module is not None:
            pack = kernels.law_arrays(
                controller,
                sample_time=self.sample_time,
                kappa=self.kappa,
                gain_limit=self.gain_limit,
                estimator=estimator,
                apply_in_kernel=self.input_delay == 0,
                gain_bound=self.gain_bound,
            )
            self._kernel_args = (pack.law, kernels.estimator_layer_arrays(estimator, pack.m))
            self._no_estimator = kernels.estimator_state(None, pack.m)
            self._out_size = pack.out_size
            state = self._no_estimator if estimator is None else kernels.estimator_state(estimator, pack.m)
            self._work = np.zeros(
                kernels.work_size(self._kernel_module, pack, self._kernel_args[1], state, controller.n_weights)
            )

    @property
    def weights(self) -> FloatArray:
        """θ, shape (n_weights,): the controller's own buffer, updated in place by every :meth:`step`.

        Writing into it (``dig.weights[i] = w``) changes the weights. Assigning
        (``dig.weights = w``) copies ``w`` into that buffer after checking it:
        any real-valued array-like of shape (n_weights,) with finite values
        (float32, integer, read-only or strided arrays are converted);
        anything else raises a :class:`~pinadapt.errors.PinadaptError` naming
        ``weights`` and the expected shape. The compiled kernel therefore
        always reads and writes exactly n_weights float64 values of one
        writeable, C-contiguous array (no second compilation inside ``step``).
        """
        return self._weights

    @weights.setter
    def weights(self, value: ArrayLike) -> None:
        new = as_array(value, (self.controller.n_weights,), "weights")
        self._weights[...] = new

    @property
    def last(self) -> ControlTerms | None:
        """The :class:`ControlTerms` of the last step (None before)."""
        if self._last is None and self._last_out is not None:
            self._last = ControlTerms(*kernels.terms_from_out(self._last_out, self.controller.layout.m))
        return self._last

    @last.setter
    def last(self, terms: ControlTerms | None) -> None:
        self._last, self._last_out = terms, None

    @property
    def compiled(self) -> bool:
        """True if :meth:`step` runs the compiled kernel (:mod:`pinadapt.control.kernels`)."""
        return self._kernel_args is not None

    def _reset_pending(self) -> None:
        m = self.controller.layout.m
        self._pending = deque(np.zeros(m) for _ in range(self.input_delay))

    def reset(self) -> None:
        """Back to the initial weights, zero held torque, no gain measured."""
        self._weights[...] = self._initial
        self.last = None
        self._u_hold = np.zeros(self.controller.layout.m)
        self._reset_pending()
        if self.estimator is not None:
            self.estimator.reset()

    def step(self, t: float, x: ArrayLike, desired: ArrayLike) -> FloatArray:
        """One sample: the torque to hold until the next call, and the weight update.

        Args:
            t: sample time [s] (recorded only; the law is time-invariant given desired).
            x: measured state in the paper's order, shape (r,).
            desired: desired sample, shape (m, max r_i + 1).

        Returns:
            u, shape (m,), in the plant's input units (N·m for an arm).
        """
        ctl = self.controller
        if self._kernel_args is not None:
            u = self._step_compiled(x, desired)
            if u is not None:
                return u
        xa = as_array(x, (ctl.layout.r,), "x", finite=False)
        da = as_array(desired, ctl.layout.desired_shape, "desired", finite=False)
        if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(da))):
            return self._nonfinite(f"step at t={t}: measurement or desired sample is not finite: x={xa.tolist()}")
        return self._step(xa, da)

    def _step_compiled(self, x: ArrayLike, desired: ArrayLike) -> FloatArray | None:
        """:meth:`_step` by the compiled kernel; None to take the validating path (bad shape or not finite)."""
        layout = self.controller.layout
        if not (
            type(x) is np.ndarray
            and type(desired) is np.ndarray
            and x.shape == (layout.r,)
            and desired.shape == layout.desired_shape
            and x.dtype == np.float64
            and desired.dtype == np.float64
        ):
            return None  # as_array converts or raises
        return self._run_kernel(x, desired)

    def _run_kernel(self, x: FloatArray, desired: FloatArray) -> FloatArray | None:
        args, mod = self._kernel_args, self._kernel_module
        if args is None or mod is None:
            return None
        out = np.empty(self._out_size)
        est = self.estimator
        state = self._no_estimator if est is None else kernels.estimator_state(est, self.controller.layout.m)
        x_c, d_c = np.ascontiguousarray(x), np.ascontiguousarray(desired).ravel()
        if not (x_c.flags.writeable and d_c.flags.writeable):  # a read-only array is another numba type
            x_c, d_c = x_c.copy(), d_c.copy()
        status = mod.digital_step(x_c, d_c, self._weights, *args, state, out, self._work)
        if status & kernels.ST_NONFINITE_INPUT:  # nothing changed; step() applies on_nonfinite
            return None
        if status & kernels.ST_NLMS and est is not None:
            est.updates += 1
        terms = ControlTerms(*kernels.terms_from_out(out, self.controller.layout.m))
        self.last = terms
        u = terms.u
        if status & kernels.ST_U_NONFINITE:  # the kernel stopped before the weights moved
            return self._nonfinite(f"controller output not finite: u={u.tolist()} for x={x.tolist()}")
        self._u_hold = u
        if self.input_delay:
            self._applied(u)
        return u

    def _nonfinite(self, message: str) -> FloatArray:
        """The ``on_nonfinite`` policy: hold the last finite torque, or raise."""
        if self.on_nonfinite == "hold":
            if self.estimator is not None:
                self.estimator.break_history()
            self._applied(self._u_hold)
            return self._u_hold.copy()
        raise NonFiniteError(message)

    def _step(self, x: FloatArray, desired: FloatArray) -> FloatArray:
        if self._kernel_args is not None:
            u = self._run_kernel(x, desired)
            if u is not None:
                return u
        ctl = self.controller
        c = ctl.constants
        T = self.sample_time
        terms, zeta_f, zeta_0 = ctl._evaluate(x, desired, self._weights)
        zeta_b = None if self.estimator is None else self.estimator.update(x)
        if self.gain_limit:
            terms = self._limit_gain(terms, x, zeta_b)
        self.last = terms
        if not np.all(np.isfinite(terms.u)):  # before the weights move
            return self._nonfinite(f"controller output not finite: u={terms.u.tolist()} for x={x.tolist()}")
        if terms.s_phi > 0.0:
            n_f = ctl.n_f
            self._weights[:n_f] += (
                T * np.outer(ctl.k_f * terms.S * (terms.s_phi / (terms.s_phi + c.Phi)), zeta_f).ravel()
            )  # (54a), Euler
            zz = float(zeta_0 @ zeta_0)
            if zz > 0.0:
                mu_next = implicit_mu_step(
                    terms.mu_hat,
                    terms.u_bar,
                    T * c.k_mu * terms.s_phi * zz,
                    c.sigma_mu,
                    c.mu_sign,
                    c.delta_mu,
                    c.b_lower,
                    c.psi_mu,
                    c.Delta,
                )
                self._weights[n_f:] += ((mu_next - terms.mu_hat) / zz) * zeta_0  # (54b), backward Euler
        u = terms.u
        self._u_hold = u
        self._applied(u)
        return u

    def _applied(self, u: FloatArray) -> None:
        """Queue u; tell the estimator the torque that reaches the plant over the coming period."""
        self._pending.append(u)
        if self.estimator is not None:
            self.estimator.applied(self._pending.popleft())
        else:
            self._pending.popleft()

    def _limit_gain(self, terms: ControlTerms, x: FloatArray, zeta_b: FloatArray | None) -> ControlTerms:
        """μ̂ → μ̂* in (53), (55), (52) so that T K <= κ (module docstring, item 2)."""
        c = self.controller.constants
        if self.estimator is None and self.gain_bound == 0.0:
            return terms
        mu_b = 0.0
        if self.estimator is not None and zeta_b is not None:
            S_e = terms.S / terms.norm_S if terms.norm_S > 0.0 else self.controller._default_dir
            mu_b = abs(self.estimator.mu(x, S_e, zeta_b))
        gain = max(mu_b, c.b_lower, self.gain_bound)
        mu_t = zoh_mu_floor(self.sample_time, gain, terms.u_bar, max(c.Phi, terms.norm_S), self.kappa)
        if c.mu_sign * terms.mu_hat >= mu_t:
            return terms
        mu_star = c.mu_sign * mu_t
        u_0 = law.u0(mu_star, terms.u_bar, c.delta_mu)  # (53) with μ̂*
        u_p = law.u_prime(mu_star, terms.u_bar, c.delta_mu)  # (55) with μ̂*
        u = s1(terms.S, terms.norm_S, c.Phi) * u_0  # (52)
        return terms._replace(u=u, u0=u_0, u_prime=u_p, mu_law=mu_star)

    def describe(self) -> dict[str, Any]:
        """The sampled-data settings as plain data (for summaries)."""
        return {
            "sample_time_s": self.sample_time,
            "weight_update": "(54a) forward Euler; (54b) backward Euler along zeta_0",
            "gain_limit": self.gain_limit,
            "kappa": self.kappa if self.gain_limit else None,
            "input_delay_samples": self.input_delay,
            "gain_bound": self.gain_bound or None,
            "kernel": "compiled (numba)" if self.compiled else "numpy",
            "estimator": None if self.estimator is None else self.estimator.describe(),
        }


def zoh_mu_floor(sample_time: float, mu_gain: float, u_bar: float, Phi: float, kappa: float) -> float:
    """μ̂_T = T μ |ū| / (κ Φ): the smallest |μ̂| with T K <= κ for plant gain ``mu_gain`` (item 2)."""
    return sample_time * mu_gain * abs(u_bar) / (kappa * Phi)
