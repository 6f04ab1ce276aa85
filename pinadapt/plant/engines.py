"""Which physics engine simulates the arm: pinadapt's Pinocchio plant or MuJoCo, and its realism knobs.

:class:`PlantChoice` is what ``--plant pinocchio|mujoco``, ``--armature``,
``--damping``, ``--friction-loss``, ``--integrator`` and ``--mjcf-actuators``
(and the library's ``plant=``) describe. :func:`load_robot` gives the offline
model a design is made on: the Pinocchio model of a URDF, or, for a robot
given only as MJCF (``.xml``), MuJoCo's own model of it with no knob (mass
matrix, bias forces and forward dynamics from the engine, with the file's own
armature, damping and friction loss). :meth:`PlantChoice.build` gives the
plant that is simulated. The design never sees the knobs: a MuJoCo run with a
knob that changes the design's model (any non-zero knob on a URDF arm, a knob
that replaces an MJCF's own value) is a model-mismatch experiment, and
:meth:`PlantChoice.mismatch_note` says so in the output.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from pinadapt.errors import DesignConstantError, RobotModelError
from pinadapt.plant.mujoco_plant import ACTUATOR_POLICIES, INTEGRATORS, MUJOCO_DEFAULTS, MujocoPlant, Realism

#: The engines ``--plant`` takes.
PLANTS = ("pinocchio", "mujoco")


def is_mjcf(spec: str | Path) -> bool:
    """True for a robot given as an MJCF file (``.xml``)."""
    return str(spec).lower().endswith(".xml")


@dataclass(frozen=True)
class PlantChoice:
    """The engine that simulates the arm and its settings.

    Attributes:
        kind: ``"pinocchio"`` (default) or ``"mujoco"``.
        armature: rotor inertia [kg·m²], one value or one per joint (MuJoCo only).
        damping: viscous damping [N·m·s/rad], one value or one per joint (MuJoCo only).
        friction_loss: Coulomb friction [N·m], one value or one per joint (MuJoCo only).
        integrator: MuJoCo's integrator (:data:`~pinadapt.plant.mujoco_plant.INTEGRATORS`).
        mjcf_actuators: ``"refuse"`` or ``"replace"`` an MJCF's servos.
    """

    kind: str = "pinocchio"
    armature: float | tuple[float, ...] | None = None
    damping: float | tuple[float, ...] | None = None
    friction_loss: float | tuple[float, ...] | None = None
    integrator: str = MUJOCO_DEFAULTS["integrator"]
    mjcf_actuators: str = MUJOCO_DEFAULTS["actuators"]

    def __post_init__(self) -> None:
        if self.kind not in PLANTS:
            raise DesignConstantError("plant", self.kind, f"one of {PLANTS}")
        if self.integrator not in INTEGRATORS:
            raise DesignConstantError("integrator", self.integrator, f"one of {INTEGRATORS}")
        if self.mjcf_actuators not in ACTUATOR_POLICIES:
            raise DesignConstantError("mjcf actuators", self.mjcf_actuators, f"one of {ACTUATOR_POLICIES}")
        if self.kind == "pinocchio" and self.knobs_set:
            raise DesignConstantError(
                "plant", "pinocchio", "mujoco when armature, damping or friction loss is set (use --plant mujoco)"
            )

    @classmethod
    def of(cls, plant: str | PlantChoice | None) -> PlantChoice:
        """A choice from a name, a choice, or None (Pinocchio)."""
        if isinstance(plant, PlantChoice):
            return plant
        return cls(kind="pinocchio" if plant is None else str(plant))

    @property
    def knobs_set(self) -> bool:
        """True if some realism knob was given (even zero)."""
        return any(v is not None for v in (self.armature, self.damping, self.friction_loss))

    def build(self, robot: Any, perturbation: Any = None) -> Any:
        """The plant to simulate for the offline model ``robot`` (from :func:`load_robot`).

        ``perturbation`` (:class:`~pinadapt.plant.perturbation.Perturbation`): on Pinocchio its
        perturbed plant; on MuJoCo its payload becomes a body on the last link and its viscous
        friction D adds to the damping knob (same τ = -D q̇). Its step torque is the simulator's.
        """
        if self.kind == "pinocchio":
            if isinstance(robot, MujocoPlant):
                raise RobotModelError(f"robot {robot.name!r} is an MJCF model: it runs on --plant mujoco only")
            return robot if perturbation is None else perturbation.plant(robot)
        damping: Any = self.damping
        payload = None if perturbation is None else perturbation.payload
        friction = None if perturbation is None else perturbation.friction_Nms_rad
        if friction is not None and any(friction):
            own = robot.realism.damping if isinstance(robot, MujocoPlant) else 0.0  # an MJCF's own damping
            base = np.broadcast_to(np.asarray(own if damping is None else damping, dtype=np.float64), (robot.m,))
            damping = tuple((base + np.asarray(friction, dtype=np.float64)).tolist())
        knobs: dict[str, Any] = {"armature": self.armature, "damping": damping, "friction_loss": self.friction_loss}
        if isinstance(robot, MujocoPlant):
            if payload is not None and payload.mass_kg > 0.0:
                raise RobotModelError(f"robot {robot.name!r} is an MJCF model: a payload perturbation needs a URDF arm")
            return robot.with_settings(integrator=self.integrator, **knobs)
        return MujocoPlant.from_robot(robot, integrator=self.integrator, payload=payload, **knobs)

    def mismatch_note(self, sim_plant: Any) -> str | None:
        """The line that labels a model-mismatch run (None when the plant is the design's model)."""
        if self.kind != "mujoco":
            return None
        realism: Realism = sim_plant.realism
        own: Realism | None = getattr(sim_plant, "file_realism", None)
        if own is not None:  # an MJCF arm: the design has the file's own values
            if realism == own:
                return None
            return (
                f"model-mismatch experiment: the design uses MuJoCo's model of the MJCF with the file's armature "
                f"{list(own.armature)} kg·m², damping {list(own.damping)} N·m·s/rad, friction loss "
                f"{list(own.friction_loss)} N·m; the MuJoCo plant has armature {list(realism.armature)} kg·m², "
                f"damping {list(realism.damping)} N·m·s/rad, friction loss {list(realism.friction_loss)} N·m"
            )
        if not realism.any:
            return None
        base = "MuJoCo's model of the MJCF" if sim_plant.nominal is None else "the Pinocchio model of the URDF"
        return (
            f"model-mismatch experiment: the design uses {base} without armature/damping/friction; the MuJoCo "
            f"plant has armature {list(realism.armature)} kg·m², damping {list(realism.damping)} N·m·s/rad, "
            f"friction loss {list(realism.friction_loss)} N·m"
        )

    def describe(self) -> dict[str, Any]:
        """Plain data (the knobs as given; the per-joint values are in the plant's engine record)."""
        return {
            "plant": self.kind,
            "armature": self.armature,
            "damping": self.damping,
            "friction_loss": self.friction_loss,
            "integrator": self.integrator if self.kind == "mujoco" else None,
            "mjcf_actuators": self.mjcf_actuators if self.kind == "mujoco" else None,
        }


def load_robot(
    spec: str | Path | Any,
    *,
    lock: Sequence[str] | None = None,
    choice: PlantChoice | None = None,
    gravity: bool = True,
    gravity_compensated: bool = False,
) -> Any:
    """The offline model of a robot: a :class:`~pinadapt.plant.robot.RobotModel` for a name, a URDF path or
    the URDF XML as a string (ROS's ``robot_description``, any string containing ``<robot``), MuJoCo's own
    model (:class:`MujocoPlant`, no knob: the file's armature, damping and friction loss) for an MJCF file
    (which needs ``--plant mujoco``).

    ``lock``: None = the default locks (gripper/finger joints; for an MJCF also the joints a fixed tendon
    or a joint equality couples with them), ``()`` = none.

    ``gravity_compensated=True``: the arm adds g(q) to the command itself, as Franka's does
    (:class:`~pinadapt.plant.gravity.GravityCompensatedRobot`, exact compensation): the plant, and so
    the design, has no gravity term. For an MJCF arm that is the arm loaded without gravity. A model
    given as an object is wrapped the same way.
    """
    if not isinstance(spec, (str, Path)):
        return _compensated(spec) if gravity_compensated else spec
    if is_mjcf(spec):
        c = choice or PlantChoice()
        if c.kind != "mujoco":
            raise RobotModelError(f"robot {spec} is an MJCF file: run it with --plant mujoco (library: plant='mujoco')")
        own_gravity = gravity and not gravity_compensated
        return MujocoPlant.from_mjcf(spec, actuators=c.mjcf_actuators, lock=lock, gravity=own_gravity)
    from pinadapt.plant.robot import RobotModel

    robot = RobotModel.load(spec, lock=lock, gravity=gravity)
    return _compensated(robot) if gravity_compensated else robot


def _compensated(robot: Any) -> Any:
    """The gravity-compensated plant of a Pinocchio model."""
    from pinadapt.plant.gravity import gravity_compensated

    return gravity_compensated(robot)


def knob_values(text: Sequence[float] | None) -> float | tuple[float, ...] | None:
    """A CLI knob (``nargs="+"``) as one value or a tuple."""
    if text is None:
        return None
    values = tuple(float(v) for v in text)
    return values[0] if len(values) == 1 else values


def realism_of(m: int, choice: PlantChoice) -> Realism:
    """The knobs of ``choice`` per joint for an m-joint arm (validated)."""
    knobs: dict[str, ArrayLike | None] = {
        "armature": choice.armature,
        "damping": choice.damping,
        "friction_loss": choice.friction_loss,
    }
    return Realism.of(m, **knobs)
