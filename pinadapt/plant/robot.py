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
                ``"ur5"`` or ``"panda"``, or a path to a ``.urdf`` file.
            lock: joint names to lock at their reference position; ``None``
                locks every gripper/finger joint (:func:`gripper_joints`: Panda's two
                finger joints, Z1's jointGripper); ``()`` locks none.
            gravity: keep the model's gravity (True) or zero it.

        Raises:
            RobotModelError: unknown name, missing or malformed file, unknown
                joint to lock, or a joint that is not one-degree-of-freedom.
        """
        text = str(spec)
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
        if root.tag != "robot":
            raise RobotModelError(f"malformed URDF {p}: root element is <{root.tag}>, expected <robot>")
        _check_urdf_numbers(root, p)
        dirs = [str(d) for d in package_dirs] or [str(p.parent)]
        with _captured_stderr() as captured:
            try:
                model = pin.buildModelFromUrdf(str(p))
            except Exception as exc:  # pinocchio raises ValueError/RuntimeError
                detail = captured.read().strip().splitlines()
                hint = f" ({detail[0].strip()})" if detail else ""
                raise RobotModelError(f"malformed URDF {p}: {exc}{hint}") from None
            visual = collision = None
            visual_error = None
            try:  # missing meshes: dynamics still usable; --record and --view say why they cannot draw it
                visual = pin.buildGeomFromUrdf(model, str(p), pin.GeometryType.VISUAL, package_dirs=dirs)
                collision = pin.buildGeomFromUrdf(model, str(p), pin.GeometryType.COLLISION, package_dirs=dirs)
            except Exception as exc:
                visual = collision = None
                visual_error = " ".join(str(exc).split()) or type(exc).__name__
        robot = cls._assemble(
            model, visual, collision, pin.neutral(model), lock, gravity, name or root.get("name") or p.stem, str(p)
        )
        robot.urdf_path = p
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
                wrapper = erd.load(name)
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
    ) -> RobotModel:
        if lock is None:  # the grippers, unless nothing would be left to move
            found = gripper_joints(model)
            lock = found if len(found) < model.njoints - 1 else ()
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
        angles = _joint_angles(model, q_ref)  # before reduction: the locked joints' entries drop out below
        if lock:
            ids = [model.getJointId(j) for j in lock]
            if visual is not None and collision is not None:
                model, (visual, collision) = pin.buildReducedModel(model, [visual, collision], ids, q_ref)
            else:
                model = pin.buildReducedModel(model, ids, q_ref)
        if not gravity:
            model.gravity = pin.Motion.Zero()
        robot = cls(model, name=name, source=source, visual_model=visual, collision_model=collision, locked=lock)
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
