"""What a real actuator can give: an effort limit and a torque-rate limit per joint.

A torque-controlled arm does not apply the torque a controller asks for: its
drive clips the torque at the joint's effort limit and cannot change it faster
than a rate limit (Franka's interface, for one, aborts on a rate above
1000 N·m/s). :class:`ActuatorModel` is that drive, applied once per sample of a
digital loop with the command held over the sample (zero-order hold):

    τ_k = clip(τ_{k-1} + clip(c_k - τ_{k-1}, -R T, R T), -E, E)

where c_k is the command, τ_{k-1} the torque applied over the previous sample
(zero before the first), E the effort limit [N·m] and R the rate limit [N·m/s]
of each joint. The defaults are the URDF's effort limits and R = 10 E per
second (:data:`DEFAULT_RATE_PER_EFFORT`, a round figure near Franka's:
its 1000 N·m/s against 87 N·m). ``enforced=False`` is the paper's unlimited arm
(the model then passes every command through, and every output says so).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.errors import ConfigError, DesignConstantError, RobotModelError

FloatArray = NDArray[np.float64]

__all__ = ["DEFAULT_RATE_PER_EFFORT", "ActuatorModel", "actuator_model", "default_drive"]

#: Default torque-rate limit per unit effort [1/s]: R = 10 E per second.
DEFAULT_RATE_PER_EFFORT = 10.0


@dataclass(frozen=True)
class ActuatorModel:
    """Per-joint effort and torque-rate limits of a zero-order-hold drive (module docstring).

    Args:
        effort: E_i [N·m], shape (m,), > 0 (finite).
        rate: R_i [N·m/s], shape (m,), > 0 (finite).
        enforced: apply the limits (False: the unlimited arm).
    """

    effort: FloatArray
    rate: FloatArray
    enforced: bool = True

    def __post_init__(self) -> None:
        e = as_array(self.effort, (np.size(self.effort),), "effort")
        r = as_array(self.rate, (e.size,), "rate")
        if np.any(e <= 0) or np.any(r <= 0):
            raise DesignConstantError("actuator limits", {"effort": e.tolist(), "rate": r.tolist()}, "> 0 per joint")
        object.__setattr__(self, "effort", e.copy())
        object.__setattr__(self, "rate", r.copy())

    @property
    def m(self) -> int:
        """Number of joints."""
        return int(self.effort.size)

    def apply(self, command: FloatArray, previous: FloatArray, sample_time: float) -> FloatArray:
        """τ_k from the command c_k and the torque τ_{k-1} applied over the previous sample, each shape (m,)."""
        if not self.enforced:
            return np.array(command, dtype=np.float64)
        step = self.rate * sample_time
        return np.clip(previous + np.clip(command - previous, -step, step), -self.effort, self.effort)

    def limited(self, command: FloatArray, applied: FloatArray) -> NDArray[np.bool_]:
        """Per joint: True where the applied torque differs from the command (a limit acted)."""
        return np.abs(np.asarray(applied) - np.asarray(command)) > 1e-12 * self.effort

    def describe(self) -> dict[str, Any]:
        """``actuator_limits`` of the summaries: effort [N·m], rate [N·m/s], enforced."""
        return {"effort_Nm": self.effort.tolist(), "rate_Nm_per_s": self.rate.tolist(), "enforced": self.enforced}


def actuator_model(
    effort: ArrayLike,
    *,
    rate: ArrayLike | None = None,
    rate_per_effort: float = DEFAULT_RATE_PER_EFFORT,
    enforced: bool = True,
) -> ActuatorModel:
    """An :class:`ActuatorModel` from effort limits [N·m] (a robot's URDF ``effort_limit``).

    Args:
        effort: E_i, shape (m,); every joint needs a finite one.
        rate: R_i [N·m/s], one value or one per joint; default ``rate_per_effort`` × E_i.
        rate_per_effort: the default R/E [1/s].
        enforced: False for the unlimited arm (the paper's setting).

    Raises:
        DesignConstantError: a limit is missing, not finite or not positive.
    """
    e = np.asarray(effort, dtype=np.float64).ravel()
    if not np.all(np.isfinite(e)) or np.any(e <= 0):
        raise DesignConstantError("effort limits", e.tolist(), "finite and > 0 for every joint (the URDF's effort)")
    r = rate_per_effort * e if rate is None else np.broadcast_to(np.asarray(rate, dtype=np.float64), e.shape).copy()
    return ActuatorModel(effort=e, rate=r, enforced=enforced)


def default_drive(plant: Any) -> ActuatorModel:
    """A plant's default drive: its ``effort_limit`` E_i [N·m] and 10 × E_i per second.

    Raises:
        ConfigError: the plant has no ``effort_limit`` at all.
        RobotModelError: some joints have no finite, positive effort limit (they are named).
    """
    effort = getattr(plant, "effort_limit", None)
    if effort is None:
        raise ConfigError(
            f"the default actuator model takes the plant's effort limits, and this {type(plant).__name__} has no "
            "effort_limit: pass actuators=ActuatorModel(...) (pinadapt.plant.actuators.actuator_model), or "
            "actuators=False for the unlimited arm"
        )
    e = np.asarray(effort, dtype=np.float64)
    bad = ~(np.isfinite(e) & (e > 0))
    if np.any(bad):
        names = getattr(plant, "joint_names", None) or [f"joint {i + 1}" for i in range(e.size)]
        missing = [str(n) for n, b in zip(names, bad, strict=True) if b]
        raise RobotModelError(
            f"actuator limits: joint(s) {', '.join(missing)} have no effort limit in the URDF "
            "(give an ActuatorModel, or run without actuator limits)"
        )
    return actuator_model(e)
