"""The meshcat scene of a run: the arm, its desired-motion ghost, the desired path, camera and animation.

Under ``/meshcat/pinadapt``:

* ``arm``: the robot's visual geometry at the measured q(t);
* ``desired``: a translucent green ghost at q_d(t): the collision geometry
  when the robot has one (UR5: 0.27 MB of STL against 6.7 MB of visual
  COLLADA), else the visual geometry;
* ``desired_path``: the end effector's desired path over the run, a green line.

Geometry loading is Pinocchio's (``pinocchio.visualize.MeshcatVisualizer``).
This module imports meshcat and Pinocchio only inside its functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.errors import ShapeError, ViewerError
from pinadapt.plant.robot import RobotModel

FloatArray = NDArray[np.float64]

#: RGBA of the ghost arm at q_d(t), and RGB (hex) of the desired end-effector path.
GHOST_RGBA = (0.05, 0.8, 0.2, 0.4)
PATH_COLOR = 0x0B8A2E
#: Vertical field of view of meshcat's default camera [deg].
CAMERA_FOV_DEG = 75.0
#: Camera azimuth from +x [deg], and elevation [deg] for a motion that stays near one
#: horizontal plane (the paper's arm: seen from above) or not (a 6-joint arm).
CAMERA_AZIMUTH_DEG = -40.0
CAMERA_ELEVATION_DEG = {"planar": 60.0, "spatial": 30.0}
#: The scene node that carries the animation (see :class:`_TrailingSetAnimation`).
ANIMATION_NODE = "/pinadapt_animation"


@dataclass(frozen=True)
class Frames:
    """A motion sampled at a frame rate.

    Attributes:
        fps: frames per second.
        t: frame times, shape (n,), s.
        q: measured joint positions per frame, shape (n, m), rad.
        q_d: desired joint positions per frame, shape (n, m), rad, or None.
    """

    fps: float
    t: FloatArray
    q: FloatArray
    q_d: FloatArray | None

    @property
    def count(self) -> int:
        """Number of frames n."""
        return int(self.t.size)


class MeshcatScene:
    """The arm, its ghost and the desired end-effector path, loaded into a ``meshcat.Visualizer``.

    Args:
        vis: a connected ``meshcat.Visualizer``.
        robot: the arm; its visual geometry is drawn.
        frames: the motion; the ghost and the path are drawn when it has q_d.
    """

    def __init__(self, vis: Any, robot: RobotModel, frames: Frames) -> None:
        import meshcat
        from pinocchio.visualize import MeshcatVisualizer

        if robot.visual_model is None:
            why = getattr(robot, "visual_error", None)
            raise ViewerError(f"robot {robot.name!r} has no visual geometry to draw" + (f": {why}" if why else ""))
        if frames.q.shape[1] != robot.m:
            raise ShapeError("q", tuple(frames.q.shape), (frames.count, robot.m))
        self.vis = vis
        self.robot = robot
        self.frames = frames
        self.root = vis["pinadapt"]
        self.arm = MeshcatVisualizer(robot.model, None, robot.visual_model)
        self.arm.initViewer(viewer=self.root)
        self.arm.loadViewerModel(rootNodeName="arm")
        self.arm.setBackgroundColor("gray")  # light: dark meshes and the green ghost stand out
        self.ghost = None
        if frames.q_d is not None:
            self.ghost = MeshcatVisualizer(robot.model, None, _ghost_geometry(robot))
            self.ghost.initViewer(viewer=meshcat.Visualizer.view_into(_GhostWindow(vis.window), self.root.path))
            self.ghost.loadViewerModel(rootNodeName="desired")
            self._draw_path(frames.q_d)
        self._place_camera()

    def show(self, k: int) -> None:
        """Place the arm (and the ghost) at frame k."""
        self.arm.display(self.robot.pin_configuration(self.frames.q[k]))
        if self.ghost is not None and self.frames.q_d is not None:
            self.ghost.display(self.robot.pin_configuration(self.frames.q_d[k]))

    def set_animation(self, *, play: bool) -> None:
        """Send every frame as one meshcat Animation (played at once when ``play``)."""
        from meshcat.animation import Animation

        anim = Animation(default_framerate=self.frames.fps)
        viewers = [(v, v.viewer) for v in (self.arm, self.ghost) if v is not None]
        try:
            for k in range(self.frames.count):
                with anim.at_frame(self.root, k) as frame:
                    for v, _ in viewers:
                        v.viewer = frame  # Pinocchio's display() now writes keyframes
                    self.show(k)
        finally:
            for v, live in viewers:
                v.viewer = live
        self.vis.window.send(_TrailingSetAnimation(anim, play=play))

    def _points(self, qs: FloatArray) -> FloatArray:
        """Joint origins and the end effector per frame, shape (n, njoints, 3), m (last: end effector)."""
        import pinocchio as pin

        model = self.robot.model
        data = model.createData()
        ee = end_effector_frame(self.robot)
        out = np.empty((qs.shape[0], model.njoints, 3))
        for k, q in enumerate(qs):
            pin.framesForwardKinematics(model, data, self.robot.pin_configuration(q))
            for j in range(1, model.njoints):
                out[k, j - 1] = data.oMi[j].translation
            out[k, -1] = data.oMf[ee].translation
        return out

    def _draw_path(self, q_d: FloatArray) -> None:
        import meshcat.geometry as mg

        ee_path = self._points(q_d)[:, -1, :].T.astype(np.float32)  # shape (3, n), m
        self.root["desired_path"].set_object(
            mg.Line(mg.PointsGeometry(ee_path), mg.LineBasicMaterial(color=PATH_COLOR, linewidth=2))
        )

    def _place_camera(self) -> None:
        """Centre the motion on meshcat's orbit point (the origin) and back the camera off to see it all.

        The arm and meshcat's axes move by -(c_x, c_y, 0), c the centre of the
        motion's bounding box; the grid stays at z = 0.
        """
        import meshcat.transformations as tf

        qs = self.frames.q if self.frames.q_d is None else np.vstack([self.frames.q, self.frames.q_d])
        pts = self._points(qs)
        centre = (pts.min(axis=(0, 1)) + pts.max(axis=(0, 1))) / 2.0
        shift = np.array([-centre[0], -centre[1], 0.0])
        for node in (self.root, self.vis["/Axes"]):
            node.set_transform(tf.translation_matrix(shift))
        pts = pts + shift
        reach = max(float(np.linalg.norm(pts, axis=-1).max()), 0.2) * 1.1 + 0.05  # m, with the links' width
        distance = reach / math.sin(math.radians(CAMERA_FOV_DEG) / 2.0)  # the sphere of radius reach fits
        planar = float(np.ptp(pts[..., 2])) < 0.2 * reach
        el = math.radians(CAMERA_ELEVATION_DEG["planar" if planar else "spatial"])
        az = math.radians(CAMERA_AZIMUTH_DEG)
        horizontal = distance * math.cos(el)
        x, y, z = horizontal * math.cos(az), horizontal * math.sin(az), distance * math.sin(el)
        # the camera sits in meshcat's y-up frame "rotated": (x, y, z)_world -> (x, z, -y)
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])


class _TrailingSetAnimation:
    """meshcat's ``set_animation`` command, stored by the server on a node created last.

    The server stores ``set_animation`` at the scene's root, and
    ``static_html`` writes the root's commands first: the page would bind the
    animation to placeholder nodes that the objects then replace. On a node
    created after every object, the command comes after them in the page.
    """

    def __init__(self, animation: Any, *, play: bool) -> None:
        self.animation = animation
        self.play = play

    def lower(self) -> dict[str, Any]:
        from meshcat.commands import SetAnimation

        data: dict[str, Any] = SetAnimation(self.animation, play=self.play, repetitions=1).lower()
        data["path"] = ANIMATION_NODE
        return data


class _GhostWindow:
    """A meshcat window that gives every mesh it sends the ghost's material.

    Pinocchio builds a Phong material from the geometry's colour; some meshes
    (UR5's collision STL files) carry zero normals, which any lit material
    renders black. The ghost's material is unlit: a flat translucent colour.
    """

    def __init__(self, window: Any) -> None:
        import meshcat.geometry as mg

        r, g, b, a = GHOST_RGBA
        self._window = window
        self._mesh_type = mg.Mesh
        self._material = mg.MeshBasicMaterial(color=_hex(r, g, b), opacity=a, transparent=True)

    def send(self, command: Any) -> Any:
        target = getattr(command, "object", command)  # SetObject wraps a Mesh; a DaeMeshGeometry comes bare
        if isinstance(target, self._mesh_type) or type(target).__name__ == "DaeMeshGeometry":
            target.material = self._material
        return self._window.send(command)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._window, name)


def _hex(r: float, g: float, b: float) -> int:
    return (int(r * 255) << 16) + (int(g * 255) << 8) + int(b * 255)


def _ghost_geometry(robot: RobotModel) -> Any:
    source = robot.collision_model
    return robot.visual_model if source is None or source.ngeoms == 0 else source


def end_effector_frame(robot: RobotModel) -> int:
    """Id of the end-effector frame: the last frame attached to the last joint (UR5: tool0)."""
    model = robot.model
    last = model.njoints - 1
    ids = [i for i, f in enumerate(model.frames) if f.parentJoint == last]
    return ids[-1] if ids else int(model.getFrameId(model.names[last]))
