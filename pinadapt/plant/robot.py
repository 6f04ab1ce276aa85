"""The plant: a fixed-base arm loaded with Pinocchio from URDF or example-robot-data.

In the paper's form (1) with y = q (the joint angles, rad) and r_i = 2:

    q̈ = f(x) + B(x) u,   f(x) = ABA(q, q̇, τ = 0),   B(x) = M(q)⁻¹,   u = τ [N·m].

The controller never sees this object: it is used to simulate the closed
loop and, offline, to estimate the bounds the design needs.

Joint coordinates: ``q`` is always one angle (or displacement) per degree of
freedom, shape (m,), in the order of ``joint_names``. A continuous joint,
which Pinocchio stores as (cos θ, sin θ), is converted inside this class.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array
from pinadapt.errors import PinadaptError, RobotModelError
from pinadapt.plant.base import describe_arm

FloatArray = NDArray[np.float64]

#: Robots shipped with pinadapt (URDF files in the ``pinadapt.robots`` package).
SHIPPED_ROBOTS = ("two_link",)

#: Joints locked by default (grippers are not controlled): every joint whose name contains one of these
#: words, case-insensitive (example-robot-data: Panda's panda_finger_joint1/2, Z1's jointGripper,
#: talos_arm's gripper_left_joint, Baxter's and PR2's *_gripper_*_finger_joint*; UR5 has none).
GRIPPER_WORDS = ("gripper", "finger")

#: The default locks of a few arms, as :func:`gripper_joints` finds them (for reference and tests).
DEFAULT_LOCKS: dict[str, tuple[str, ...]] = {
    "panda": ("panda_finger_joint1", "panda_finger_joint2"),
    "z1": ("jointGripper",),
}


def gripper_joints(model: pin.Model) -> tuple[str, ...]:
    """Names of the joints of ``model`` that :data:`GRIPPER_WORDS` marks as gripper/finger joints."""
    return tuple(n for n in list(model.names)[1:] if any(w in n.lower() for w in GRIPPER_WORDS))


def is_urdf_xml(spec: Any) -> bool:
    """True for a robot given as the URDF XML itself (a string containing ``<robot``), not a name or a path."""
    return isinstance(spec, str) and "<robot" in spec


def shipped_urdf(name: str) -> Path:
    """Path of a URDF shipped with pinadapt, e.g. ``shipped_urdf("two_link")``."""
    if name not in SHIPPED_ROBOTS:
        raise RobotModelError(f"no shipped robot {name!r}; shipped: {', '.join(SHIPPED_ROBOTS)}")
    try:
        return Path(str(resources.files("pinadapt.robots").joinpath(f"{name}.urdf")))
    except ModuleNotFoundError:  # running from a source checkout that is not installed
        return Path(__file__).resolve().parents[2] / "robots" / f"{name}.urdf"


@dataclass(frozen=True)
class _JointSlot:
    name: str
    idx_q: int
    idx_v: int
    continuous: bool


class RobotModel:
    """A fixed-base arm with m one-degree-of-freedom joints, as a plant.

    Build it with :meth:`load` (a name or a path), :meth:`from_urdf` or
    :meth:`from_example_robot_data`.

    Attributes:
        name: the robot's name.
        source: where it came from (path or ``example-robot-data:NAME``).
        model: the Pinocchio model (after locking joints).
        visual_model: its visual geometry (for meshcat), or None.
        collision_model: its collision geometry, or None.
        locked: names of the joints locked at load time.
        urdf_path: path of the URDF the model was built from.
        reference_q: a named reference pose of the source, shape (m,) [rad]
            (example-robot-data's ``q0``, e.g. Panda's ready pose), or None.
        reference_source: where ``reference_q`` comes from, in words, or None.
        reference_named: True when ``reference_q`` is a state the description names
            (an SRDF ``group_state``), False for a neutral configuration.
        reference_states: every named state (SRDF ``group_state``) of the source
            that example-robot-data loaded, name -> pose of shape (m,) [rad].
        load_notes: what loading changed from the source, in words (e.g. a
            free-flyer root that example-robot-data's loader adds, fixed to the world).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        source: str,
        visual_model: Any = None,
        collision_model: Any = None,
        locked: Sequence[str] = (),
        urdf_path: Path | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.name = name
        self.source = source
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.locked = tuple(locked)
        self.urdf_path = urdf_path
        #: URDF <mimic> couplings among the controlled joints (joint -> the joint it mimics); run as independent joints
        self.mimic_joints: dict[str, str] = {}
        self.reference_q: FloatArray | None = None
        #: where ``reference_q`` comes from (plain words), or None
        self.reference_source: str | None = None
        #: ``reference_q`` is a state the description names (an SRDF group_state), not its neutral pose
        self.reference_named = False
        #: the named states of the source's SRDF, name -> pose, each shape (m,) [rad]
        self.reference_states: dict[str, FloatArray] = {}
        #: what loading changed from the source (a fixed free-flyer root, a loader's quirk), plain words
        self.load_notes: list[str] = []
        #: why the visual geometry could not be loaded (a missing mesh), or None
        self.visual_error: str | None = None
        slots = []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            jname = model.names[jid]
            if joint.nv != 1 or joint.nq not in (1, 2):
                raise RobotModelError(
                    f"joint {jname!r} ({joint.shortname()}) has nq={joint.nq}, nv={joint.nv}: "
                    "pinadapt controls fixed-base arms whose joints each have one degree of freedom"
                )
            if joint.shortname().startswith("JointModelP"):  # PX, PY, PZ, PrismaticUnaligned
                raise RobotModelError(
                    f"joint {jname!r} is prismatic ({joint.shortname()}): pinadapt supports revolute and continuous "
                    "joints only (its errors, bounds and limits are in radians and degrees); lock it with --lock "
                    f"{jname} or make it revolute"
                )
            slots.append(_JointSlot(jname, joint.idx_q, joint.idx_v, joint.nq == 2))
        if not slots:
            raise RobotModelError(f"robot {name!r} has no movable joint")
        _check_inertias(model, name)
        self._slots = tuple(slots)
        self._has_continuous = any(s.continuous for s in slots)
        self._zero = np.zeros(model.nv)
        lower = np.full(self.m, -np.pi)
        upper = np.full(self.m, np.pi)
        for i, s in enumerate(slots):
            if not s.continuous:
                lo, hi = model.lowerPositionLimit[s.idx_q], model.upperPositionLimit[s.idx_q]
                if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                    lower[i], upper[i] = lo, hi
        self.lower_limit: FloatArray = lower
        self.upper_limit: FloatArray = upper
        self.velocity_limit: FloatArray = np.array([model.velocityLimit[s.idx_v] for s in slots])
        self.effort_limit: FloatArray = np.array([model.effortLimit[s.idx_v] for s in slots])

    # ------------------------------------------------------------ loading
    @classmethod
    def load(cls, spec: str | Path, *, lock: Sequence[str] | None = None, gravity: bool = True) -> RobotModel:
        """Load a robot from a name or a URDF path.

        Args:
            spec: ``"two_link"`` (shipped), an example-robot-data name such as
                ``"ur5"`` or ``"panda"``, a path to a ``.urdf`` file, or the URDF
                XML itself as a string (ROS's ``robot_description``: any string
                containing ``<robot``; :meth:`from_urdf_string`).
            lock: joint names to lock at their reference position; ``None``
                locks every gripper/finger joint (:func:`gripper_joints`: Panda's two
                finger joints, Z1's jointGripper); ``()`` locks none.
            gravity: keep the model's gravity (True) or zero it.

        Raises:
            RobotModelError: unknown name, missing or malformed file, unknown
                joint to lock, or a joint that is not one-degree-of-freedom.
        """
        text = str(spec)
        if is_urdf_xml(spec):
            return cls.from_urdf_string(text, lock=lock, gravity=gravity)
        if text.endswith(".urdf") or os.sep in text or Path(text).is_file():
            return cls.from_urdf(text, lock=lock, gravity=gravity)
        if text in SHIPPED_ROBOTS:
            return cls.from_urdf(shipped_urdf(text), lock=lock, gravity=gravity, name=text)
        return cls.from_example_robot_data(text, lock=lock, gravity=gravity)

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        *,
        lock: Sequence[str] | None = (),
        gravity: bool = True,
        package_dirs: Sequence[str | Path] = (),
        name: str | None = None,
    ) -> RobotModel:
        """Build from a URDF file (meshes resolved through ``package_dirs``; ``lock=None``: its grippers)."""
        p = Path(path)
        if not p.is_file():
            raise RobotModelError(f"URDF file not found: {p}")
        try:
            root = ET.parse(p).getroot()
        except ET.ParseError as exc:
            raise RobotModelError(f"malformed URDF {p}: {exc}") from None
        dirs = [str(d) for d in package_dirs] or [str(p.parent)]
        robot = cls._from_urdf_source(root, str(p), str(p), dirs, lock, gravity, name or root.get("name") or p.stem)
        robot.urdf_path = p
        return robot

    @classmethod
    def from_urdf_string(
        cls,
        xml: str,
        *,
        lock: Sequence[str] | None = (),
        gravity: bool = True,
        package_dirs: Sequence[str | Path] = (),
        name: str | None = None,
    ) -> RobotModel:
        """Build from the URDF XML itself (ROS's ``robot_description`` parameter), as :meth:`from_urdf` does a file.

        Meshes are resolved through ``package_dirs`` (none by default); a mesh
        that cannot be found leaves the model without visual geometry (the
        dynamics are complete; ``visual_error`` says why), as for a file.
        ``source`` is ``urdf-string:sha256:<first 16 hex digits>`` of the XML, and
        ``urdf_path`` is None (the MuJoCo plant, which reads a file, needs a path).

        Args:
            xml: the URDF document, a string containing ``<robot``.
            lock: joints to lock (``None``: its grippers, as :meth:`load`; default none).
            gravity: keep the model's gravity (True) or zero it.
            package_dirs: directories in which ``package://`` meshes are looked up.
            name: the robot's name (default: the ``name`` attribute of ``<robot>``).

        Raises:
            RobotModelError: malformed XML or URDF, a bad mass or inertia, or a joint
                that is not one-degree-of-freedom (as :meth:`from_urdf`).
        """
        if not is_urdf_xml(xml):
            raise RobotModelError("URDF string: expected the URDF XML, a string containing <robot ...>")
        try:
            root = ET.fromstring(xml)
        except ET.ParseError as exc:
            raise RobotModelError(f"malformed URDF string: {exc}") from None
        digest = hashlib.sha256(xml.encode("utf-8")).hexdigest()[:16]
        dirs = [str(d) for d in package_dirs]
        return cls._from_urdf_source(
            root, xml, "string", dirs, lock, gravity, name or root.get("name") or "urdf", f"urdf-string:sha256:{digest}"
        )

    @classmethod
    def _from_urdf_source(
        cls,
        root: ET.Element,
        urdf: str,
        where: str,
        dirs: list[str],
        lock: Sequence[str] | None,
        gravity: bool,
        name: str,
        source: str | None = None,
    ) -> RobotModel:
        """The model of a parsed URDF: ``urdf`` is a file path, or the XML when ``source`` is given."""
        from_string = source is not None
        if root.tag != "robot":
            raise RobotModelError(f"malformed URDF {where}: root element is <{root.tag}>, expected <robot>")
        _check_urdf_numbers(root, Path(where))
        with _captured_stderr() as captured:
            try:
                model = pin.buildModelFromXML(urdf) if from_string else pin.buildModelFromUrdf(urdf)
            except Exception as exc:  # pinocchio raises ValueError/RuntimeError
                detail = captured.read().strip().splitlines()
                hint = f" ({detail[0].strip()})" if detail else ""
                raise RobotModelError(f"malformed URDF {where}: {exc}{hint}") from None
            visual = collision = None
            visual_error = None
            geom = pin.buildGeomFromUrdfString if from_string else pin.buildGeomFromUrdf
            try:  # missing meshes: dynamics still usable; --record and --view say why they cannot draw it
                visual = geom(model, urdf, pin.GeometryType.VISUAL, package_dirs=dirs)
                collision = geom(model, urdf, pin.GeometryType.COLLISION, package_dirs=dirs)
            except Exception as exc:
                visual = collision = None
                visual_error = " ".join(str(exc).split()) or type(exc).__name__
        robot = cls._assemble(model, visual, collision, pin.neutral(model), lock, gravity, name, source or urdf)
        robot.mimic_joints = {  # <mimic> couplings among the controlled joints: run as independent joints
            str(j.get("name")): str(mm.get("joint"))
            for j in root.iter("joint")
            if (mm := j.find("mimic")) is not None and j.get("name") in robot.joint_names
        }
        robot.visual_error = visual_error
        return robot

    @classmethod
    def from_example_robot_data(cls, name: str, *, lock: Sequence[str] | None = (), gravity: bool = True) -> RobotModel:
        """Load ``name`` from example-robot-data (e.g. ``"ur5"``, ``"panda"``; ``lock=None``: its grippers)."""
        try:
            import example_robot_data as erd
        except ImportError:  # pragma: no cover - a dependency
            raise RobotModelError(
                "example-robot-data is not installed: pip install example-robot-data example-robot-data-loaders"
            ) from None
        with _captured_stderr():
            try:
                wrapper = _erd_robot(erd, name)
            except ValueError:
                raise RobotModelError(
                    f"unknown robot {name!r}: give a shipped name ({', '.join(SHIPPED_ROBOTS)}), "
                    "an example-robot-data name (e.g. ur5, panda) or a path to a .urdf file"
                ) from None
        q_ref = getattr(wrapper, "q0", None)
        if q_ref is None or len(q_ref) != wrapper.model.nq:
            q_ref = pin.neutral(wrapper.model)
        urdf = getattr(wrapper, "urdf", None)
        robot = cls._assemble(
            wrapper.model,
            wrapper.visual_model,
            wrapper.collision_model,
            np.asarray(q_ref, dtype=np.float64),
            lock,
            gravity,
            name,
            f"example-robot-data:{name}",
            fix_root=True,
        )
        robot.reference_states = _named_states(wrapper.model, robot.joint_names)
        posture = wrapper_posture(erd, name)
        robot.reference_named = posture is not None and posture in robot.reference_states
        robot.reference_source = (
            f"example-robot-data's reference pose q0 (the SRDF state {posture!r})"
            if robot.reference_named
            else "example-robot-data's reference pose q0 (its neutral configuration: no SRDF state)"
        )
        if name == "ur3":
            robot.load_notes.append(
                "ur3: loaded from ur3_robot.urdf (example-robot-data 5.0's loader table maps 'ur3' to the UR5 loader)"
            )
        robot.urdf_path = Path(urdf) if isinstance(urdf, str) else None
        return robot

    @classmethod
    def _assemble(
        cls,
        model: pin.Model,
        visual: Any,
        collision: Any,
        q_ref: FloatArray,
        lock: Sequence[str] | None,
        gravity: bool,
        name: str,
        source: str,
        *,
        fix_root: bool = False,
    ) -> RobotModel:
        """The model with ``lock`` locked at ``q_ref`` (and, with ``fix_root``, a free-flyer root fixed there)."""
        root_fixed = fix_root and model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"
        if lock is None:  # the grippers, unless nothing would be left to move
            found = gripper_joints(model)
            lock = found if len(found) < model.njoints - 1 - int(root_fixed) else ()
        lock = tuple(lock)
        repeated = sorted({j for j in lock if lock.count(j) > 1})
        if repeated:
            raise RobotModelError(f"joint(s) {', '.join(repeated)} named more than once in the joints to lock")
        if lock:
            names = list(model.names)
            missing = [j for j in lock if j not in names]
            if missing:
                movable = ", ".join(names[1:])
                raise RobotModelError(f"cannot lock unknown joint(s) {', '.join(missing)}; joints: {movable}")
        if root_fixed and model.names[1] in lock:
            raise RobotModelError(f"joint {model.names[1]!r} is the free-flyer root, fixed to the world anyway")
        if root_fixed and not _is_serial_chain(model, skip={1, *(model.getJointId(j) for j in lock)}):
            raise RobotModelError(
                f"robot {name!r} has a free-flyer root and its joints are not one serial chain (a legged, "
                "humanoid or mobile robot): pinadapt controls fixed-base arms; the free-flyer root is fixed to "
                "the world only for an arm (so100, so101, a flying or underwater arm)"
            )
        angles = _joint_angles(model, q_ref)  # before reduction: the locked joints' entries drop out below
        ids = [model.getJointId(j) for j in lock] + ([1] if root_fixed else [])
        if ids:
            model = model.copy()
            renamed = _unique_frame_names(model)  # buildReducedModel refuses a joint whose name a body shares
            if visual is not None and collision is not None:
                model, (visual, collision) = pin.buildReducedModel(model, [visual, collision], ids, q_ref)
            else:
                model = pin.buildReducedModel(model, ids, q_ref)
            _restore_frame_names(model, renamed)
        if not gravity:
            model.gravity = pin.Motion.Zero()
        robot = cls(model, name=name, source=source, visual_model=visual, collision_model=collision, locked=lock)
        if root_fixed:
            robot.load_notes.append(
                "the loader's free-flyer root joint is fixed to the world at its reference placement (a bolted base)"
            )
        if source.startswith("example-robot-data:"):
            robot.reference_q = np.array([angles[j] for j in robot.joint_names])
        return robot

    # ------------------------------------------------------------ description
    @property
    def m(self) -> int:
        """Number of controlled joints (= nv)."""
        return len(self._slots)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in the order of q."""
        return tuple(s.name for s in self._slots)

    @property
    def continuous(self) -> tuple[bool, ...]:
        """Per joint, in the order of q: True for a continuous joint (no position limits)."""
        return tuple(s.continuous for s in self._slots)

    @property
    def gravity(self) -> FloatArray:
        """Gravity vector of the model, m/s²."""
        return np.asarray(self.model.gravity.linear).copy()

    def describe(self) -> dict[str, Any]:
        """Plain-data description for summaries (names, limits, units)."""
        return describe_arm(self)

    # ------------------------------------------------------------ coordinates
    def pin_configuration(self, q: FloatArray) -> FloatArray:
        """Pinocchio's configuration vector (size nq) for joint angles q (m,)."""
        if not self._has_continuous:
            return q
        out = np.empty(self.model.nq)
        for i, s in enumerate(self._slots):
            if s.continuous:
                out[s.idx_q] = np.cos(q[i])
                out[s.idx_q + 1] = np.sin(q[i])
            else:
                out[s.idx_q] = q[i]
        return out

    # ------------------------------------------------------------ kinematics
    @functools.cached_property
    def tip_frame(self) -> int:
        """Id of the tip frame: the last frame of the model carried by the last joint (UR's tool0, a flange)."""
        last = self.model.njoints - 1
        ids = [i for i, f in enumerate(self.model.frames) if f.parentJoint == last]
        return ids[-1]

    @functools.cached_property
    def reach(self) -> float:
        """The arm's length [m]: the sum of the joint-to-joint offsets and the tip's offset from the last joint.

        The scale :meth:`tip_jacobian` divides the linear rows by (at least 1 mm).
        """
        offsets = [self.model.jointPlacements[j].translation for j in range(2, self.model.njoints)]
        length = sum(float(np.linalg.norm(t)) for t in offsets)
        length += float(np.linalg.norm(self.model.frames[self.tip_frame].placement.translation))
        return max(length, 1e-3)

    def tip_jacobian(self, q: ArrayLike, *, scaled: bool = True) -> FloatArray:
        """The tip frame's Jacobian at ``q``, shape (6, m): linear rows [m/rad] over angular rows [rad/rad].

        Expressed at the tip point in the world's axes (Pinocchio's LOCAL_WORLD_ALIGNED).
        With ``scaled`` the linear rows are divided by :attr:`reach`, so every entry is
        dimensionless and the singular values of arms of different sizes compare.
        """
        qa = self.pin_configuration(as_array(q, (self.m,), "q"))
        pin.computeJointJacobians(self.model, self.data, qa)
        pin.updateFramePlacements(self.model, self.data)
        J = np.asarray(
            pin.getFrameJacobian(self.model, self.data, self.tip_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        ).copy()
        if scaled:
            J[:3] /= self.reach
        return J

    # ------------------------------------------------------------ dynamics
    def forward_dynamics(self, q: FloatArray, qdot: FloatArray, tau: FloatArray) -> FloatArray:
        """q̈ = ABA(q, q̇, τ) = f(x) + B(x) τ, shape (m,) [rad/s²].

        No checks on the way in (fast path); a wrong shape or type is a
        ShapeError/PinadaptTypeError (checked after Pinocchio refused it), never a raw Pinocchio error.
        """
        try:
            return np.asarray(pin.aba(self.model, self.data, self.pin_configuration(q), qdot, tau))
        except Exception:
            raise self._input_error(q=q, qdot=qdot, tau=tau) from None

    def forward_dynamics_function(self) -> Callable[[FloatArray, FloatArray, FloatArray], FloatArray]:
        """:meth:`forward_dynamics` as a bare callable: Pinocchio's ABA bound to this model when q needs
        no conversion (no continuous joint), which saves a Python call per evaluation in simulation loops."""
        if self._has_continuous:
            return self.forward_dynamics
        return functools.partial(pin.aba, self.model, self.data)

    def f(self, q: ArrayLike, qdot: ArrayLike) -> FloatArray:
        """f(x) = ABA(q, q̇, 0), shape (m,) [rad/s²].

        Args:
            q: joint angles, shape (m,), rad.
            qdot: joint velocities, shape (m,), rad/s.
        """
        qa = as_array(q, (self.m,), "q")
        va = as_array(qdot, (self.m,), "qdot")
        return self.forward_dynamics(qa, va, self._zero)

    def B(self, q: ArrayLike) -> FloatArray:
        """B(x) = M(q)⁻¹, shape (m, m) [1/(kg·m²)], symmetric."""
        qa = as_array(q, (self.m,), "q")
        Minv = np.asarray(pin.computeMinverse(self.model, self.data, self.pin_configuration(qa)))
        return np.triu(Minv) + np.triu(Minv, 1).T

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """M(q) by CRBA, shape (m, m) [kg·m²], symmetric."""
        qa = as_array(q, (self.m,), "q")
        M = np.asarray(pin.crba(self.model, self.data, self.pin_configuration(qa)))
        return np.triu(M) + np.triu(M, 1).T

    def bias(self, q: ArrayLike, qdot: ArrayLike) -> FloatArray:
        """C(q, q̇)q̇ + g(q) = RNEA(q, q̇, 0), shape (m,) [N·m]."""
        qa = as_array(q, (self.m,), "q")
        va = as_array(qdot, (self.m,), "qdot")
        return np.asarray(pin.rnea(self.model, self.data, self.pin_configuration(qa), va, self._zero))

    def inverse_dynamics(self, q: FloatArray, qdot: FloatArray, qddot: FloatArray) -> FloatArray:
        """τ = RNEA(q, q̇, q̈), shape (m,) [N·m]. No checks on the way in (fast path; errors as forward_dynamics)."""
        try:
            return np.asarray(pin.rnea(self.model, self.data, self.pin_configuration(q), qdot, qddot))
        except Exception:
            raise self._input_error(q=q, qdot=qdot, qddot=qddot) from None

    def _input_error(self, **arrays: Any) -> Exception:
        """The PinadaptError for arguments Pinocchio refused: the first of wrong type or shape."""
        for name, value in arrays.items():
            try:
                as_array(value, (self.m,), name, finite=False)
            except PinadaptError as exc:
                return exc
        return RobotModelError(f"Pinocchio refused the arguments {', '.join(arrays)} of shape ({self.m},)")


def _is_serial_chain(model: pin.Model, *, skip: set[int]) -> bool:
    """True when the joints of ``model`` but ``skip`` form one chain, each the child of the one before."""
    previous: int | None = None
    for jid in range(1, model.njoints):
        if jid in skip:
            continue
        parent = int(model.parents[jid])
        while parent in skip:  # a skipped joint between two kept ones (the free-flyer root) is transparent
            parent = int(model.parents[parent])
        if parent != (0 if previous is None else previous):
            return False
        previous = jid
    return previous is not None


def _erd_robot(erd: Any, name: str) -> Any:
    """example-robot-data's RobotWrapper of ``name`` (ValueError: unknown name).

    ``ur3`` is loaded with the UR3 loader: example-robot-data 5.0's table maps it
    to the UR5 loader (ur5_robot.urdf), so ``load("ur3")`` would give a UR5.
    """
    loaders = getattr(erd, "robots_loader", None)
    table = getattr(loaders, "ROBOTS", {})
    ur3, ur5 = getattr(loaders, "UR3Loader", None), getattr(loaders, "UR5Loader", None)
    if name == "ur3" and ur3 is not None and table.get("ur3") is ur5:
        return ur3().robot
    return erd.load(name)


def wrapper_posture(erd: Any, name: str) -> str | None:
    """The SRDF state example-robot-data's loader of ``name`` takes as its ``q0`` (None: neutral, no SRDF)."""
    table = getattr(getattr(erd, "robots_loader", None), "ROBOTS", {})
    loader = table.get(name)
    if loader is None or not getattr(loader, "srdf_filename", ""):
        return None
    posture = getattr(loader, "ref_posture", None)
    return str(posture) if posture else None


def _named_states(model: pin.Model, joint_names: Sequence[str]) -> dict[str, FloatArray]:
    """The SRDF states example-robot-data loaded into ``model.referenceConfigurations``, as joint angles."""
    out: dict[str, FloatArray] = {}
    for item in model.referenceConfigurations:
        q = np.asarray(item.data(), dtype=np.float64)
        if q.shape != (model.nq,):
            continue
        angles = _joint_angles(model, q)
        if all(j in angles for j in joint_names):
            out[str(item.key())] = np.array([angles[j] for j in joint_names])
    return out


_RENAMED = "\x00pinadapt-renamed:"


def _unique_frame_names(model: pin.Model) -> dict[str, str]:
    """Give every frame that shares its name with another frame a unique temporary name (in place).

    Pinocchio's buildReducedModel looks frames up by name and refuses a name
    that several frames share (so100: the body ``gripper`` and its joint
    ``gripper``); joint frames keep their names, the others are renamed.
    Returns temporary name -> original name, for :func:`_restore_frame_names`.
    """
    counts: dict[str, int] = {}
    for frame in model.frames:
        counts[frame.name] = counts.get(frame.name, 0) + 1
    renamed: dict[str, str] = {}
    for i, frame in enumerate(model.frames):
        if counts[frame.name] > 1 and frame.type != pin.FrameType.JOINT:
            tmp = f"{frame.name}{_RENAMED}{i}"
            renamed[tmp] = frame.name
            frame.name = tmp
            model.frames[i] = frame
    return renamed


def _restore_frame_names(model: pin.Model, renamed: dict[str, str]) -> None:
    """Undo :func:`_unique_frame_names` on the (reduced) model, in place."""
    for i, frame in enumerate(model.frames):
        if frame.name in renamed:
            frame.name = renamed[frame.name]
            model.frames[i] = frame


def _joint_angles(model: pin.Model, q: FloatArray) -> dict[str, float]:
    """Joint name -> angle [rad] (or displacement) of the one-degree-of-freedom joints in configuration q."""
    out = {}
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq == 1:
            out[model.names[jid]] = float(q[joint.idx_q])
        elif joint.nq == 2 and joint.nv == 1:  # continuous: (cos θ, sin θ)
            out[model.names[jid]] = float(np.arctan2(q[joint.idx_q + 1], q[joint.idx_q]))
    return out


@contextlib.contextmanager
def _captured_stderr() -> Iterator[Any]:
    """Capture the C-level stderr (urdfdom prints parse errors there)."""
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+") as tmp:
        try:
            os.dup2(tmp.fileno(), 2)
            yield _Reader(tmp)
        finally:
            os.dup2(saved, 2)
            os.close(saved)


class _Reader:
    def __init__(self, handle: Any) -> None:
        self._handle = handle

    def read(self) -> str:
        self._handle.flush()
        self._handle.seek(0)
        return str(self._handle.read())


def _check_urdf_numbers(root: ET.Element, path: Path) -> None:
    """Every <mass> and <inertia> value of the URDF is a finite number, masses >= 0 (before Pinocchio reads it)."""
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"URDF {path}: link {link.get('name')!r}"
        mass = inertial.find("mass")
        items = [("mass", mass.get("value") if mass is not None else None)]
        inertia = inertial.find("inertia")
        if inertia is not None:
            items += [(k, inertia.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")]
        for key, text in items:
            if text is None:
                continue
            try:
                value = float(text)
            except ValueError:
                raise RobotModelError(f"{where}: {key} = {text!r} is not a number") from None
            if not math.isfinite(value):
                raise RobotModelError(f"{where}: {key} = {text!r} is not finite")
            if key == "mass" and value < 0.0:
                raise RobotModelError(f"{where}: mass = {value:g} kg is negative; expected >= 0")


def _check_inertias(model: pin.Model, name: str) -> None:
    """Every body's mass >= 0 and inertia physical; M(q) at the neutral pose finite and positive definite.

    A body's rotational inertia about its centre of mass must be symmetric
    positive semi-definite with principal moments that satisfy the triangle
    inequality (I_1 + I_2 >= I_3); a joint that moves no mass at all makes
    M(q) singular, and B = M⁻¹ of class (3) does not exist.
    """
    for jid in range(1, model.njoints):
        inertia = model.inertias[jid]
        joint = model.names[jid]
        mass = float(inertia.mass)
        I = np.asarray(inertia.inertia, dtype=np.float64)
        if not (math.isfinite(mass) and np.isfinite(I).all()):
            raise RobotModelError(f"robot {name!r}: the body of joint {joint!r} has a non-finite mass or inertia")
        if mass < 0.0:
            raise RobotModelError(f"robot {name!r}: the body of joint {joint!r} has mass {mass:g} kg; expected >= 0")
        moments = np.linalg.eigvalsh(0.5 * (I + I.T))
        tol = 1e-9 * max(1.0, float(np.abs(moments).max()))
        if moments[0] < -tol or moments[0] + moments[1] < moments[2] - tol:
            raise RobotModelError(
                f"robot {name!r}: the body of joint {joint!r} has principal moments of inertia "
                f"{np.round(moments, 9).tolist()} kg·m², not physical (each >= 0, I_1 + I_2 >= I_3)"
            )
    data = model.createData()
    M = np.asarray(pin.crba(model, data, pin.neutral(model)), dtype=np.float64)
    M = 0.5 * (M + M.T)
    eig = np.linalg.eigvalsh(M) if np.isfinite(M).all() else np.array([math.nan])
    if not (np.isfinite(eig).all() and eig[0] > 1e-12 * max(1.0, float(eig[-1]))):
        raise RobotModelError(
            f"robot {name!r}: the inertia matrix M(q) at the neutral pose is singular or not finite (smallest "
            f"eigenvalue {float(eig[0]):.3g}): some joint moves no mass and inertia, so B(x) = M⁻¹ does not exist"
        )
