"""Every arm example-robot-data ships, from the installed package's loader table.

:func:`arm_catalogue` reads each loader's URDF (kinematics and inertias only, no
meshes, so it is quick), and calls a robot an *arm* when, after dropping the
free-flyer root joint that some loaders add (the so-arms, the flying and
underwater arms) and the gripper/finger joints pinadapt locks by default
(:func:`~pinadapt.plant.robot.gripper_joints`), what is left is one serial
chain of three or more revolute (or continuous) joints. With ``load=True`` it
also loads each arm as pinadapt does (:meth:`RobotModel.load
<pinadapt.plant.robot.RobotModel.load>`) and records whether that worked.

Run ``python -m pinadapt.plant.catalogue`` for the table.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from os.path import join
from typing import Any

from pinadapt.plant.robot import RobotModel, _captured_stderr, gripper_joints

#: Pinocchio joint kinds pinadapt counts as revolute (one angle; "RUB" = continuous, stored as cos/sin).
REVOLUTE_KINDS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
CONTINUOUS_KINDS = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")


@dataclass(frozen=True)
class ArmEntry:
    """One arm of the catalogue.

    Attributes:
        name: example-robot-data's name (``RobotModel.load(name)``).
        urdf: the loader's URDF file name.
        dof: joints left to control (after the gripper/finger joints are locked).
        revolute: how many of those are revolute with limits; continuous: how many are continuous.
        grippers: the gripper/finger joints locked by default.
        mimic: joints the URDF declares as ``<mimic>`` of another (Pinocchio treats them as
            independent joints; pinadapt locks them when they are grippers).
        free_flyer_root: the loader adds a free-flyer root joint (fixed to the world on loading).
        loads: ``RobotModel.load(name)`` worked (None: not tried).
        error: why it did not load, or None.
        notes: what loading changed (:attr:`RobotModel.load_notes`).
    """

    name: str
    urdf: str
    dof: int
    revolute: int
    continuous: int
    grippers: tuple[str, ...]
    mimic: tuple[str, ...]
    free_flyer_root: bool
    loads: bool | None = None
    error: str | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def describe(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def _loader_urdf(loader: Any) -> str | None:
    """The URDF path of an example-robot-data loader class, without loading it (None: an SDF model)."""
    from example_robot_data.utils import getModelPath

    if not getattr(loader, "urdf_filename", ""):
        return None
    sub = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    return join(getModelPath(sub), sub)


def _mimic_joints(urdf: str) -> tuple[str, ...]:
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError):
        return ()
    return tuple(str(j.get("name")) for j in root.iter("joint") if j.find("mimic") is not None)


def _classify(name: str, loader: Any) -> ArmEntry | None:
    """The entry of one loader when its robot is an arm (module docstring), else None."""
    import pinocchio as pin

    urdf = _loader_urdf(loader)
    if urdf is None:
        return None
    free_flyer = bool(getattr(loader, "free_flyer", False))
    with _captured_stderr():
        try:
            model = pin.buildModelFromUrdf(urdf)  # the URDF's own tree: no free flyer, which the loader adds
        except Exception:  # a URDF Pinocchio cannot read is no arm pinadapt can load
            return None
    grippers = set(gripper_joints(model))
    if len(grippers) >= model.njoints - 1:  # every joint a "finger" (finger_edu): none locked, as RobotModel.load does
        grippers = set()
    chain: list[int] = []
    revolute = continuous = 0
    for jid in range(1, model.njoints):
        kind = model.joints[jid].shortname()
        if model.names[jid] in grippers:
            continue
        if kind in REVOLUTE_KINDS:
            revolute += 1
        elif kind in CONTINUOUS_KINDS:
            continuous += 1
        else:  # prismatic, spherical, planar...: not an arm of revolute joints
            return None
        parent = int(model.parents[jid])
        if chain and parent != chain[-1]:  # a branch (two arms, legs, a head): not one serial chain
            return None
        if not chain and parent != 0:
            return None
        chain.append(jid)
    if len(chain) < 3:
        return None
    return ArmEntry(
        name=name,
        urdf=str(loader.urdf_filename),
        dof=len(chain),
        revolute=revolute,
        continuous=continuous,
        grippers=tuple(sorted(grippers)),
        mimic=tuple(j for j in _mimic_joints(urdf) if j in list(model.names)),
        free_flyer_root=free_flyer,
    )


def arm_catalogue(*, load: bool = True) -> list[ArmEntry]:
    """Every arm of example-robot-data's loader table (module docstring), in the table's order.

    Args:
        load: also load each arm with ``RobotModel.load(name)`` (about 1 s each) and record the outcome.

    Raises:
        ImportError: example-robot-data is not installed.
    """
    from example_robot_data import robots_loader

    out = []
    for name, loader in robots_loader.ROBOTS.items():
        if name == "ur3" and loader is getattr(robots_loader, "UR5Loader", None):
            loader = robots_loader.UR3Loader  # the table maps ur3 to the UR5 loader; pinadapt loads the UR3
        entry = _classify(name, loader)
        if entry is None:
            continue
        if load:
            try:
                robot = RobotModel.load(name)
            except Exception as exc:  # recorded, not raised: the catalogue reports every arm
                entry = ArmEntry(**{**entry.__dict__, "loads": False, "error": f"{type(exc).__name__}: {exc}"})
            else:
                entry = ArmEntry(**{**entry.__dict__, "loads": True, "notes": tuple(robot.load_notes)})
        out.append(entry)
    return out


def main() -> None:  # pragma: no cover - a report
    rows = arm_catalogue()
    print(f"{'name':24s} {'dof':>3s} {'rev':>3s} {'cont':>4s} {'loads':5s}  grippers / mimic / notes")
    for r in rows:
        extra = "; ".join(
            x
            for x in (
                ("grippers " + ",".join(r.grippers)) if r.grippers else "",
                ("mimic " + ",".join(r.mimic)) if r.mimic else "",
                "free-flyer root fixed" if r.free_flyer_root else "",
                r.error or "",
            )
            if x
        )
        print(f"{r.name:24s} {r.dof:3d} {r.revolute:3d} {r.continuous:4d} {r.loads!s:5s}  {extra}")


if __name__ == "__main__":  # pragma: no cover
    main()
