"""Viewing and recording runs in meshcat: the HTML recording in a real headless browser, the live view.

The browser tests need Debian's chromium; they skip only when it is absent and
PINADAPT_REQUIRE_BROWSER is unset (CI sets it).
"""

from __future__ import annotations

import base64
import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pinadapt.cli import main
from pinadapt.viz.viewer import Recording, frame_rate, resample

COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def coloured_pixels(image: np.ndarray, threshold: int = 60) -> int:
    """Pixels whose channels differ by more than ``threshold``: the arm, its ghost and the path.

    The viewer's background gradient and grid are grey (equal channels). At
    800x600, measured: a blank page 0; the paper's scene without the arm (axes
    and path only) 963; with the arm and its ghost about 5000.
    """
    return int(((image.max(axis=-1) - image.min(axis=-1)) > threshold).sum())


def page_commands(html: str) -> list[dict]:
    """The meshcat commands inlined in a static page, in page order."""
    import umsgpack  # meshcat's dependency

    return [umsgpack.unpackb(base64.b64decode(b64)) for b64 in COMMAND.findall(html)]


def children(pid: int) -> set[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    out = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.add(int(entry.name))
    return out


def listening_addresses(pid: int) -> list[str]:
    """Local 'ip:port' of every listening TCP socket (IPv4 and IPv6) that process ``pid`` holds."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        target = os.readlink(fd)
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for table in ("tcp", "tcp6"):
        for line in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] == "0A" and cols[9] in inodes:  # 0A: LISTEN
                ip_hex, port_hex = cols[1].split(":")
                if table == "tcp":
                    ip = ".".join(str(int(ip_hex[i : i + 2], 16)) for i in (6, 4, 2, 0))
                else:
                    ip = "ipv6:" + ip_hex
                out.append(f"{ip}:{int(port_hex, 16)}")
    return out


# --------------------------------------------------------------------------- recording
def test_recording_of_a_2s_run_plays_in_headless_chromium(tmp_path, capsys, screenshot):
    page = tmp_path / "run.html"
    before = children(os.getpid())
    argv = ["run", "--no-figures", "--t-final", "2", "--window", "1.8", "2", "--bound", "3"]  # a 2 s recording
    code = main([*argv, "--record", str(page), "--out", str(tmp_path / "out")])
    assert code == 0
    assert f"recorded {page}: 121 frames at 60 fps over 2 s" in capsys.readouterr().out
    assert children(os.getpid()) == before  # the meshcat server is gone
    assert not list(tmp_path.glob("*.part"))

    html = page.read_text()
    assert page.stat().st_size < 2_000_000
    assert "<script src" not in html and "<link" not in html  # viewer inlined: nothing to fetch
    assert set(re.findall(r"https?://[\w./-]+", html)) <= {"http://www.w3.org/1999/xhtml"}  # an XML namespace
    commands = page_commands(html)
    assert commands[-1]["type"] == "set_animation"  # after every object it moves
    clips = commands[-1]["animations"]
    visuals = [c["path"] for c in commands if c["type"] == "set_object" and "/visuals/" in c["path"]]
    assert sorted(c["path"] for c in clips) == sorted(visuals)  # arm and ghost: 6 + 6 bodies
    assert len(clips) == 12
    for clip in clips:
        assert clip["clip"]["fps"] == 60
        for track in clip["clip"]["tracks"]:
            assert len(track["keys"]) == 121  # 2 s at 60 fps, both ends included
            assert track["keys"][-1]["time"] == 120

    early = screenshot(page.as_uri(), virtual_ms=300)
    late = screenshot(page.as_uri(), virtual_ms=800)  # half a period of q_d later: the arm is elsewhere
    drawn = coloured_pixels(early), coloured_pixels(late)
    assert min(drawn) > 2500, drawn  # the arm is drawn
    moved = int((np.abs(early - late).sum(axis=-1) > 30).sum())
    assert moved > 3000, moved  # and it moves


def test_recording_save_is_atomic(tmp_path):
    rec = Recording("<html></html>", 60.0, 2, 1 / 60)
    assert rec.save(tmp_path / "a.html").read_text() == "<html></html>"
    with pytest.raises(OSError):
        rec.save(tmp_path / "missing" / "b.html")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a.html"]


@pytest.mark.parametrize(
    "name,needle",
    [
        ("run.txt", "ending in .html"),
        ("adir.html", "got the directory"),
        ("afile/run.html", "is a file"),
    ],
)
def test_record_bad_path_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, name, needle):
    (tmp_path / "adir.html").mkdir()
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "out"
    assert main(["run", "--record", str(tmp_path / name), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and err.startswith("pinadapt: error:") and len(err.splitlines()) == 1
    assert not out.exists() and not list(tmp_path.rglob("*.part"))


def test_missing_meshcat_fails_before_the_run_with_an_install_hint(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "meshcat", None)  # import meshcat -> ImportError
    assert main(["run", "--view", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "pip install meshcat" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_cli_imports_no_meshcat():
    code = "import sys, pinadapt.cli.main, pinadapt.cli.run; print(sorted(m for m in sys.modules if 'meshcat' in m))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


# --------------------------------------------------------------------------- frames
def test_frame_rate_follows_the_run_and_frames_interpolate():
    assert frame_rate(2.0) == 60.0 and frame_rate(30.0) == 30.0
    t = np.linspace(0.0, 2.0, 2001)
    q = np.column_stack([t, -2.0 * t])
    frames = resample(t, q, q + 0.1)
    assert frames.fps == 60.0 and frames.count == 121
    np.testing.assert_allclose(frames.q, np.column_stack([frames.t, -2.0 * frames.t]), atol=1e-12)
    np.testing.assert_allclose(frames.q_d, frames.q + 0.1, atol=1e-12)
    assert resample(np.linspace(0, 12, 13), np.zeros((13, 2))).count == 361  # 12 s at 30 fps


@pytest.mark.parametrize(
    "t,q,needle",
    [
        ([0.0], [[0.0, 0.0]], "N >= 2"),
        ([0.0, 0.0], [[0.0, 0.0], [0.0, 0.0]], "strictly increasing"),
        ([0.0, 1.0], [[0.0, 0.0]], "q: expected shape (2, 2)"),
    ],
)
def test_resample_rejects_bad_motions(t, q, needle):
    from pinadapt import PinadaptError

    with pytest.raises(PinadaptError, match=re.escape(needle)):
        resample(t, q)


def test_end_effector_frames():
    from pinadapt.plant.robot import RobotModel
    from pinadapt.viz.meshcat_scene import end_effector_frame

    for name, frame in (("two_link", "tool"), ("ur5", "tool0")):
        robot = RobotModel.load(name)
        assert robot.model.frames[end_effector_frame(robot)].name == frame


# --------------------------------------------------------------------------- live view
def test_live_view_serves_on_localhost_plays_and_shuts_down(tmp_path, screenshot):
    argv = [sys.executable, "-m", "pinadapt", "run", "--t-final", "0.3", "--window", "0.2", "0.3"]
    argv += ["--no-figures", "--json", "--view", "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    chunks: list[str] = []  # drain stdout meanwhile: the summary is larger than a pipe's buffer (64 KiB)
    reader = threading.Thread(target=lambda: chunks.append(proc.stdout.read()), daemon=True)
    reader.start()
    try:
        lines = []
        while not lines or "open http" not in lines[-1]:
            line = proc.stderr.readline()
            assert line, f"pinadapt exited before serving: {''.join(lines)}"
            lines.append(line)
        url = re.search(r"http://\S+", lines[-1]).group(0)
        assert url.startswith("http://127.0.0.1:")
        (server,) = children(proc.pid)
        addresses = listening_addresses(server)
        assert len(addresses) == 2 and all(a.startswith("127.0.0.1:") for a in addresses), addresses

        image = screenshot(url, timeout_ms=2500)  # the page connects, then the run plays (0.3 s)
        assert coloured_pixels(image) > 2500, coloured_pixels(image)

        stderr = proc.stderr.read()  # stdin is closed: it ends after playback
        proc.wait(timeout=60)
        reader.join(timeout=10)
        stdout = "".join(chunks)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    summary = json.loads(stdout)  # --json keeps stdout for the summary
    assert proc.returncode == (0 if summary["met"] else 1), stderr
    assert summary["dof"] == 2
    assert "played 19 frames at 60 fps" in stderr and "closed" in stderr
    deadline = time.monotonic() + 5
    while Path(f"/proc/{server}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not Path(f"/proc/{server}").exists(), "the meshcat server outlived pinadapt"


def test_meshcat_server_exits_when_pinadapt_is_killed():
    code = (
        "import os, signal, sys; from pinadapt.viz.meshcat_server import LocalMeshcatServer\n"
        "server = LocalMeshcatServer().__enter__(); print(server.pid, flush=True); os.kill(os.getpid(), signal.SIGKILL)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == -9, proc.stderr
    status = Path(f"/proc/{int(proc.stdout)}/status")
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        try:
            state = status.read_text().split("State:")[1].split()[0]
        except (OSError, IndexError):
            state = "gone"
        if state in ("Z", "X", "gone"):  # exited (a zombie until init reaps it)
            break
        time.sleep(0.05)
    assert state in ("Z", "X", "gone"), f"the meshcat server is still running (state {state})"
