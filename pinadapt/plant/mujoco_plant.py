"""MuJoCo as the plant: the same arm in a second physics engine, with armature, damping and friction loss.

:class:`MujocoPlant` keeps the :class:`~pinadapt.plant.base.Plant` protocol
(``forward_dynamics(q, q̇, τ)``, ``m``) and the hold-interval protocol
:class:`~pinadapt.plant.base.HoldPlant`: in a sampled loop the simulator hands
it the torque held over one sample period T and MuJoCo integrates it with its
own integrator, ``substeps`` steps of ``timestep = T/substeps``.

Loading (:meth:`MujocoPlant.from_robot`, :meth:`MujocoPlant.from_mjcf`):

* a URDF (the one a :class:`~pinadapt.plant.robot.RobotModel` was built from:
  example-robot-data's or the user's): its ``<visual>`` and ``<collision>``
  elements are stripped before MuJoCo sees it (no mesh is read, nothing is
  fetched); the dynamics come from the ``<inertial>`` elements, as in Pinocchio.
  Joints locked in pinadapt (Panda's fingers) are removed from the MuJoCo
  model at the same position, so both engines hold the same reduced arm.
* an MJCF file: its 1-dof joints, in MuJoCo's order, with the file's own
  armature, damping and friction loss (``<default>`` classes included); its
  actuators are classified (see below) and give each joint's effort limit (a
  joint without a finite one is an error); its gripper/finger joints and the
  joints a fixed tendon couples with them are locked by default (the tendons
  and equalities that use a locked joint are removed); a mesh whose file is
  missing is skipped with its geoms.

What pinadapt changes in the MuJoCo model, always recorded in :meth:`describe`:

* **no silent actuator clip**: MuJoCo's URDF importer turns ``effort="87"``
  into a joint ``actuatorfrcrange`` of ±87 N·m, which clips every actuator
  force without a word. It is removed; pinadapt applies torque limits itself
  (``simulate(torque_limit=...)``, before the plant) so the summary reports them.
* every actuator is replaced by one torque motor per controlled joint
  (gear 1, no ctrl or force range): τ [N·m] reaches the joint unchanged. An
  MJCF's position/velocity servos (or tendon/site actuators) are refused
  (``actuators="refuse"``, the default) or replaced (``"replace"``).
* the URDF's ``<dynamics damping friction>`` (which MuJoCo imports and
  Pinocchio's ABA ignores) is set to the realism knobs (default 0); an MJCF's
  own values are kept unless a knob replaces them (each replaced value is
  recorded); joint range limits and contacts are disabled, as in the Pinocchio
  plant; gravity is pinadapt's.

With no realism knob set, M(q) and C(q, q̇)q̇ + g(q) equal Pinocchio's to
rounding (``tests/test_mujoco.py``). Realism knobs (:class:`Realism`):
armature (rotor inertia added to M's diagonal) [kg·m²], viscous damping
[N·m·s/rad] and friction loss (Coulomb, MuJoCo's soft constraint) [N·m], one
value or one per joint.

``import mujoco`` happens inside these functions only; without the optional
extra, :func:`require_mujoco` raises one line with the install command.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.errors import DesignConstantError, RobotModelError
from pinadapt.plant.base import describe_arm

FloatArray = NDArray[np.float64]
Disturbance = Callable[[float, FloatArray, FloatArray], FloatArray]

#: MuJoCo integrators by pinadapt's name.
INTEGRATORS = ("rk4", "implicitfast", "implicit", "euler")

#: Defaults of the MuJoCo plant. RK4 is the integrator of pinadapt's Pinocchio plant
#: (:mod:`pinadapt.sim.zoh`), so with no knob both engines discretize the same ODE the same way
#: and any difference is the model's. Its step is the hold interval over ``substeps`` (4 by
#: default, as the Pinocchio plant's RK4 substeps): 0.25 ms at 1 kHz, far below the time
#: constants the knobs add (armature/damping ~ 0.1 s).
MUJOCO_DEFAULTS: dict[str, Any] = {"integrator": "rk4", "substeps": 4, "actuators": "refuse"}

ACTUATOR_POLICIES = ("refuse", "replace")

_INSTALL_HINT = 'pip install "pinadapt[mujoco]"  (or: pip install "mujoco>=4.0,<4.1")'


#: MuJoCo's last warnings (its text), kept by pinadapt's warning handler instead of MUJOCO_LOG.TXT.
MUJOCO_WARNINGS: deque[str] = deque(maxlen=16)


def _keep_warning(text: str) -> None:
    MUJOCO_WARNINGS.append(str(text).strip())


def require_mujoco() -> Any:
    """The ``mujoco`` module, or a one-line :class:`RobotModelError` with the install command.

    Unless the process has set a MuJoCo warning handler of its own, pinadapt sets one that keeps
    MuJoCo's warnings in :data:`MUJOCO_WARNINGS`: by default MuJoCo prints them and appends them to
    ``MUJOCO_LOG.TXT`` in the working directory. A warning that MuJoCo reset an unstable state ends
    a run with that reason (:meth:`MujocoPlant.hold`).
    """
    try:
        import mujoco
    except ImportError:
        raise RobotModelError(f"the MuJoCo plant needs the mujoco package: {_INSTALL_HINT}") from None
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_keep_warning)
    return mujoco


def mujoco_version() -> str | None:
    """MuJoCo's version, or None when it is not installed."""
    try:
        import mujoco
    except ImportError:
        return None
    return str(mujoco.__version__)


@dataclass(frozen=True)
class Realism:
    """What the MuJoCo arm has that pinadapt's rigid-body model does not, per joint (order of q).

    A plant's :attr:`MujocoPlant.realism` is the values in use: the knobs (0 when not given) for a URDF
    arm, the MJCF file's own values (or the knobs that replaced them) for an MJCF arm.

    Attributes:
        armature: rotor inertia reflected at the joint, added to M(q)'s diagonal, shape (m,) [kg·m²].
        damping: viscous damping τ = -d q̇, shape (m,) [N·m·s/rad].
        friction_loss: Coulomb friction magnitude, shape (m,) [N·m] (MuJoCo's frictionloss).
    """

    armature: tuple[float, ...]
    damping: tuple[float, ...]
    friction_loss: tuple[float, ...]

    @classmethod
    def of(
        cls,
        m: int,
        *,
        armature: float | ArrayLike | None = None,
        damping: float | ArrayLike | None = None,
        friction_loss: float | ArrayLike | None = None,
    ) -> Realism:
        """Each knob as one value (every joint) or m values; None = 0. Values must be finite and >= 0."""
        return cls(
            _per_joint(armature, m, "armature"),
            _per_joint(damping, m, "damping"),
            _per_joint(friction_loss, m, "friction_loss"),
        )

    @property
    def any(self) -> bool:
        """True if some knob is non-zero (the plant then differs from pinadapt's model)."""
        return any(v != 0.0 for v in (*self.armature, *self.damping, *self.friction_loss))

    def to_dict(self) -> dict[str, Any]:
        """Plain data with units."""
        return {
            "armature_kgm2": list(self.armature),
            "damping_Nms_rad": list(self.damping),
            "friction_loss_Nm": list(self.friction_loss),
        }


def _per_joint(value: float | ArrayLike | None, m: int, name: str) -> tuple[float, ...]:
    if value is None:
        return (0.0,) * m
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if arr.ndim != 1 or arr.size not in (1, m):
        raise DesignConstantError(name, arr.tolist(), f"one value or {m} values (one per joint)")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise DesignConstantError(name, arr.tolist(), "finite and >= 0")
    return tuple(float(v) for v in np.broadcast_to(arr, (m,)))


@dataclass
class _Changes:
    """What loading changed in the MuJoCo model (recorded in the summary)."""

    removed_force_clips: dict[str, list[float]] = field(default_factory=dict)
    removed_actuators: list[str] = field(default_factory=list)
    replaced_servos: list[str] = field(default_factory=list)
    overridden_urdf_dynamics: dict[str, dict[str, float]] = field(default_factory=dict)
    removed_joints: list[str] = field(default_factory=list)
    removed_equalities: int = 0
    #: one line per other change: a file value a knob replaced, a tendon or equality removed with a locked
    #: joint, a mesh skipped because its file is missing, the sensors removed
    notes: list[str] = field(default_factory=list)


class MujocoPlant:
    """A fixed-base arm simulated by MuJoCo, in pinadapt's joint order.

    Build with :meth:`from_robot` (same URDF and locks as a
    :class:`~pinadapt.plant.robot.RobotModel`) or :meth:`from_mjcf`.
    It offers the offline model of a robot too (:meth:`mass_matrix`,
    :meth:`bias`, :meth:`B`, :meth:`f`, :meth:`inverse_dynamics`, limits,
    :meth:`describe`), so an MJCF-only arm can be designed for from MuJoCo.

    Attributes:
        name, source: the robot's name and where it came from.
        realism: the knobs (:class:`Realism`).
        integrator: MuJoCo integrator (one of :data:`INTEGRATORS`).
        substeps: MuJoCo steps per hold interval (timestep = T/substeps).
        nominal: the Pinocchio model it mirrors (:meth:`from_robot`) or None (MJCF-only).
    """

    def __init__(
        self,
        spec: Any,
        *,
        joint_names: Sequence[str],
        name: str,
        source: str,
        realism: Realism,
        integrator: str,
        substeps: int,
        gravity: bool,
        changes: _Changes,
        locked: Sequence[str] = (),
        nominal: Any = None,
        reference_q: FloatArray | None = None,
        limits: tuple[FloatArray, FloatArray] | None = None,
        payload: tuple[float, FloatArray, float] | None = None,
    ) -> None:
        mujoco = require_mujoco()
        if integrator not in INTEGRATORS:
            raise DesignConstantError("integrator", integrator, f"one of {INTEGRATORS}")
        if int(substeps) < 1:
            raise DesignConstantError("substeps", substeps, ">= 1")
        self.name, self.source = name, source
        self.realism, self.integrator, self.substeps = realism, integrator, int(substeps)
        self.nominal = nominal
        self.reference_source = (
            "example-robot-data's reference pose q0" if nominal is not None else "the MJCF's keyframe 'home'"
        )
        self.locked = tuple(locked)
        self.urdf_path = None if nominal is None else nominal.urdf_path
        self.visual_model = None if nominal is None else nominal.visual_model
        self.collision_model = None if nominal is None else nominal.collision_model
        self._changes = changes
        self._mjcf: dict[str, Any] | None = None
        #: an MJCF arm: the file's own armature, damping and friction loss per joint (:attr:`realism` is what
        #: is in use: these, or the knobs that replaced them); None for a URDF arm
        self.file_realism: Realism | None = None
        names = tuple(joint_names)
        one_dof = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        joints = {j.name: j for j in spec.joints}
        bad = [f"{j.name or '(unnamed)'} ({j.type.name})" for j in spec.joints if j.type not in one_dof]
        if bad:
            raise RobotModelError(
                f"robot {name!r}: joint(s) {', '.join(bad)} are not hinge/slide: pinadapt controls fixed-base arms "
                "whose joints each have one degree of freedom"
            )
        missing = [n for n in names if n not in joints]
        extra = [n for n in joints if n not in names]
        if missing or extra:
            raise RobotModelError(
                f"robot {name!r}: MuJoCo's joints do not match pinadapt's by name: missing in MuJoCo "
                f"{missing or 'none'}, only in MuJoCo {extra or 'none'}"
            )
        for a in list(spec.actuators):
            spec.delete(a)
        for k, jn in enumerate(names):
            j = joints[jn]
            if _limited(mujoco, j.actfrclimited, j.actfrcrange):  # clamps the sum of its actuators' torques
                lo, hi = changes.removed_force_clips.get(jn, [-math.inf, math.inf])
                lo, hi = max(lo, float(j.actfrcrange[0])), min(hi, float(j.actfrcrange[1]))
                changes.removed_force_clips[jn] = [lo, hi]
            j.armature = realism.armature[k]
            j.damping[0] = realism.damping[k]
            j.frictionloss = realism.friction_loss[k]
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
            spec.add_actuator(
                name=f"pinadapt_tau_{jn}",
                target=jn,
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gear=[1, 0, 0, 0, 0, 0],
                ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE,
            )
        self.payload = None
        if payload is not None and payload[0] > 0.0:  # (mass [kg], position in the last joint's body [m], radius [m])
            mass, pos, radius = float(payload[0]), np.asarray(payload[1], dtype=np.float64), float(payload[2])
            inertia = max(0.4 * mass * radius**2, 1e-12 * mass)  # MuJoCo needs a positive inertia; a point ~ 0
            joints[names[-1]].parent.add_body(
                name="pinadapt_payload",
                pos=pos,
                ipos=[0.0, 0.0, 0.0],
                mass=mass,
                inertia=[inertia] * 3,
                explicitinertial=True,
            )
            self.payload = {"mass_kg": mass, "position_m": pos.tolist(), "radius_m": radius}
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        if not gravity:
            spec.option.gravity = [0.0, 0.0, 0.0]
        spec.option.integrator = {
            "rk4": mujoco.mjtIntegrator.mjINT_RK4,
            "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
            "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
            "euler": mujoco.mjtIntegrator.mjINT_EULER,
        }[integrator]
        self.model = _compile(spec, source)
        self.data = mujoco.MjData(self.model)
        self._mj = mujoco
        warn = mujoco.mjtWarning
        self._bad_state = {
            int(warn.mjWARN_BADQPOS): "positions",
            int(warn.mjWARN_BADQVEL): "velocities",
            int(warn.mjWARN_BADQACC): "accelerations",
        }
        #: Why the last :meth:`hold` returned NaN (MuJoCo reset an unstable state), or None.
        self.unstable_reason: str | None = None
        mdl = self.model
        jid = [mujoco.mj_name2id(mdl, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        self._qadr = np.array([mdl.jnt_qposadr[i] for i in jid])
        self._vadr = np.array([mdl.jnt_dofadr[i] for i in jid])
        self._aid = np.array([mujoco.mj_name2id(mdl, mujoco.mjtObj.mjOBJ_ACTUATOR, f"pinadapt_tau_{n}") for n in names])
        self._identity = (
            np.array_equal(self._qadr, np.arange(len(names)))
            and np.array_equal(self._vadr, np.arange(len(names)))
            and np.array_equal(self._aid, np.arange(len(names)))
            and mdl.nq == mdl.nv == mdl.nu == len(names)
        )
        if not self._identity:  # pragma: no cover - MuJoCo orders 1-dof joints as its tree, like Pinocchio
            raise RobotModelError(f"robot {name!r}: MuJoCo's coordinates are not one per joint in joint order")
        self._joint_names = names
        self.continuous = tuple(False for _ in names)
        if nominal is not None:
            self.continuous = tuple(nominal.continuous)
            self.lower_limit: FloatArray = nominal.lower_limit.copy()
            self.upper_limit: FloatArray = nominal.upper_limit.copy()
            self.velocity_limit: FloatArray = nominal.velocity_limit.copy()
            self.effort_limit: FloatArray = nominal.effort_limit.copy()
            self.reference_q = None if nominal.reference_q is None else nominal.reference_q.copy()
        else:
            if limits is None:
                raise RobotModelError(f"robot {name!r}: an MJCF plant needs its joint limits")
            self.lower_limit, self.upper_limit = limits[0].copy(), limits[1].copy()
            self.velocity_limit = np.full(len(names), np.inf)
            # what the file's actuators deliver at the joint both ways: min(-lo, hi) of its range
            clips = [self._changes.removed_force_clips.get(n, [-np.inf, np.inf]) for n in names]
            self.effort_limit = np.array([max(0.0, min(-lo, hi)) for lo, hi in clips], dtype=np.float64)
            unbounded = [n for n, e in zip(names, self.effort_limit, strict=True) if not math.isfinite(e)]
            if unbounded:
                raise RobotModelError(
                    f"{source}: joint(s) {', '.join(unbounded)} have no finite effort limit: no actuator on them "
                    "gives a finite joint torque (a motor's ctrlrange × gain × gear, or a forcerange × gear; a "
                    "servo's ctrlrange bounds its setpoint, not its force) and the joint has no actuatorfrcrange: "
                    'give the joint actuatorfrcrange="-N N" [N·m] (or a ctrlrange/forcerange on its actuator)'
                )
            self.reference_q = reference_q
        self._zero = np.zeros(self.m)
        self._M = np.zeros((self.m, self.m))
        self.set_hold(1e-3)

    # ------------------------------------------------------------ loading
    @classmethod
    def from_robot(
        cls,
        robot: Any,
        *,
        armature: float | ArrayLike | None = None,
        damping: float | ArrayLike | None = None,
        friction_loss: float | ArrayLike | None = None,
        integrator: str = MUJOCO_DEFAULTS["integrator"],
        substeps: int = MUJOCO_DEFAULTS["substeps"],
        payload: Any = None,
    ) -> MujocoPlant:
        """The arm of a :class:`~pinadapt.plant.robot.RobotModel` in MuJoCo, from the same URDF.

        ``payload`` (a :class:`~pinadapt.plant.perturbation.Payload`) adds a body of that mass to the
        last joint's body, at its position (default the tool point, as the Pinocchio plant's).

        The URDF's visual and collision geometry is stripped (no mesh is read);
        the joints pinadapt locked are removed at the position pinadapt locked
        them; joints are matched by name. Gravity as the robot's (on or zero).

        Raises:
            RobotModelError: no URDF path, mujoco missing, joints that do not match.
        """
        mujoco = require_mujoco()
        path = getattr(robot, "urdf_path", None)
        if path is None or not Path(path).is_file():
            raise RobotModelError(f"robot {robot.name!r} has no URDF file on disk for MuJoCo (source {robot.source})")
        root = ET.parse(path).getroot()
        for link in root.iter("link"):
            for tag in ("visual", "collision"):
                for el in link.findall(tag):
                    link.remove(el)
        changes = _Changes()
        for joint in root.iter("joint"):
            dyn = joint.find("dynamics")
            if dyn is not None:
                vals = {k: float(dyn.get(k, 0.0)) for k in ("damping", "friction") if float(dyn.get(k, 0.0)) != 0.0}
                if vals and joint.get("name") not in robot.locked:
                    changes.overridden_urdf_dynamics[str(joint.get("name"))] = vals
        try:
            spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
        except Exception as exc:
            raise RobotModelError(f"MuJoCo cannot read {path}: {str(exc).strip().splitlines()[0]}") from None
        lock_at = _lock_positions(robot)
        _remove_joints(mujoco, spec, lock_at, changes)
        realism = Realism.of(robot.m, armature=armature, damping=damping, friction_loss=friction_loss)
        gravity = bool(np.any(robot.gravity != 0.0))
        load = None
        if payload is not None and payload.mass_kg > 0.0:
            from pinadapt.plant.perturbation import tool_point

            where = tool_point(robot) if payload.position_m is None else np.asarray(payload.position_m)
            load = (payload.mass_kg, where, payload.radius_m)
        return cls(
            spec,
            joint_names=robot.joint_names,
            name=robot.name,
            source=f"{robot.source} (URDF {path}, visuals stripped)",
            realism=realism,
            integrator=integrator,
            substeps=substeps,
            gravity=gravity,
            changes=changes,
            locked=robot.locked,
            nominal=robot,
            payload=load,
        )

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        *,
        actuators: str = MUJOCO_DEFAULTS["actuators"],
        lock: Sequence[str] | None = None,
        gravity: bool = True,
        armature: float | ArrayLike | None = None,
        damping: float | ArrayLike | None = None,
        friction_loss: float | ArrayLike | None = None,
        integrator: str = MUJOCO_DEFAULTS["integrator"],
        substeps: int = MUJOCO_DEFAULTS["substeps"],
    ) -> MujocoPlant:
        """An arm from an MJCF file (``.xml``): its hinge/slide joints in MuJoCo's order.

        Args:
            path: the MJCF file. Visual geometry is not loaded; a mesh whose file
                is missing (resolved from the file's directory and ``meshdir``) is
                skipped with the geoms that use it, with a note in the changes
                (contacts are off, so collision geometry is not needed; a body
                without ``<inertial>`` then has the mass and inertia of its
                remaining geoms). Inertias are the bodies' (or from geoms, as
                MuJoCo computes them).
            actuators: ``"refuse"``: an actuator that is not a plain joint
                torque motor (a position or velocity servo, a tendon or site
                actuator) is an error; ``"replace"``: every actuator becomes a
                torque motor on its joint. Torque motors are always replaced by
                gear-1 unclipped ones. The joint torque each joint's actuators
                could deliver (gear × gain × ctrl range ∩ force range, summed over
                its actuators, ∩ the joint's actuatorfrcrange; a servo's force range
                × gear) is recorded and is the plant's ``effort_limit`` [N·m]:
                min(-lower, upper) of that range. A joint left without a finite
                range is an error (give it ``actuatorfrcrange``).
            lock: joints to remove, at their ``home`` keyframe's value (else 0).
                None (default): every gripper/finger joint (a name containing
                ``gripper`` or ``finger``, as for a URDF) and every joint a
                ``<tendon><fixed>`` or a joint equality couples with one of them;
                ``()`` keeps every joint. The tendons, equalities, actuators that
                use a removed joint go with it (each recorded).
            gravity: keep the model's gravity or zero it.
            armature, damping, friction_loss: None (default) keeps the file's own value
                of each joint (its ``<joint>`` attributes and ``<default>`` classes, as
                MuJoCo compiles them); a value replaces it, and each replaced value is
                recorded in the changes. Armature and damping enter the dynamics the
                design is made on (M(q) + armature, f); friction loss is MuJoCo's
                constraint: the design sees it only through MuJoCo's forward dynamics.
            integrator, substeps: as :meth:`from_robot`.

        Raises:
            RobotModelError: missing/malformed file, a servo with ``actuators="refuse"``,
                unknown joint to lock, a joint that is not one-degree-of-freedom, a joint
                without a finite effort limit.
        """
        mujoco = require_mujoco()
        if actuators not in ACTUATOR_POLICIES:
            raise DesignConstantError("mjcf actuators", actuators, f"one of {ACTUATOR_POLICIES}")
        p = Path(path)
        if not p.is_file():
            raise RobotModelError(f"MJCF file not found: {p}")
        try:
            root = ET.parse(p).getroot()
        except ET.ParseError as exc:
            raise RobotModelError(f"malformed MJCF {p}: {exc}") from None
        if root.tag != "mujoco":
            raise RobotModelError(f"malformed MJCF {p}: root element is <{root.tag}>, expected <mujoco>")
        try:
            spec = mujoco.MjSpec.from_file(str(p))
        except Exception as exc:
            raise RobotModelError(f"MuJoCo cannot read {p}: {str(exc).strip().splitlines()[0]}") from None
        spec.compiler.discardvisual = True  # visual-only geoms are not kept
        changes = _Changes()
        _skip_missing_meshes(mujoco, spec, p, changes)
        names_all = [j.name for j in spec.joints]
        lock = _default_mjcf_locks(mujoco, spec) if lock is None else tuple(lock)
        unknown = [j for j in lock if j not in names_all]
        if unknown:
            raise RobotModelError(f"cannot lock unknown joint(s) {', '.join(unknown)}; joints: {', '.join(names_all)}")
        home = _home_keyframe(mujoco, spec)
        full = _compile(spec, f"MJCF {p}")  # the file as MuJoCo compiles it: defaults classes resolved
        values: dict[str, float] = {}
        physics: dict[str, tuple[float, float, float]] = {}
        for jn in names_all:
            if not jn:
                continue
            i = mujoco.mj_name2id(full, mujoco.mjtObj.mjOBJ_JOINT, jn)
            values[jn] = float(home[full.jnt_qposadr[i]]) if home is not None else 0.0
            d = int(full.jnt_dofadr[i])
            physics[jn] = (float(full.dof_armature[d]), float(full.dof_damping[d]), float(full.dof_frictionloss[d]))
        _remove_joints(mujoco, spec, {j: values.get(j, 0.0) for j in lock}, changes)
        servos = []
        reach: dict[str, list[float]] = {}  # per joint: the sum of its actuators' joint-torque ranges
        for a in spec.actuators:
            if a.trntype == mujoco.mjtTrn.mjTRN_JOINT:
                lo, hi = _actuator_clip(mujoco, a)
                r = reach.setdefault(a.target, [0.0, 0.0])
                r[0], r[1] = r[0] + lo, r[1] + hi
            if _is_joint_motor(mujoco, a):
                changes.removed_actuators.append(a.name or f"motor on {a.target}")
            else:
                servos.append(a)
        for jn, (lo, hi) in reach.items():
            if math.isfinite(lo) or math.isfinite(hi):
                changes.removed_force_clips[jn] = [lo, hi]
        if servos and actuators == "refuse":
            listed = ", ".join(f"{a.name or '(unnamed)'} on {a.target} ({_actuator_kind(mujoco, a)})" for a in servos)
            raise RobotModelError(
                f"MJCF {p} has actuators that are not joint torque motors: {listed}; pinadapt's controller outputs "
                "joint torques: use --mjcf-actuators replace (library: actuators='replace') to replace every "
                "actuator by a torque motor on its joint"
            )
        changes.replaced_servos = [f"{a.name or '(unnamed)'} on {a.target}" for a in servos]
        sensors = list(spec.sensors)
        for s in sensors:  # pinadapt reads q and q̇ from the state; a sensor may name a replaced actuator
            spec.delete(s)
        if sensors:
            changes.notes.append(f"{len(sensors)} MuJoCo sensor(s) removed (pinadapt reads q and q̇ from the state)")
        for k in list(spec.keys):
            spec.delete(k)  # a keyframe sized for the full model no longer fits
        names = [j.name for j in spec.joints]
        if any(not n for n in names):
            raise RobotModelError(f"MJCF {p}: every joint needs a name (pinadapt maps joints by name)")
        lower = np.full(len(names), -np.pi)
        upper = np.full(len(names), np.pi)
        for k, j in enumerate(spec.joints):
            lim = j.limited
            if lim == mujoco.mjtLimited.mjLIMITED_TRUE or (
                lim == mujoco.mjtLimited.mjLIMITED_AUTO and j.range[1] > j.range[0]
            ):
                lower[k], upper[k] = float(j.range[0]), float(j.range[1])
        ref = None if home is None else np.array([values[n] for n in names])
        file_realism = Realism(
            tuple(physics[n][0] for n in names),
            tuple(physics[n][1] for n in names),
            tuple(physics[n][2] for n in names),
        )
        realism = Realism.of(len(names), armature=armature, damping=damping, friction_loss=friction_loss)
        realism = Realism(
            file_realism.armature if armature is None else realism.armature,
            file_realism.damping if damping is None else realism.damping,
            file_realism.friction_loss if friction_loss is None else realism.friction_loss,
        )
        for label, unit, was, now in (
            ("armature", "kg·m²", file_realism.armature, realism.armature),
            ("damping", "N·m·s/rad", file_realism.damping, realism.damping),
            ("friction loss", "N·m", file_realism.friction_loss, realism.friction_loss),
        ):
            for n, a, b in zip(names, was, now, strict=True):
                if a != b:
                    changes.notes.append(f"{label} of joint {n}: file {a:g} -> {b:g} {unit} (knob)")
        plant = cls(
            spec,
            joint_names=names,
            name=str(spec.modelname or p.stem),
            source=f"MJCF {p}",
            realism=realism,
            integrator=integrator,
            substeps=substeps,
            gravity=gravity,
            changes=changes,
            locked=tuple(lock),
            reference_q=ref,
            limits=(lower, upper),
        )
        plant.file_realism = file_realism
        plant._mjcf = {"path": p, "actuators": actuators, "lock": tuple(lock), "gravity": gravity}
        return plant

    def with_settings(
        self,
        *,
        armature: float | ArrayLike | None = None,
        damping: float | ArrayLike | None = None,
        friction_loss: float | ArrayLike | None = None,
        integrator: str = MUJOCO_DEFAULTS["integrator"],
    ) -> MujocoPlant:
        """The same arm loaded again with these realism knobs and integrator (this one is not changed).

        A knob left None is 0 for a URDF arm and the file's own value for an MJCF arm."""
        knobs: dict[str, Any] = {
            "armature": armature,
            "damping": damping,
            "friction_loss": friction_loss,
            "integrator": integrator,
        }
        if self._mjcf is not None:
            return MujocoPlant.from_mjcf(**self._mjcf, **knobs, substeps=self.substeps)
        return MujocoPlant.from_robot(self.nominal, **knobs, substeps=self.substeps)

    # ------------------------------------------------------------ description
    @property
    def m(self) -> int:
        """Number of controlled joints."""
        return len(self._joint_names)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in the order of q."""
        return self._joint_names

    @property
    def gravity(self) -> FloatArray:
        """Gravity vector of the model, m/s²."""
        return np.asarray(self.model.opt.gravity, dtype=np.float64).copy()

    @property
    def timestep(self) -> float:
        """MuJoCo's step [s] (the hold interval over ``substeps`` once :meth:`set_hold` has been called)."""
        return float(self.model.opt.timestep)

    def set_hold(self, T: float, substeps: int | None = None) -> None:
        """Set the hold interval T [s]: MuJoCo then steps ``substeps`` times with timestep T/substeps."""
        if substeps is not None:
            if int(substeps) < 1:
                raise DesignConstantError("substeps", substeps, ">= 1")
            self.substeps = int(substeps)
        self._T = float(T)
        self.model.opt.timestep = self._T / self.substeps

    def engine(self) -> dict[str, Any]:
        """Every setting of the engine, for summaries: version, integrator, timestep, knobs, what loading changed."""
        c = self._changes
        return {
            "plant": "mujoco",
            "engine": "MuJoCo",
            "version": mujoco_version(),
            "integrator": self.integrator,
            "substeps": self.substeps,
            "timestep_s": self.timestep,
            "realism": self.realism.to_dict(),
            "model_mismatch": self.realism.any or self.nominal is None,
            "joint_range_limits": "off (as the Pinocchio plant)",
            "contacts": "off",
            "torque_input": "one gear-1 motor per joint, no ctrl/force clip (limits are applied by pinadapt)",
            "removed_force_clips_Nm": dict(c.removed_force_clips),
            "removed_actuators": list(c.removed_actuators),
            "replaced_servos": list(c.replaced_servos),
            "urdf_dynamics_overridden": dict(c.overridden_urdf_dynamics),
            "removed_joints": list(c.removed_joints),
            "removed_equalities": c.removed_equalities,
            "file_realism": None if self.file_realism is None else self.file_realism.to_dict(),
            "loading_notes": list(c.notes),
            "payload": self.payload,
        }

    def describe(self) -> dict[str, Any]:
        """Plain-data description for summaries (as :meth:`RobotModel.describe`), with the armature, damping
        and friction loss in use and what loading changed in the model."""
        return {**describe_arm(self), "realism": self.realism.to_dict(), "loading_notes": list(self._changes.notes)}

    def limit_sources(self) -> list[str]:
        """Where each joint's range comes from (for the workspace of :func:`~pinadapt.plant.bounds.robot_b_bounds`)."""
        return [
            "MJCF range" if hi > lo and not (lo == -np.pi and hi == np.pi) else "no MJCF range: [-pi, pi]"
            for lo, hi in zip(self.lower_limit, self.upper_limit, strict=True)
        ]

    # ------------------------------------------------------------ dynamics
    def _load(self, q: FloatArray, qdot: FloatArray) -> None:
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = qdot

    def forward_dynamics(self, q: FloatArray, qdot: FloatArray, tau: FloatArray) -> FloatArray:
        """q̈ from MuJoCo's forward dynamics (mj_forward: armature, damping, friction loss included), shape (m,)."""
        self._load(q, qdot)
        self.data.ctrl[:] = tau
        self._mj.mj_forward(self.model, self.data)
        return self.data.qacc.copy()

    def hold(
        self,
        q: FloatArray,
        qdot: FloatArray,
        tau: FloatArray,
        t: float,
        disturbance: Disturbance | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """(q, q̇) one hold interval later: ``substeps`` MuJoCo steps with τ [N·m] held (zero-order hold).

        ``disturbance(t, q, q̇)`` [N·m], if given, is added to τ at the start of each step.
        If MuJoCo found the state unstable (NaN, inf or huge q, q̇ or q̈: its warnings
        mjWARN_BADQPOS/BADQVEL/BADQACC) it resets the state to the model's rest; this returns
        NaN instead (so the run ends, not completed) and says why in :attr:`unstable_reason`.
        """
        mj, mdl, d = self._mj, self.model, self.data
        self._load(q, qdot)
        d.time = t
        h = mdl.opt.timestep
        for w in self._bad_state:
            d.warning[w].number = 0
        for j in range(self.substeps):
            d.ctrl[:] = tau if disturbance is None else tau + disturbance(t + j * h, d.qpos.copy(), d.qvel.copy())
            mj.mj_step(mdl, d)
        bad = [what for w, what in self._bad_state.items() if d.warning[w].number]
        if bad:
            self.unstable_reason = (
                f"MuJoCo found NaN, inf or huge values of the joint {' and '.join(bad)} in the hold interval from "
                f"t={t:.6g} s (the simulation is unstable; MuJoCo reset the state): lower the realism knobs "
                "(--damping, --armature, --friction-loss) or the hold interval"
            )
            nan = np.full(self.m, np.nan)
            return nan, nan.copy()
        return d.qpos.copy(), d.qvel.copy()

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """M(q) + armature from MuJoCo (mj_fullM of MjData.M; MuJoCo 4's name for qM), shape (m, m) [kg·m²]."""
        qa = as_array(q, (self.m,), "q")
        self._load(qa, self._zero)
        self._mj.mj_kinematics(self.model, self.data)
        self._mj.mj_comPos(self.model, self.data)
        self._mj.mj_crb(self.model, self.data)
        M = np.zeros((self.m, self.m))
        self._mj.mj_fullM(self.model, self.data, M)
        return M

    def bias(self, q: ArrayLike, qdot: ArrayLike) -> FloatArray:
        """C(q, q̇)q̇ + g(q) from MuJoCo (qfrc_bias), shape (m,) [N·m]. Damping and friction are not in it."""
        qa = as_array(q, (self.m,), "q")
        va = as_array(qdot, (self.m,), "qdot")
        self._load(qa, va)
        self.data.ctrl[:] = 0.0
        self._mj.mj_forward(self.model, self.data)
        return self.data.qfrc_bias.copy()

    def f(self, q: ArrayLike, qdot: ArrayLike) -> FloatArray:
        """f(x): q̈ with τ = 0, shape (m,) [rad/s²]."""
        qa = as_array(q, (self.m,), "q")
        va = as_array(qdot, (self.m,), "qdot")
        return self.forward_dynamics(qa, va, self._zero)

    def B(self, q: ArrayLike) -> FloatArray:
        """B(x) = (M(q) + armature)⁻¹, shape (m, m) [1/(kg·m²)], symmetric."""
        Minv = np.linalg.inv(self.mass_matrix(q))
        return 0.5 * (Minv + Minv.T)

    def inverse_dynamics(self, q: FloatArray, qdot: FloatArray, qddot: FloatArray) -> FloatArray:
        """τ that gives q̈ (mj_inverse: with armature, damping, friction loss), shape (m,) [N·m]."""
        self._load(q, qdot)
        self.data.qacc[:] = qddot
        self._mj.mj_inverse(self.model, self.data)
        return self.data.qfrc_inverse.copy()


# ---------------------------------------------------------------- helpers
def _lock_positions(robot: Any) -> dict[str, float]:
    """Locked joint -> the value pinadapt locked it at (the reference configuration), from the full URDF."""
    if not robot.locked:
        return {}
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(robot.urdf_path))
    q_ref = pin.neutral(full)
    if robot.source.startswith("example-robot-data:"):
        import example_robot_data as erd

        q0 = getattr(erd.load(robot.name), "q0", None)
        if q0 is not None and len(q0) == full.nq:
            q_ref = np.asarray(q0, dtype=np.float64)
    out = {}
    for jn in robot.locked:
        j = full.joints[full.getJointId(jn)]
        if j.nq == 2:
            out[jn] = float(math.atan2(q_ref[j.idx_q + 1], q_ref[j.idx_q]))
        else:
            out[jn] = float(q_ref[j.idx_q])
    return out


def _tendon_joints(mujoco: Any, spec: Any) -> dict[str, list[str]]:
    """Tendon name -> the joints in its path (a ``<fixed>`` tendon's; empty for a spatial one without joints)."""
    out = {}
    for k, t in enumerate(spec.tendons):
        joints = [str(getattr(w.target, "name", w.target)) for w in t.path if w.type == mujoco.mjtWrap.mjWRAP_JOINT]
        out[t.name or f"(tendon {k})"] = joints
    return out


def _default_mjcf_locks(mujoco: Any, spec: Any) -> tuple[str, ...]:
    """An MJCF's default locks: its gripper/finger joints (as a URDF's) and every joint a fixed tendon or a
    joint equality couples with a locked one, in the file's joint order."""
    from pinadapt.plant.robot import GRIPPER_WORDS

    names = [j.name for j in spec.joints if j.name]
    locked = {n for n in names if any(w in n.lower() for w in GRIPPER_WORDS)}
    groups = [set(js) for js in _tendon_joints(mujoco, spec).values()]
    groups += [{e.name1, e.name2} - {""} for e in spec.equalities if e.type == mujoco.mjtEq.mjEQ_JOINT]
    grown = True
    while grown:
        grown = False
        for g in groups:
            if g & locked and not g <= locked:
                locked |= g
                grown = True
    return tuple(n for n in names if n in locked)


def _remove_joints(mujoco: Any, spec: Any, lock_at: dict[str, float], changes: _Changes) -> None:
    """Delete joints, fixing their bodies at the given joint values (the body moves as the joint would), with the
    tendons, equalities and actuators that use them (each tendon and equality recorded)."""
    # read before a joint a path names is deleted
    tendons = list(zip(list(spec.tendons), _tendon_joints(mujoco, spec).items(), strict=True)) if lock_at else []
    for jn, val in lock_at.items():
        j = spec.joint(jn)
        body = j.parent
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, np.asarray(body.quat, dtype=np.float64))
        Rb = R.reshape(3, 3)
        axis = np.asarray(j.axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
        val = val - float(j.ref)
        if j.type == mujoco.mjtJoint.mjJNT_SLIDE:
            body.pos = np.asarray(body.pos) + Rb @ (axis * val)
        elif j.type == mujoco.mjtJoint.mjJNT_HINGE:
            qrot = np.zeros(4)
            mujoco.mju_axisAngle2Quat(qrot, axis, val)
            Rj = np.zeros(9)
            mujoco.mju_quat2Mat(Rj, qrot)
            p = np.asarray(j.pos, dtype=np.float64)
            body.pos = np.asarray(body.pos) + Rb @ (p - Rj.reshape(3, 3) @ p)
            qnew = np.zeros(4)
            mujoco.mju_mulQuat(qnew, np.asarray(body.quat, dtype=np.float64), qrot)
            body.quat = qnew
        else:
            raise RobotModelError(f"cannot lock joint {jn!r} of type {j.type.name}: only hinge and slide joints")
        spec.delete(j)
        changes.removed_joints.append(jn)
    gone_tendons = set()
    for t, (tn, joints) in tendons:
        hit = [j for j in joints if j in lock_at]
        if hit:
            spec.delete(t)
            gone_tendons.add(tn)
            changes.notes.append(f"tendon {tn} (joints {', '.join(joints)}) removed: {', '.join(hit)} locked")
    if lock_at:
        for e in list(spec.equalities):  # e.g. the URDF mimic coupling Panda's fingers
            pair = [n for n in (e.name1, e.name2) if n]
            joint_eq = e.type == mujoco.mjtEq.mjEQ_JOINT and any(n in lock_at for n in pair)
            tendon_eq = e.type == mujoco.mjtEq.mjEQ_TENDON and any(n in gone_tendons for n in pair)
            if joint_eq or tendon_eq:
                spec.delete(e)
                changes.removed_equalities += 1
                what = "joint" if joint_eq else "tendon"
                label = f" {e.name}" if e.name else ""
                changes.notes.append(f"equality{label} ({what} {' = '.join(pair)}) removed: {what} removed")
    for a in list(spec.actuators):
        if a.target in lock_at or (a.trntype == mujoco.mjtTrn.mjTRN_TENDON and a.target in gone_tendons):
            if a.target in gone_tendons:
                changes.notes.append(f"actuator {a.name or '(unnamed)'} on tendon {a.target} removed with it")
            spec.delete(a)


def _is_joint_motor(mujoco: Any, a: Any) -> bool:
    return bool(
        a.trntype == mujoco.mjtTrn.mjTRN_JOINT
        and a.gaintype == mujoco.mjtGain.mjGAIN_FIXED
        and a.biastype == mujoco.mjtBias.mjBIAS_NONE
        and a.dyntype == mujoco.mjtDyn.mjDYN_NONE
    )


def _actuator_kind(mujoco: Any, a: Any) -> str:
    if a.trntype != mujoco.mjtTrn.mjTRN_JOINT:
        return f"transmission {a.trntype.name}"
    if a.biastype == mujoco.mjtBias.mjBIAS_AFFINE:
        if a.biasprm[1] != 0:
            return "position servo"
        if a.biasprm[2] != 0:
            return "velocity servo"
    return f"gain {a.gaintype.name}, bias {a.biastype.name}, dynamics {a.dyntype.name}"


def _limited(mujoco: Any, flag: Any, rng: Any) -> bool:
    """MuJoCo's rule for ``ctrllimited``/``forcelimited``/``actuatorfrclimited``: true, or auto with a range given."""
    auto = flag == mujoco.mjtLimited.mjLIMITED_AUTO and rng[1] > rng[0]
    return bool(flag == mujoco.mjtLimited.mjLIMITED_TRUE or auto)


def _actuator_clip(mujoco: Any, a: Any) -> tuple[float, float]:
    """The joint torque range [N·m] (force [N] on a slide) a joint actuator can deliver, as MuJoCo computes it.

    MuJoCo: the actuator force is gain · ctrl (+ bias), ctrl clamped to ``ctrlrange``, the force
    clamped to ``forcerange``; the joint receives gear · force. A fixed-gain actuator without
    bias (a motor, or ``<general gainprm=...>``) is bounded by both ranges: force in
    gainprm[0] · ctrlrange ∩ forcerange; a servo (bias) by its force range only. The joint
    range is gear × that force range (sorted: a negative gear flips it); (-inf, inf) when unbounded.
    """
    lo, hi = -math.inf, math.inf
    motor = a.gaintype == mujoco.mjtGain.mjGAIN_FIXED and a.biastype == mujoco.mjtBias.mjBIAS_NONE
    if motor and _limited(mujoco, a.ctrllimited, a.ctrlrange):
        gain = float(a.gainprm[0])
        lo, hi = sorted((gain * float(a.ctrlrange[0]), gain * float(a.ctrlrange[1])))
    if _limited(mujoco, a.forcelimited, a.forcerange):
        lo, hi = max(lo, float(a.forcerange[0])), min(hi, float(a.forcerange[1]))
    gear = float(a.gear[0])
    if gear == 0.0:
        return 0.0, 0.0
    j = sorted((gear * lo, gear * hi))
    return j[0], j[1]


def _compile(spec: Any, source: str) -> Any:
    """``spec.compile()``, or a one-line :class:`RobotModelError` with MuJoCo's compiler message."""
    try:
        return spec.compile()
    except Exception as exc:  # mujoco raises ValueError with its compiler's message
        text = str(exc).strip().splitlines()[0]
        hint = (
            " (a body whose geoms were skipped, e.g. for a missing mesh file, needs an <inertial>)"
            if "mass and inertia" in text
            else ""
        )
        raise RobotModelError(f"MuJoCo cannot compile {source}: {text}{hint}") from None


def _skip_missing_meshes(mujoco: Any, spec: Any, path: Path, changes: _Changes) -> None:
    """Delete every mesh asset whose file is missing (from the MJCF's directory and ``meshdir``) and the geoms
    that use it, with a note each: contacts are off, so the plant needs geometry only for inertia."""
    meshdir = Path(spec.compiler.meshdir or "")
    base = meshdir if meshdir.is_absolute() else path.parent / meshdir
    from_geoms = spec.compiler.inertiafromgeom == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE
    for mesh in list(spec.meshes):
        if not mesh.file:
            continue  # vertices given in the file
        f = Path(mesh.file)
        where = f if f.is_absolute() else base / f
        if where.is_file():
            continue
        name = mesh.name or f.stem
        users = [g for g in spec.geoms if g.meshname == name]  # type="mesh" may be left to the compiler
        labels = [g.name or f"(unnamed, body {g.parent.name})" for g in users]
        bodies = sorted({g.parent.name for g in users if from_geoms or not g.parent.explicitinertial})
        for g in users:
            spec.delete(g)
        spec.delete(mesh)
        note = f"mesh {name} missing ({where}): geom(s) {', '.join(labels) or 'none'} skipped"
        if bodies:
            note += (
                f"; body(ies) {', '.join(bodies)} have no <inertial>: their mass and inertia are from their "
                "remaining geoms"
            )
        changes.notes.append(note)


def _home_keyframe(mujoco: Any, spec: Any) -> FloatArray | None:
    """qpos of the keyframe named ``home`` (MuJoCo Menagerie's convention), or None."""
    for k in spec.keys:
        if k.name == "home" and len(k.qpos):
            return np.asarray(k.qpos, dtype=np.float64).copy()
    return None
