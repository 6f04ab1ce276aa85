"""pinadapt compare: blow-up detection, the (50)-vs-(51) demonstration, the files, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinadapt import paper_constants, paper_trajectory
from pinadapt.cli import main
from pinadapt.sim.result import SimulationResult
from pinadapt.studies.compare import ce_demonstration
from pinadapt.studies.compare_runs import LoopSettings, default_perturbation, input_blowup


def _result(u, mu_hat, info=None):
    u = np.asarray(u, dtype=float)
    n, m = u.shape
    z = np.zeros((n, m))
    return SimulationResult(
        t=np.arange(n) * 0.1,
        q=z,
        qdot=z,
        q_d=z,
        qdot_d=z,
        e=z,
        S=z,
        norm_S=np.zeros(n),
        u=u,
        rho=np.zeros(n),
        mu_hat=np.asarray(mu_hat, dtype=float),
        f_hat=z,
        weights_final=np.zeros(0),
        info=info or {},
    )


def test_blowup_is_the_input_limit_or_a_nonfinite_output_and_mu_crossing_is_after_t0():
    calm = input_blowup(_result([[1.0, -2.0], [3.0, 0.5], [-9.0, 1.0]], [0.0, 0.1, 0.2]), 10.0)
    assert calm["blew_up"] is False and calm["t_blowup_s"] is None
    assert calm["min_mu_hat"] == pytest.approx(0.1) and calm["mu_hat_crossed_zero"] is False  # μ̂(0) = 0 not counted
    over = input_blowup(_result([[1.0, 0.0], [0.0, -10.0], [1.0, 0.0]], [0.2, 0.1, -0.01]), 10.0)
    assert over["blew_up"] and over["t_blowup_s"] == pytest.approx(0.1) and over["mu_hat_crossed_zero"]
    hit = input_blowup(_result([[1.0, 0.0]] * 3, [0.1] * 3, {"input_limit_hit_s": 0.27}), 10.0)
    assert hit["blew_up"] and hit["t_blowup_s"] == 0.27
    nonfinite = input_blowup(_result([[1.0, 0.0], [np.inf, 0.0]], [0.1, 0.1]), 10.0)
    assert nonfinite["blew_up"] and nonfinite["t_blowup_s"] == pytest.approx(0.1)
    stopped = input_blowup(_result([[0.0, 0.0]], [0.0], {"input_nonfinite_s": 0.0}), 10.0)
    assert stopped["blew_up"] and stopped["t_blowup_s"] == 0.0
    no_mu = input_blowup(_result([[1.0, 0.0]] * 2, [np.nan] * 2), 10.0)
    assert no_mu["min_mu_hat"] is None and no_mu["mu_hat_crossed_zero"] is None


def test_ce_blows_up_where_mu_hat_crosses_zero_while_51_from_the_same_start_stays_bounded(two_link):
    loop = LoopSettings("continuous", 1000.0, 0.4, 5e4)
    rows, runs = ce_demonstration(
        robot=two_link,
        trajectory=paper_trajectory(),
        constants=paper_constants(1.0),
        bound_deg=1.0,
        window=(0.3, 0.4),
        loop=loop,
        starts=(0.1,),
    )
    ce, rac = rows
    assert ce["controller"] == "ce" and ce["blew_up"] and 0.2 < ce["t_blowup_s"] < 0.35
    mu = runs[("ce", 0.1)].mu_hat
    assert abs(mu[-1]) < 0.01 * mu.max()  # μ̂ at the blow-up: within 1% of its peak from zero
    assert rac["controller"] == "robust_adaptive" and not rac["blew_up"] and rac["completed"]
    assert rac["mu_hat_crossed_zero"]  # (51)'s own μ̂ crosses zero too ...
    assert max(rac["peak_torque_Nm"]) < 2500.0  # ... and its input stays bounded (peak at the start)


def test_default_perturbation_scales_with_the_robot(two_link):
    pert, info = default_perturbation(two_link, (1.0, 2.0))
    assert info["payload"]["mass_kg"] == pytest.approx(0.6)  # 30% of link 2's 2 kg, at the tool
    assert info["friction_Nms_rad"] == [5.0, 5.0]  # 1% of the 500 N·m effort limit per rad/s
    assert info["step"] == {"t0_s": 1.25, "torque_Nm": [50.0, 50.0]}
    assert pert.disturbance(2) is not None


def test_compare_writes_the_table_the_json_and_both_figures(tmp_path, capsys):
    out = tmp_path / "cmp"
    ideal = ["--mode", "continuous", "--no-actuator-limits"]  # the paper's setting: (50) against (51), unlimited
    args = ["compare", *ideal, "--controllers", "ce_zero", "pd", "--t-final", "0.3", "--out", str(out)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "## Nominal plant" in text and "## Perturbed plant" in text and "K_D = k_s/b̲ = 20/0.152" in text
    data = json.loads((out / "compare.json").read_text())
    assert [(r["controller"], r["condition"]) for r in data["rows"]] == [
        (k, c) for k in ("ce_zero", "pd") for c in ("nominal", "perturbed")
    ]
    ce_zero = data["rows"][0]
    assert ce_zero["blew_up"] is True and ce_zero["t_blowup_s"] == 0.0
    assert data["settings"]["constants_51"]["k_s"] == 20.0 and data["settings"]["loop"]["method"] == "RK45"
    assert {c["key"]: c["K_D_Nms_rad"] for c in data["controllers"] if c["key"] == "pd"}["pd"][0] == pytest.approx(
        131.578947, rel=1e-6
    )
    assert len(data["ce_demonstration"]) == 6
    assert "| PD |" in (out / "compare.md").read_text() and "| (51) robust adaptive |" in text  # the demonstration
    for name in ("compare_error.png", "ce_vs_51.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    assert not list(out.glob("*.part*"))


@pytest.mark.parametrize(
    "extra,needle",
    [
        (["--robot", "no_such_arm"], "unknown robot"),
        (["--controllers", "lqr"], "invalid choice"),
        (["--friction", "-1"], "expected a number >= 0"),
        (["--window", "1", "15"], "window"),
        (["--mode", "continuous"], "add --no-actuator-limits"),
        (["--mode", "continuous", "--no-actuator-limits", "--rate", "500"], "has no rate"),
    ],
)
def test_compare_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, extra, needle):
    out = tmp_path / "cmp"
    assert main(["compare", "--out", str(out), "--no-demo", *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pinadapt: error:") and needle in err and err.count("\n") == 1
    assert not (out / "compare.json").exists()


def test_compare_out_that_is_a_file_fails_before_any_run(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("x")
    assert main(["compare", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pinadapt: error:") and "not a directory" in err and err.count("\n") == 1
