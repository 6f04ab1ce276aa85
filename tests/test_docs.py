"""The README and the getting-started page say what runs: every Python block of both runs.

* every ```python block of README.md and docs/getting-started.md runs in a
  fresh interpreter in a temporary directory (a block may opt out only with
  ``<!-- no-test: REASON -->`` on the line before it, REASON being a browser or
  a peer package);
* the README's example runs unchanged in its structure on "two_link", "ur5" and
  a URDF path, by changing its one robot string (its durations are shortened
  here so the test stays short; the example as written is the first case);
* the README is at most 300 lines and embeds the case-1 figure, which exists;
* docs/generate.py runs (one quick section) and says what made each file.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
GETTING_STARTED = ROOT / "docs" / "getting-started.md"
BLOCK = re.compile(r"(?:<!--\s*no-test:\s*(?P<reason>[^>]*?)\s*-->\s*\n)?```python\n(?P<code>.*?)```", re.S)
ALLOWED_REASONS = ("browser", "peer")

THREE_LINK_URDF = """<?xml version="1.0"?>
<robot name="planar3">
  <link name="base"/>
{links}
</robot>
"""


def three_link_urdf() -> str:
    """A 3-link planar arm in a vertical plane (gravity on), rods of 0.5/0.4/0.2 kg."""
    parts = []
    parent = "base"
    rods = zip((0.5, 0.4, 0.2), (0.5, 0.4, 0.3), (40.0, 20.0, 8.0), strict=True)
    for i, (mass, length, effort) in enumerate(rods, start=1):
        inertia = mass * length**2 / 12
        origin = 0.0 if i == 1 else (0.5, 0.4, 0.3)[i - 2]
        parts.append(
            f"""  <link name="link{i}">
    <inertial><origin xyz="{length / 2} 0 0"/><mass value="{mass}"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/></inertial>
  </link>
  <joint name="joint{i}" type="revolute">
    <parent link="{parent}"/><child link="link{i}"/><origin xyz="{origin} 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" velocity="10" effort="{effort}"/>
  </joint>"""
        )
        parent = f"link{i}"
    return THREE_LINK_URDF.format(links="\n".join(parts))


def python_blocks(path: Path) -> list[tuple[str, str | None]]:
    """(code, opt-out reason or None) for every ```python block of ``path``."""
    return [(m.group("code"), m.group("reason")) for m in BLOCK.finditer(path.read_text())]


def run_code(code: str, cwd: Path, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    script = cwd / "block.py"
    script.write_text(code)
    env = {**os.environ, "MPLBACKEND": "Agg"}  # the pinadapt the tests run against (installed, or on PYTHONPATH)
    return subprocess.run(
        [sys.executable, str(script)], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


def run_all(codes: list[str], tmp_path: Path) -> list[subprocess.CompletedProcess[str]]:
    """Run the blocks two at a time (each in its own directory)."""
    dirs = []
    for i, _ in enumerate(codes):
        d = tmp_path / f"block{i}"
        d.mkdir()
        dirs.append(d)
    with ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(run_code, codes, dirs))


def readme_example() -> str:
    blocks = [code for code, _ in python_blocks(README)]
    assert len(blocks) == 1, "the README has one Python example"
    return blocks[0]


def test_readme_is_a_front_page_with_the_figure():
    text = README.read_text()
    assert len(text.splitlines()) <= 300
    images = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text)
    assert "docs/generated/case1-tracking-error.png" in images
    for image in images:
        path = ROOT / image
        assert path.is_file(), image
        assert path.stat().st_size < 300_000
    assert 'pip install ".[test]" && pytest' in text
    assert "pip install . && pinadapt run" in text
    words = " ".join(text.replace(">", " ").replace("*", "").split())
    assert "Haojian Xu and Petros A. Ioannou" in words
    assert "IEEE Transactions on Automatic Control, vol. 48, no. 5, pp. 728–742, May 2003" in words


def test_readme_example_is_short_and_changes_one_string():
    code = readme_example()
    assert len(code.strip().splitlines()) <= 22  # set up, the controller, the loop around ctrl.step
    assert code.count('"two_link"') == 1


def test_readme_example_runs_on_two_link_ur5_and_a_urdf(tmp_path):
    code = readme_example()
    urdf = tmp_path / "planar3.urdf"
    urdf.write_text(three_link_urdf())
    short = code.replace("round(setup.t_final / T) + 1", "300")
    assert short != code, "the example's duration and window are where the test expects them"
    variants = [code, short.replace('"two_link"', '"ur5"'), short.replace('"two_link"', repr(str(urdf)))]
    for proc, robot in zip(run_all(variants, tmp_path), ("two_link", "ur5", "URDF"), strict=False):
        assert proc.returncode == 0, f"{robot}:\n{proc.stderr[-3000:]}"
        assert "max |e| in the window [deg]:" in proc.stdout


def test_getting_started_blocks_run(tmp_path):
    blocks = python_blocks(GETTING_STARTED)
    assert len(blocks) >= 4
    run, skipped = [], []
    for code, reason in blocks:
        if reason is None:
            run.append(code)
        else:
            assert any(word in reason for word in ALLOWED_REASONS), (
                f"a block may opt out only for a browser or a peer: {reason!r}"
            )
            skipped.append(code)
    assert len(skipped) <= 1
    for proc, code in zip(run_all(run, tmp_path), run, strict=False):
        assert proc.returncode == 0, f"{code}\n---\n{proc.stderr[-3000:]}"


def test_generate_writes_tables_that_name_their_command(tmp_path):
    out = tmp_path / "generated"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "docs" / "generate.py"),
            "--quick",
            "--only",
            "design",
            "--out",
            str(out),
            "--quiet",
            "--installed",  # the pinadapt the tests run against
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    tables = sorted(out.glob("*.md"))
    assert tables
    for table in tables:
        assert "Made by `python docs/generate.py --only design --quick`" in table.read_text()
    record = json.loads((out / "design.json").read_text())
    assert record["commands"] and all(c.startswith("pinadapt ") for c in record["commands"])
    assert record["results"]["check-case1"]["constants"]["Phi"] == pytest.approx(0.3)


def test_docs_include_only_generated_tables_that_exist():
    snippets = ROOT / "docs" / "generated"
    for page in (ROOT / "docs").rglob("*.md"):
        if snippets in page.parents:
            continue
        for name in re.findall(r'--8<-- "([^"]+)"', page.read_text()):
            assert (snippets / name).is_file(), f"{page.name} includes {name}, which docs/generate.py did not write"
