"""Shared fixtures: the closed-form two-link arm of (86) as plain numpy."""

from __future__ import annotations

import os
import signal
import threading

import numpy as np
import pytest

#: Budget of one test [s of CPU time of the test process]; ``@pytest.mark.wall(S)`` sets another,
#: PINADAPT_TEST_WALL_S overrides the default. A broken law shows up as a stiff or diverging closed
#: loop: this makes it a failure within the budget, not a suite that runs for hours. CPU time, not
#: wall time: on a loaded machine (other jobs on the same cores) a test gets less of each second,
#: and a wall-time budget would fail tests that are merely waiting for a core. A test blocked on
#: something that never comes uses no CPU: a wall-time backstop of WALL_BACKSTOP_FACTOR × the
#: budget ends it too.
TEST_WALL_S = float(os.environ.get("PINADAPT_TEST_WALL_S", "300"))
WALL_BACKSTOP_FACTOR = float(os.environ.get("PINADAPT_TEST_WALL_FACTOR", "4"))


def pytest_configure(config):
    config.addinivalue_line("markers", "wall(seconds): CPU-time budget of this test (default TEST_WALL_S)")


@pytest.fixture(autouse=True)
def _wall_time_budget(request):
    """Fail a test past its CPU-time budget (SIGPROF), or blocked past the wall backstop (SIGALRM)."""
    marker = request.node.get_closest_marker("wall")
    budget = float(marker.args[0]) if marker else TEST_WALL_S
    if not hasattr(signal, "setitimer") or threading.current_thread() is not threading.main_thread():
        yield
        return
    backstop = WALL_BACKSTOP_FACTOR * budget

    def cpu_expired(signum, frame):
        pytest.fail(f"{request.node.nodeid} ran past its CPU-time budget of {budget:g} s", pytrace=False)

    def wall_expired(signum, frame):
        pytest.fail(
            f"{request.node.nodeid} ran past its wall-time backstop of {backstop:g} s "
            f"({WALL_BACKSTOP_FACTOR:g} × its CPU-time budget of {budget:g} s): blocked?",
            pytrace=False,
        )

    previous = signal.signal(signal.SIGPROF, cpu_expired), signal.signal(signal.SIGALRM, wall_expired)
    signal.setitimer(signal.ITIMER_PROF, budget)
    signal.setitimer(signal.ITIMER_REAL, backstop)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0.0)
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGPROF, previous[0])
        signal.signal(signal.SIGALRM, previous[1])


I1, M1, LC1, IE, ME, LCE, L1, DE = 0.12, 1.0, 0.5, 0.25, 2.0, 0.6, 1.0, np.radians(30.0)
A1 = I1 + M1 * LC1**2 + IE + ME * LCE**2 + ME * L1**2
A2 = IE + ME * LCE**2
A3 = ME * L1 * LCE * np.cos(DE)
A4 = ME * L1 * LCE * np.sin(DE)


def closed_form_H(q: np.ndarray) -> np.ndarray:
    """H(q) of (86)."""
    c, s = np.cos(q[1]), np.sin(q[1])
    h12 = A2 + A3 * c + A4 * s
    return np.array([[A1 + 2 * A3 * c + 2 * A4 * s, h12], [h12, A2]])


def closed_form_Cqdot(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, q̇) q̇ of (86)."""
    h = A3 * np.sin(q[1]) - A4 * np.cos(q[1])
    C = np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])
    return C @ qd


@pytest.fixture(scope="session")
def closed_form_plant():
    """The two-link arm (89) as a CallablePlant: q̈ = -H⁻¹Cq̇ + H⁻¹τ."""
    from pinadapt.plant.base import CallablePlant

    def f(q, qd):
        return -np.linalg.solve(closed_form_H(q), closed_form_Cqdot(q, qd))

    def B(q, qd):
        return np.linalg.inv(closed_form_H(q))

    return CallablePlant(f, B, 2)


@pytest.fixture(scope="session")
def two_link():
    from pinadapt.plant.robot import RobotModel

    return RobotModel.load("two_link")


# ---------------------------------------------------------------- headless browser
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",  # software WebGL: Chromium no longer falls back to it silently
    "--disable-background-networking",
    "--no-first-run",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--mute-audio",
)


@pytest.fixture(scope="session")
def chromium():
    """Path of Debian's chromium; skips only when it is absent AND PINADAPT_REQUIRE_BROWSER is unset."""
    import os
    import shutil

    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        if os.environ.get("PINADAPT_REQUIRE_BROWSER"):
            pytest.fail("PINADAPT_REQUIRE_BROWSER is set but chromium is not installed (apt-get install chromium)")
        pytest.skip("chromium not installed (apt-get install chromium); set PINADAPT_REQUIRE_BROWSER=1 to fail instead")
    return path


@pytest.fixture
def screenshot(chromium, tmp_path_factory):
    """shot(url, virtual_ms=, timeout_ms=) -> RGB array (H, W, 3) in 0..255: headless chromium, fresh profile."""
    import subprocess

    from matplotlib.image import imread

    def shot(url: str, *, virtual_ms: int | None = None, timeout_ms: int | None = None) -> np.ndarray:
        work = tmp_path_factory.mktemp("chromium")
        png = work / "shot.png"
        args = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={work / 'profile'}", "--window-size=800,600"]
        args.append(f"--screenshot={png}")
        if virtual_ms is not None:
            args.append(f"--virtual-time-budget={virtual_ms}")
        if timeout_ms is not None:
            args.append(f"--timeout={timeout_ms}")
        proc = subprocess.run([*args, url], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0 and png.exists(), proc.stderr[-2000:]
        return np.rint(imread(png)[..., :3] * 255).astype(int)

    return shot
