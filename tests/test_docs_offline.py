"""The documentation site renders its equations offline: MathJax is vendored, nothing comes from a CDN.

The browser test needs Debian's chromium (as tests/test_viewer.py); it skips only when it is
absent and PINADAPT_REQUIRE_BROWSER is unset (CI sets it).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _mkdocs_config() -> dict:
    yaml = pytest.importorskip("yaml")  # mkdocs' own dependency
    return yaml.safe_load((ROOT / "mkdocs.yml").read_text())


def test_the_site_loads_its_scripts_and_fonts_from_itself():
    config = _mkdocs_config()
    scripts = config["extra_javascript"]
    assert scripts and not [s for s in scripts if "://" in s], scripts
    for script in scripts:
        assert (ROOT / "docs" / script).is_file(), script
    assert any("mathjax/tex-svg-full.js" in s for s in scripts)
    assert config["theme"].get("font") is False  # no Google Fonts
    assert "site/" in (ROOT / ".gitignore").read_text().splitlines()


@pytest.mark.wall(120)
def test_equations_render_in_chromium_without_a_network(tmp_path):
    browser = shutil.which("chromium")
    if browser is None:
        if os.environ.get("PINADAPT_REQUIRE_BROWSER"):
            pytest.fail("PINADAPT_REQUIRE_BROWSER is set but chromium is not installed")
        pytest.skip("chromium is not installed")
    pytest.importorskip("mkdocs")
    site = tmp_path / "site"
    build = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stderr[-3000:]
    page = site / "control-law" / "index.html"
    html = page.read_text()
    n_math = html.count('class="arithmatex"')
    assert n_math > 10
    loads = re.findall(r'<(?:script|link)[^>]*(?:src|href)="(https?://[^"]*)"', html)
    assert loads == [], loads  # nothing fetched from another host
    proc = subprocess.run(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--no-first-run",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--proxy-server=127.0.0.1:9",  # every request to another host fails: the network is gone
            "--virtual-time-budget=15000",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=90,
    )
    dom = proc.stdout
    rendered = dom.count('<mjx-container class="MathJax')
    assert rendered == n_math, f"{rendered} of {n_math} equations rendered; stderr: {proc.stderr[-2000:]}"
    assert 'jax="SVG"' in dom and '<g data-mml-node="merror"' not in dom  # no TeX error drawn
