"""A plant seen through a constant congruence scaling z = P q, τ = P v (P symmetric positive definite).

For an arm M(q) q̈ + h(q, q̇) = τ, the scaled plant is

    z̈ = P M⁻¹(P⁻¹z) P v - P M⁻¹ h = f_z(z, ż) + B_z(z) v,   B_z = P M⁻¹ P,

still of the paper's form (1) with a symmetric input gain. It is what the
offline design sees (bounds, ψ fit, rate rule), so the paper's procedure
applies unchanged in z; the simulation keeps the arm in joint coordinates.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array

FloatArray = NDArray[np.float64]

__all__ = ["ScaledPlant"]


class ScaledPlant:
    """``plant`` in z = P q with input v, τ = P v (module docstring).

    Args:
        plant: any object with ``m`` and ``forward_dynamics(q, q̇, τ)``.
        scale: P, shape (m, m), symmetric positive definite.
    """

    def __init__(self, plant: Any, scale: ArrayLike) -> None:
        self.plant = plant
        m = int(plant.m)
        self.scale = as_array(scale, (m, m), "scale")
        self.scale_inv = np.linalg.inv(self.scale)
        bare = getattr(plant, "forward_dynamics_function", None)
        self._fd = bare() if callable(bare) else plant.forward_dynamics
        self._m = m

    @property
    def m(self) -> int:
        return self._m

    def forward_dynamics(self, z: FloatArray, zdot: FloatArray, v: FloatArray) -> FloatArray:
        """z̈ = P q̈(P⁻¹z, P⁻¹ż, P v), shape (m,)."""
        Pi = self.scale_inv
        out: FloatArray = self.scale @ self._fd(Pi @ z, Pi @ zdot, self.scale @ v)
        return out
