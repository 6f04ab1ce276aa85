"""The plant over one sample period with the torque held (zero-order hold): classical RK4 substeps.

Between two samples t_k and t_k + T the sampled-data loop (:func:`pinadapt.sim.simulate.simulate`,
``mode="sampled"``) integrates q̈ = plant.forward_dynamics(q, q̇, τ) with τ held, by ``substeps``
steps of the classical Runge-Kutta method, h = T/substeps:

    k1 = a(q, q̇),  k2 = a(q + h/2 q̇, q̇ + h/2 k1),  k3 = a(q + h/2 q̇_2, q̇ + h/2 k2),
    k4 = a(q + h q̇_3, q̇ + h k3),  q⁺ = q + h q̇ + h²/6 (k1 + k2 + k3),  q̇⁺ = q̇ + h/6 (k1 + 2k2 + 2k3 + k4)

with q̇_i the velocity of stage i. :func:`rk4_hold` is the numpy reference. The
plant's own call (for an arm, Pinocchio's ABA: ~1 µs) is cheap next to the
~25 small-array numpy operations of each step around it (~0.3 µs each), so
:class:`HoldIntegrator` does the stage arithmetic in compiled code
(:mod:`pinadapt.control._numba_law`) between the plant calls when numba is available.
It performs the same floating-point operations in the same order, so both
give identical states (``tests/test_kernels.py`` checks bit equality).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from pinadapt.control import kernels

FloatArray = NDArray[np.float64]
Acceleration = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]
Disturbance = Callable[[float, FloatArray, FloatArray], FloatArray]


def rk4_hold(
    fd: Acceleration,
    q: FloatArray,
    v: FloatArray,
    tau: FloatArray,
    t: float,
    h: float,
    substeps: int,
    disturbance: Disturbance | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The reference: ``substeps`` RK4 steps of size h [s] from (q, q̇) at t [s] with τ [N·m] held.

    ``disturbance(t, q, q̇)`` [N·m], if given, is added to τ at the start of each substep.
    Returns (q, q̇) at t + substeps·h, each shape (m,).
    """
    for j in range(substeps):
        tj = t + j * h
        tau_j = tau if disturbance is None else tau + disturbance(tj, q, v)
        k1v = fd(q, v, tau_j)
        k2v = fd(q + 0.5 * h * v, v + 0.5 * h * k1v, tau_j)
        k3v = fd(q + 0.5 * h * (v + 0.5 * h * k1v), v + 0.5 * h * k2v, tau_j)
        k4v = fd(q + h * (v + 0.5 * h * k2v), v + h * k3v, tau_j)
        q = q + h * v + (h * h / 6.0) * (k1v + k2v + k3v)
        v = v + (h / 6.0) * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, v


def acceleration_function(plant: object) -> Acceleration:
    """q̈ = fd(q, q̇, τ) of a plant: its ``forward_dynamics_function()`` if it has one (a
    :class:`~pinadapt.plant.robot.RobotModel`: ABA without a Python wrapper), else ``forward_dynamics``."""
    bare = getattr(plant, "forward_dynamics_function", None)
    fd: Acceleration = bare() if callable(bare) else plant.forward_dynamics  # type: ignore[attr-defined]
    return fd


class HoldIntegrator:
    """:func:`rk4_hold` for one plant and step size, with the stage arithmetic compiled when it can be.

    Args:
        fd: q̈ = fd(q, q̇, τ) (``plant.forward_dynamics``), each shape (m,).
        m: number of joints.
        h: RK4 step [s]; substeps: steps per call.
        disturbance: τ_ext(t, q, q̇) [N·m] or None.
        kernel: ``"auto"``, ``"compiled"`` or ``"numpy"`` (:mod:`pinadapt.control.kernels`).
    """

    def __init__(
        self,
        fd: Acceleration,
        m: int,
        h: float,
        substeps: int,
        disturbance: Disturbance | None = None,
        *,
        kernel: str = "auto",
    ) -> None:
        self.fd, self.m, self.h, self.substeps, self.disturbance = fd, int(m), float(h), int(substeps), disturbance
        kernels.check_kernel(kernel)
        mod = None if kernel == "numpy" or kernels.numpy_forced(kernel) else kernels.compiled_module()
        if mod is None and kernel == "compiled":
            kernels.use_compiled_or_raise("the RK4 stage arithmetic")
        self._mod = mod
        self._Z = np.zeros((5, 2 * self.m))
        self._K = np.zeros((4, self.m))
        mm = self.m
        # fixed views of the stage rows, handed to fd (which must not keep them)
        self._qs = [self._Z[i, :mm] for i in range(4)]
        self._vs = [self._Z[i, mm:] for i in range(4)]

    @property
    def compiled(self) -> bool:
        """True if the stage arithmetic runs compiled."""
        return self._mod is not None

    def __call__(self, q: FloatArray, v: FloatArray, tau: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
        """(q, q̇) after ``substeps`` RK4 steps from (q, q̇) at t with τ held (see :func:`rk4_hold`)."""
        mod = self._mod
        if mod is None:
            return rk4_hold(self.fd, q, v, tau, t, self.h, self.substeps, self.disturbance)
        h, fd, Z, K, qs, vs, m = self.h, self.fd, self._Z, self._K, self._qs, self._vs, self.m
        hh, c_q, c_v = 0.5 * h, h * h / 6.0, h / 6.0
        stage, finish = mod.rk4_stage, mod.rk4_finish
        Z[0, :m] = q
        Z[0, m:] = v
        for j in range(self.substeps):
            tau_j = tau
            if self.disturbance is not None:
                tau_j = tau + self.disturbance(t + j * h, Z[0, :m].copy(), Z[0, m:].copy())
            stage(Z, K, 1, fd(qs[0], vs[0], tau_j), hh)
            stage(Z, K, 2, fd(qs[1], vs[1], tau_j), hh)
            stage(Z, K, 3, fd(qs[2], vs[2], tau_j), h)
            finish(Z, K, fd(qs[3], vs[3], tau_j), h, c_q, c_v)
        return Z[0, :m].copy(), Z[0, m:].copy()
