"""The design region's options (node counts, tube width and scale) exist, and every refusal names them."""

from __future__ import annotations

import json
import re

import pytest

from pinadapt.cli import main
from pinadapt.cli.main import get_argument_parser
from pinadapt.design import auto
from pinadapt.design.procedure import design_constants
from pinadapt.errors import InfeasibleDesignError
from pinadapt.plant.robot import RobotModel
from pinadapt.trajectories.base import paper_trajectory

FAST = ["--samples", "2000", "--refine-starts", "0", "--fit-samples", "300", "--held-out-samples", "400"]


def _options(command: str) -> set[str]:
    """Every option string of ``pinadapt COMMAND``."""
    parser = get_argument_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {s for action in sub.choices[command]._actions for s in action.option_strings}


def _flags(text: str) -> set[str]:
    return set(re.findall(r"--[a-z][a-z-]*", text))


def test_bounds_takes_the_node_counts_and_the_tube_width(capsys):
    code = main(["bounds", *FAST, "--f-nodes", "16", "--mu-nodes", "5", "--width-fraction", "0.2", "--json"])
    r = json.loads(capsys.readouterr().out)
    assert code == 0
    assert r["psi_fit"]["networks"]["f_nodes"] == 16
    assert r["psi_fit"]["region_options"] == {"n_f": 16, "n_b_grid": 5, "width_fraction": 0.2}
    # two-link: 3 entries of B, each a 7 x 7 grid (5 points + one beyond each edge)
    assert r["psi_fit"]["networks"]["mu_weights"] == 3 * 7 * 7


def test_auto_design_takes_the_region_options():
    robot = RobotModel.load("two_link")
    kw = dict(robot=robot, trajectory=paper_trajectory(), bound_deg=1.0, samples=2000, fit_samples=300)
    design = auto.auto_design(**kw, held_out_samples=400, f_nodes=16, mu_nodes=5, width_fraction=0.2, tube_scale=0.8)
    assert design.networks.f_layer.size == 16 and design.networks.mu.n_weights == 3 * 7 * 7
    assert "tube scale 0.8" in design.sources["psi_mu"] and "n_f 16" in design.sources["psi_mu"]


def test_every_refusal_of_step_1_names_options_that_exist():
    with pytest.raises(InfeasibleDesignError) as err:
        design_constants(b_lower=0.45, psi_f=1.0, psi_mu=5.75, dof=7, bound_deg=1.0)  # xArm7's refusal
    existing = _options("bounds") | _options("design")
    for text in (str(err.value), getattr(auto, "REGION_ADVICE", "")):
        flags = _flags(text)
        assert {"--mu-nodes", "--tube-scale", "--width-fraction"} <= flags, text
        assert flags <= existing, flags - existing
    assert {"mu_nodes", "tube_scale", "width_fraction"} <= set(auto.auto_design.__code__.co_varnames)
