"""The robust adaptive controller (51), (54a-b), generic over m outputs.

The controller knows only the measured state x, the desired trajectory and
its design constants; it never sees the plant (this module imports no
robotics library). Its network weights start at zero.

Model/state split (as Pinocchio's Model/Data): :class:`RobustAdaptiveController`
is immutable (constants, networks, index maps); the weights live apart, as a
flat vector θ = [vec(Θ_f), θ_0] in continuous time (part of the ODE state) or
inside a :class:`DigitalController` that integrates them itself at a fixed
sample time.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.control import kernels, law
from pinadapt.control.constants import DesignConstants
from pinadapt.control.error_metric import ErrorMetric, s1, s_phi
from pinadapt.control.layout import OutputLayout
from pinadapt.control.networks import DirectMu, Networks, RBFLayer, StructuredMu
from pinadapt.errors import DesignConstantError, NonFiniteError

FloatArray = NDArray[np.float64]
_NDARRAY, _FLOAT64 = np.ndarray, np.dtype(np.float64)


class ControlTerms(NamedTuple):
    """Everything the law computes at one instant (all in the paper's notation).

    u: control (52), shape (m,) [N·m]; S: error metric (8), shape (m,);
    norm_S: ‖S‖; s_phi: S_Φ (28); v: (10), shape (m,); f_hat: f̂(x), shape (m,);
    mu_hat: μ̂(X); u_bar: ū (61); u0: u_0 (53); u_prime: u' (55); rho: ρ (56);
    mu_law: the μ̂ that (53) used, = mu_hat except where the sampled-data step
    limits the loop gain (:mod:`pinadapt.control.digital`).
    """

    u: FloatArray
    S: FloatArray
    norm_S: float
    s_phi: float
    v: FloatArray
    f_hat: FloatArray
    mu_hat: float
    u_bar: float
    u0: float
    u_prime: float
    rho: float
    mu_law: float


class RobustAdaptiveController:
    """The law (51) with adaptive laws (54a-b) and the switching function (56).

    Args:
        constants: the design constants (validated).
        networks: the RBF layout for f̂ and μ̂.
        layout: outputs and relative degrees (``OutputLayout.manipulator(m)``
            for an m-joint arm).
        kernel: what evaluates :meth:`weight_rate`: ``"auto"`` (the compiled
            kernel when numba is available), ``"compiled"`` or ``"numpy"``
            (the reference, :meth:`terms`); see :mod:`pinadapt.control.kernels`.

    Raises:
        DesignConstantError: a per-output constant has the wrong length, or a
            network reads an input index that x (or X) does not have.
    """

    def __init__(
        self, constants: DesignConstants, networks: Networks, layout: OutputLayout, *, kernel: str = "auto"
    ) -> None:
        self.constants = constants
        self.networks = networks
        self.layout = layout
        m, r = layout.m, layout.r
        self.metric = ErrorMetric(layout, np.asarray(constants.lambda_vector(m)))
        self.k_f = np.asarray(constants.k_f_vector(m))
        self.k_f.setflags(write=False)
        if networks.f_layer.inputs.max() >= r:
            raise DesignConstantError("networks.f_layer.inputs", networks.f_layer.inputs.tolist(), f"indices < r = {r}")
        mu_dim = 2 * r if networks.mu.kind == "direct" else r
        if networks.mu.layer.inputs.max() >= mu_dim:
            raise DesignConstantError(
                "networks.mu.layer.inputs", networks.mu.layer.inputs.tolist(), f"indices < {mu_dim}"
            )
        if isinstance(networks.mu, StructuredMu) and networks.mu.m != m:
            raise DesignConstantError("networks.mu.m", networks.mu.m, f"= m = {m}")
        self.n_f = m * networks.f_layer.size
        self.n_0 = networks.mu.n_weights
        self._shapes = ((r,), layout.desired_shape, (self.n_f + self.n_0,))  # of x, desired, θ (_checked)
        self._default_dir = np.full(m, 1.0 / math.sqrt(m))
        self.kernel = kernels.check_kernel(kernel)
        self._compiled: kernels.LawArrays | None = None
        self._kernel_module = (
            kernels.compiled_module() if kernels.use_compiled(kernel, compiled_obstacle(self)) else None
        )
        if self._kernel_module is not None:
            self._compiled = kernels.law_arrays(self)

    # ----------------------------------------------------------------- weights
    @property
    def n_weights(self) -> int:
        """Length of θ = [vec(Θ_f), θ_0]."""
        return self.n_f + self.n_0

    def initial_weights(self) -> FloatArray:
        """θ(0) = 0: nothing is known about the plant."""
        return np.zeros(self.n_weights)

    def split_weights(self, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Views (Θ_f shape (m, l_f), θ_0 shape (l_0,)) into a flat θ."""
        return weights[: self.n_f].reshape(self.layout.m, -1), weights[self.n_f :]

    # -------------------------------------------------------------- the law
    def terms(self, x: ArrayLike, desired: ArrayLike, weights: ArrayLike) -> ControlTerms:
        """Evaluate the law at one instant (validated).

        Args:
            x: measured state in the paper's order, shape (r,) (see
                :mod:`pinadapt.control.layout`; for an arm [q_1, q̇_1, ...], rad, rad/s).
            desired: y_d and its derivatives, shape (m, max r_i + 1).
            weights: θ, shape (n_weights,).
        """
        xa, da, wa = self._checked(x, desired, weights)
        _require_finite(xa, da, wa)
        return self._evaluate(xa, da, wa)[0]

    @property
    def compiled(self) -> bool:
        """True if :meth:`weight_rate` runs the compiled kernel (:mod:`pinadapt.control.kernels`)."""
        return self._compiled is not None

    def weight_rate(self, x: ArrayLike, desired: ArrayLike, weights: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Continuous time: (u, θ̇) with θ̇ from (54a-b).

        Args:
            x: measured state, shape (r,) (for an arm [q_1, q̇_1, ...], rad, rad/s).
            desired: y_d and its derivatives, shape (m, max r_i + 1).
            weights: θ, shape (n_weights,).

        Returns:
            u, shape (m,) [N·m for an arm], and θ̇, shape (n_weights,).

        Raises:
            ShapeError, PinadaptTypeError: an argument has the wrong shape or is not numeric
                (checked before any kernel runs; float64 arrays of the right shape take a
                fast path of a few attribute tests).
            NonFiniteError: x, desired or θ holds NaN or inf (the compiled kernel tests it
                in the same call; no torque is returned for such an input).
        """
        xa, da, wa = self._checked(x, desired, weights)
        pack, mod = self._compiled, self._kernel_module
        if pack is not None and mod is not None:
            out = np.empty(pack.out_size)
            rate = np.empty(self.n_weights)
            status = mod.weight_rate(xa, da.ravel(), wa, pack.law, out, rate)
            if status == 2:
                raise NonFiniteError(_nonfinite_message(xa, da, wa))
            if status == 1 and "raise" in (np.geterr()["over"], np.geterr()["invalid"]):
                # what numpy's errstate makes of the reference (simulate's continuous mode uses it)
                raise FloatingPointError("overflow in the compiled law: the torque or a weight rate is not finite")
            return out[: self.layout.m], rate
        _require_finite(xa, da, wa)
        terms, zeta_f, zeta_0 = self._evaluate(xa, da, wa)
        return terms.u, self._rate(terms, zeta_f, zeta_0)

    def evaluate(self, x: ArrayLike, desired: ArrayLike, weights: ArrayLike) -> ControlTerms:
        """The law's terms at one instant, for the recorded time series.

        Shapes and types are checked as by :meth:`weight_rate`; non-finite values
        pass through (the terms of a diverged run are recorded as they are).
        """
        return self._evaluate(*self._checked(x, desired, weights))[0]

    def _checked(
        self, x: ArrayLike, desired: ArrayLike, weights: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """x, desired, θ as C-contiguous float64 arrays of the right shapes, or ShapeError/PinadaptTypeError.

        The common case (float64 ndarrays of the right shapes, what simulate passes)
        costs a handful of attribute tests; anything else goes through
        :func:`~pinadapt._validate.as_array`, which converts or raises.
        """
        x_shape, d_shape, w_shape = self._shapes
        if not (
            type(x) is _NDARRAY
            and type(desired) is _NDARRAY
            and type(weights) is _NDARRAY
            and x.dtype is _FLOAT64  # numpy's float64 descriptor is a singleton; anything else takes as_array
            and desired.dtype is _FLOAT64
            and weights.dtype is _FLOAT64
            and x.shape == x_shape
            and desired.shape == d_shape
            and weights.shape == w_shape
        ):
            x = as_array(x, x_shape, "x", finite=False)
            desired = as_array(desired, d_shape, "desired", finite=False)
            weights = as_array(weights, w_shape, "weights", finite=False)
        return np.ascontiguousarray(x), np.ascontiguousarray(desired), np.ascontiguousarray(weights)

    def _evaluate(
        self, x: FloatArray, desired: FloatArray, weights: FloatArray
    ) -> tuple[ControlTerms, FloatArray, FloatArray]:
        c = self.constants
        y_d, y_d_top = self.layout.split_desired(desired)
        e = x - y_d
        S = self.metric.A_S @ e  # (8)
        v = self.metric.A_v @ e - y_d_top  # (10)
        norm_S = math.sqrt(float(S @ S))
        sphi = s_phi(norm_S, c.Phi)  # (28)
        S1 = s1(S, norm_S, c.Phi)  # (27)
        Theta_f, theta_0 = self.split_weights(weights)
        zeta_f = self.networks.f_layer.features(x)
        f_hat = Theta_f @ zeta_f  # (47a)
        S_e = S / norm_S if norm_S > 0.0 else self._default_dir
        zeta_0 = self.networks.mu.regressor(x, y_d, S_e)
        mu_hat = float(theta_0 @ zeta_0)  # (47b)
        ubar = law.u_bar(norm_S, S1, f_hat, v, c.k_s, c.sigma_v, c.sigma_f)  # (61)
        u_0 = law.u0(mu_hat, ubar, c.delta_mu)  # (53)
        u_p = law.u_prime(mu_hat, ubar, c.delta_mu)  # (55)
        rho = law.rho(mu_hat, c.b_lower, c.psi_mu, c.Delta)  # (56)
        u = S1 * u_0  # (52)
        terms = ControlTerms(u, S, norm_S, sphi, v, f_hat, mu_hat, ubar, u_0, u_p, rho, mu_hat)
        return terms, zeta_f, zeta_0

    def _rate(self, terms: ControlTerms, zeta_f: FloatArray, zeta_0: FloatArray) -> FloatArray:
        c = self.constants
        out = np.zeros(self.n_weights)
        if terms.s_phi <= 0.0:
            return out  # dead zone: S_Φ = 0 inside the boundary layer
        out[: self.n_f] = law.theta_f_rate(self.k_f, terms.S, terms.s_phi, c.Phi, zeta_f).ravel()  # (54a)
        g, p = law.theta_0_rate_scalar(c.k_mu, terms.s_phi, terms.u0, terms.rho, c.sigma_mu, c.mu_sign, terms.u_prime)
        out[self.n_f :] = (g + p) * zeta_0  # (54b)
        return out

    def describe(self) -> dict[str, Any]:
        """Every constant, gain and network setting, as plain data."""
        return {
            "law": "robust adaptive (51), (54a-b), (56)",
            "relative_degrees": list(self.layout.relative_degrees),
            "constants": self.constants.to_dict(),
            "networks": self.networks.describe(),
            "n_weights": self.n_weights,
            "initial_weights": "zero",
            "kernel": "compiled (numba)" if self.compiled else "numpy",
        }


def _require_finite(x: FloatArray, desired: FloatArray, weights: FloatArray) -> None:
    if not (np.isfinite(x).all() and np.isfinite(desired).all() and np.isfinite(weights).all()):
        raise NonFiniteError(_nonfinite_message(x, desired, weights))


def _nonfinite_message(x: FloatArray, desired: FloatArray, weights: FloatArray) -> str:
    bad = [name for name, a in (("x", x), ("desired", desired), ("weights", weights)) if not np.isfinite(a).all()]
    return (
        f"{', '.join(bad)}: expected finite values, got NaN or inf (x={x.tolist()}); "
        "the law returns no torque for a non-finite input"
    )


def compiled_obstacle(controller: RobustAdaptiveController, estimator: Any = None) -> str | None:
    """Why the compiled kernel cannot evaluate this controller and gain estimator (None: it can).

    The kernel reproduces pinadapt's own classes only: the law of
    :class:`RobustAdaptiveController` (not an override), RBF layers with a
    structured or direct μ̂, and the incremental gain estimator.
    """
    from pinadapt.control.gain_estimator import IncrementalGainEstimator

    if type(controller)._evaluate is not RobustAdaptiveController._evaluate:
        return f"{type(controller).__name__} overrides the law"
    nets = controller.networks
    if type(nets.f_layer) is not RBFLayer or type(nets.mu) not in (StructuredMu, DirectMu):
        return "the networks are not pinadapt's RBFLayer with StructuredMu or DirectMu"
    if type(nets.mu.layer) is not RBFLayer:
        return "μ̂'s layer is not an RBFLayer"
    if estimator is not None and (
        type(estimator) is not IncrementalGainEstimator or type(estimator.layer) is not RBFLayer
    ):
        return "the gain estimator is not pinadapt's IncrementalGainEstimator"
    return None
