"""3D view of a run in meshcat: live in a browser, or recorded into one standalone HTML file.

* :func:`view_live` (``pinadapt run --view``): a meshcat server on 127.0.0.1,
  the run played at wall-clock speed once a browser has the page open.
* :func:`record_html` (``pinadapt run --record FILE.html``): one HTML page
  with meshcat's viewer, the scene and the whole run as a meshcat Animation
  inlined (``static_html``); it plays offline in any browser, and making it
  needs no display.

The scene is :class:`~pinadapt.viz.meshcat_scene.MeshcatScene`: the arm, a
translucent ghost at q_d(t) and the desired end-effector path.

Frame rate (a choice of pinadapt): 60 fps for runs up to 10 s, 30 fps for
longer ones (the page grows with the frame count). Frames sit at
t_k = t_0 + k/fps, with q and q_d linearly interpolated from the run's samples
(1 ms apart in continuous mode): a 2 s run has 121 frames.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._atomic import atomic_write_text
from pinadapt._validate import as_array
from pinadapt.errors import ShapeError, ViewerError
from pinadapt.plant.robot import RobotModel
from pinadapt.viz.meshcat_scene import Frames, MeshcatScene
from pinadapt.viz.meshcat_server import LocalMeshcatServer

FloatArray = NDArray[np.float64]


def frame_rate(duration_s: float) -> float:
    """Frames per second for a run of ``duration_s`` seconds: 60 up to 10 s, else 30."""
    return 60.0 if duration_s <= 10.0 else 30.0


def resample(t: ArrayLike, q: ArrayLike, q_d: ArrayLike | None = None, *, fps: float | None = None) -> Frames:
    """Resample a motion at ``fps`` (default :func:`frame_rate` of its duration).

    Args:
        t: sample times, shape (N,), s, increasing, N >= 2.
        q: joint positions, shape (N, m), rad.
        q_d: desired joint positions, shape (N, m), rad, or None.
        fps: frames per second, in [1, 240].
    """
    ta = np.asarray(t, dtype=np.float64)
    if ta.ndim != 1 or ta.size < 2:
        raise ViewerError(f"t: expected shape (N,) with N >= 2 samples, got {tuple(ta.shape)}")
    ta = as_array(ta, ta.shape, "t")
    if not np.all(np.diff(ta) > 0):
        raise ViewerError(f"t: sample times must be strictly increasing, got a step of {float(np.diff(ta).min()):g} s")
    qa = np.asarray(q, dtype=np.float64)
    if qa.ndim != 2:
        raise ShapeError("q", tuple(qa.shape), (ta.size, -1))
    qa = as_array(qa, (ta.size, qa.shape[1]), "q")
    qda = None if q_d is None else as_array(q_d, qa.shape, "q_d")
    duration = float(ta[-1] - ta[0])
    rate = frame_rate(duration) if fps is None else float(fps)
    if not (math.isfinite(rate) and 1.0 <= rate <= 240.0):
        raise ViewerError(f"fps = {fps!r} must be in [1, 240]")
    n = math.floor(duration * rate + 1e-9) + 1
    tf = ta[0] + np.arange(n) / rate

    def interp(x: FloatArray) -> FloatArray:
        return np.column_stack([np.interp(tf, ta, x[:, j]) for j in range(x.shape[1])])

    return Frames(rate, tf, interp(qa), None if qda is None else interp(qda))


@dataclass(frozen=True)
class Recording:
    """A standalone HTML recording (viewer, scene and animation inlined; no network needed).

    Attributes:
        html: the page.
        fps: frames per second of the animation.
        frames: number of animation frames.
        duration_s: length of the animation, s.
    """

    html: str
    fps: float
    frames: int
    duration_s: float

    @property
    def size_bytes(self) -> int:
        """Size of the page in UTF-8, bytes."""
        return len(self.html.encode("utf-8"))

    def save(self, path: str | Path) -> Path:
        """Write the page to ``path`` under a temporary name, renamed when complete."""
        return atomic_write_text(path, self.html)  # a unique temporary name, no symlink followed


def record_html(
    robot: RobotModel, *, t: ArrayLike, q: ArrayLike, q_d: ArrayLike | None = None, fps: float | None = None
) -> Recording:
    """Record a motion as one standalone HTML page (meshcat's Animation and static_html).

    Needs no display: a meshcat server runs on 127.0.0.1 for the time it takes
    to build the page and is stopped afterwards. Open the page in any browser;
    the animation plays once on load and replays from its Animations panel.

    Args:
        robot: the arm (its visual geometry is drawn).
        t: sample times, shape (N,), s.
        q: measured joint positions, shape (N, m), rad.
        q_d: desired joint positions, shape (N, m), rad (drawn as a ghost and a
            path), or None.
        fps: frames per second; default :func:`frame_rate`.
    """
    frames = resample(t, q, q_d, fps=fps)
    with LocalMeshcatServer() as server:
        vis = server.visualizer()
        scene = MeshcatScene(vis, robot, frames)
        scene.show(0)
        scene.set_animation(play=True)
        html = vis.static_html()
    return Recording(html, frames.fps, frames.count, float(frames.t[-1] - frames.t[0]))


def view_live(
    robot: RobotModel,
    *,
    t: ArrayLike,
    q: ArrayLike,
    q_d: ArrayLike | None = None,
    fps: float | None = None,
    wait_timeout: float | None = None,
    hold: Callable[[], None] | None = None,
    log: Callable[[str], None] = print,
) -> None:
    """Play a motion in real time in meshcat (server on 127.0.0.1), then keep it for replay.

    Steps: start the server and load the scene; print the URL and wait for a
    browser to open it (up to ``wait_timeout`` s; None waits until Ctrl-C);
    play the frames at wall-clock speed; put the animation in the viewer's
    Animations panel; call ``hold()`` (default: wait for Enter, or return at
    once when stdin is closed); stop the server. Ctrl-C during the wait for a
    browser skips the wait (the run plays); Ctrl-C after it closes the viewer
    and returns. When no browser opens the page within ``wait_timeout``, the
    viewer closes without playing (nobody would see it).

    Args:
        robot, t, q, q_d, fps: as :func:`record_html`.
        wait_timeout: seconds to wait for a browser, or None (until one opens it or Ctrl-C).
        hold: called after playback, before the server stops.
        log: where the URL and progress lines go.
    """
    frames = resample(t, q, q_d, fps=fps)
    try:
        with LocalMeshcatServer() as server:
            vis = server.visualizer()
            scene = MeshcatScene(vis, robot, frames)
            scene.show(0)
            log(f"meshcat viewer: open {server.web_url} in a browser (Ctrl-C to close)")
            try:
                opened = server.wait_for_browser(vis, timeout=wait_timeout)
            except KeyboardInterrupt:  # Ctrl-C skips the wait (README): play now
                log("meshcat viewer: wait for a browser skipped (Ctrl-C); playing")
                opened = True
            if not opened:
                log(f"meshcat viewer: no browser opened the page within {wait_timeout:g} s (--view-timeout); closing")
                return
            start = time.perf_counter()
            for k in range(frames.count):
                delay = start + k / frames.fps - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                scene.show(k)
            scene.set_animation(play=False)
            log(f"meshcat viewer: played {frames.count} frames at {frames.fps:g} fps; replay from its Animations panel")
            if hold is not None:
                hold()
            else:
                log("meshcat viewer: press Enter to close it")
                with contextlib.suppress(EOFError):  # stdin closed: close at once
                    input()
    except KeyboardInterrupt:
        pass
    finally:
        log("meshcat viewer: closed")
