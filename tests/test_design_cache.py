"""The design cache: the same question asked twice is designed once, and read back the same."""

from __future__ import annotations

import importlib
import time

import numpy as np

import pinadapt

DESIGN_SETUP = importlib.import_module("pinadapt.design.setup")  # the module (pinadapt.design.setup is also a function)


def test_a_second_setup_reads_the_design_from_disk_and_gives_the_same_controller(tmp_path, monkeypatch):
    monkeypatch.setenv("PINADAPT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("PINADAPT_NO_CACHE", raising=False)
    for memo in (DESIGN_SETUP._DESIGNS, DESIGN_SETUP._CONDITIONED):
        memo.clear()  # this process's memory: only the disk may answer the second call
    first = pinadapt.setup("two_link", rate_hz=1000)
    assert first.setup_info["cache"].startswith("designed here")
    assert any(tmp_path.iterdir())
    for memo in (DESIGN_SETUP._DESIGNS, DESIGN_SETUP._CONDITIONED):
        memo.clear()
    cpu = time.process_time()
    second = pinadapt.setup("two_link", rate_hz=1000)
    took = time.process_time() - cpu
    assert second.setup_info["cache"] == "read: joint-space design, conditioned design"
    assert second.conditioned.constants == first.conditioned.constants
    assert second.margins.kappa == first.margins.kappa and second.margins.lambda_max == first.margins.lambda_max
    assert np.array_equal(second.networks.f_layer.centres, first.networks.f_layer.centres)
    assert took < 0.25 * first.setup_info["cpu_s"], (took, first.setup_info)
