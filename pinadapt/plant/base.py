"""What the simulator needs of a plant: q̈ = forward_dynamics(q, q̇, τ).

:class:`~pinadapt.plant.robot.RobotModel` is one (Pinocchio). :class:`CallablePlant`
wraps plain numpy callables f and B of the paper's form (1) with r_i = 2:
q̈ = f(q, q̇) + B(q, q̇) τ, for tests and for plants that are not arms.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class Plant(Protocol):
    """A second-order plant with m inputs: q̈ = forward_dynamics(q, q̇, u)."""

    @property
    def m(self) -> int:
        """Number of joints / inputs."""
        ...

    def forward_dynamics(self, q: FloatArray, qdot: FloatArray, tau: FloatArray) -> FloatArray:
        """q̈, shape (m,), for q, q̇, τ each shape (m,)."""
        ...


class CallablePlant:
    """q̈ = f(q, q̇) + B(q, q̇) u from two numpy callables.

    Args:
        f: (q, q̇) -> shape (m,).
        B: (q, q̇) -> shape (m, m).
        m: number of joints.
    """

    def __init__(
        self,
        f: Callable[[FloatArray, FloatArray], FloatArray],
        B: Callable[[FloatArray, FloatArray], FloatArray],
        m: int,
    ) -> None:
        self._f = f
        self._B = B
        self._m = int(m)

    @property
    def m(self) -> int:
        return self._m

    def forward_dynamics(self, q: FloatArray, qdot: FloatArray, tau: FloatArray) -> FloatArray:
        return np.asarray(self._f(q, qdot)) + np.asarray(self._B(q, qdot)) @ tau
