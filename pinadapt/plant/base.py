"""What the simulator needs of a plant: q̈ = forward_dynamics(q, q̇, τ), and optionally its own hold step.

:class:`~pinadapt.plant.robot.RobotModel` is one (Pinocchio). :class:`CallablePlant`
wraps plain numpy callables f and B of the paper's form (1) with r_i = 2:
q̈ = f(q, q̇) + B(q, q̇) τ, for tests and for plants that are not arms.

A plant that integrates itself (:class:`HoldPlant`, e.g. the MuJoCo plant
:class:`~pinadapt.plant.mujoco_plant.MujocoPlant`) takes the torque held over
one sample period and returns the state at its end; the sampled loop of
:func:`~pinadapt.sim.simulate.simulate` then uses it instead of its own RK4
substeps (:mod:`pinadapt.sim.zoh`). Torque limits are applied by the
simulator before the plant (``torque_limit``), never silently inside it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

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


class HoldPlant(Plant, Protocol):
    """A plant that integrates one hold interval itself (zero-order-hold torque)."""

    def set_hold(self, T: float, substeps: int) -> None:
        """Prepare for hold intervals of T [s] in ``substeps`` steps (the engine's timestep = T/substeps)."""
        ...

    def hold(
        self,
        q: FloatArray,
        qdot: FloatArray,
        tau: FloatArray,
        t: float,
        disturbance: Callable[[float, FloatArray, FloatArray], FloatArray] | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """(q, q̇) at t + T from (q, q̇) at t [s] with τ [N·m] held, each shape (m,);
        ``disturbance(t, q, q̇)`` [N·m] is added to τ along the way."""
        ...

    def engine(self) -> dict[str, Any]:
        """Plain data: the engine, its version and every setting (for summaries)."""
        ...


def plant_engine(plant: object) -> dict[str, Any]:
    """What simulated a plant, for summaries: the plant's own :meth:`HoldPlant.engine`, else pinadapt's
    Pinocchio plant (ABA, integrated by the simulator)."""
    own = getattr(plant, "engine", None)
    if callable(own):
        return dict(own())
    import importlib.metadata

    try:
        version = importlib.metadata.version("pin")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a dependency
        version = None
    if not (hasattr(plant, "model") or hasattr(plant, "robot")):  # CallablePlant and other plain plants
        return {"plant": type(plant).__name__, "engine": "numpy callables", "model_mismatch": None}
    return {"plant": "pinocchio", "engine": "Pinocchio (ABA)", "version": version, "model_mismatch": False}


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


def describe_arm(arm: Any) -> dict[str, Any]:
    """Plain-data description of an arm model for summaries: names, limits and units.

    ``arm`` is a :class:`~pinadapt.plant.robot.RobotModel` or a
    :class:`~pinadapt.plant.mujoco_plant.MujocoPlant` (any model with these attributes).
    """
    return {
        "name": arm.name,
        "source": arm.source,
        "dof": arm.m,
        "joint_names": list(arm.joint_names),
        "locked_joints": list(arm.locked),
        "gravity_m_s2": arm.gravity.tolist(),
        "continuous": list(arm.continuous),
        "lower_limit_rad": arm.lower_limit.tolist(),
        "upper_limit_rad": arm.upper_limit.tolist(),
        "velocity_limit_rad_s": arm.velocity_limit.tolist(),
        "effort_limit_Nm": arm.effort_limit.tolist(),
        **_mimic_notes(getattr(arm, "mimic_joints", None) or {}),
    }


def _mimic_notes(mimic: dict[str, str]) -> dict[str, Any]:
    """The description's note on URDF ``<mimic>`` joints, which pinadapt controls as independent joints."""
    if not mimic:
        return {}
    pairs = ", ".join(f"{j} mimics {k}" for j, k in mimic.items())
    return {
        "mimic_joints": dict(mimic),
        "notes": [
            f"the URDF couples joints by <mimic> ({pairs}); pinadapt (and Pinocchio's model) run them as "
            "independent joints, each with its own torque: lock them (--lock) to hold them instead"
        ],
    }
