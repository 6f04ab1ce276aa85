"""Library calls under hostile input: every refusal is a PinadaptError naming the argument.

Each test pins one line of the "Library hardening" section of docs/guarantees.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinadapt import (
    DigitalController,
    OutputLayout,
    PinadaptError,
    RobustAdaptiveController,
    default_networks,
    paper_constants,
    paper_trajectory,
)


@pytest.fixture(scope="module")
def small_law():
    nets = default_networks(paper_trajectory(), n_f=16, n_b=4)
    return nets


def _digital(nets, kernel: str) -> DigitalController:
    if kernel == "compiled":
        pytest.importorskip("numba")
    ctl = RobustAdaptiveController(paper_constants(1.0), nets, OutputLayout.manipulator(2), kernel=kernel)
    return DigitalController(ctl, 1e-3, kernel=kernel)


def _sample(dig: DigitalController):
    traj = paper_trajectory()
    d = traj.sample(0.3)
    x = np.array([d[0, 0] + 0.1, d[1, 0] - 0.2, d[0, 1], d[1, 1]])
    return x, d


@pytest.mark.parametrize("kernel", ["compiled", "numpy"])
@pytest.mark.parametrize(
    "bad",
    [
        pytest.param(lambda n: np.zeros(3 * n)[:3], id="short view of a larger buffer"),
        pytest.param(lambda n: np.zeros(n + 1), id="one too many"),
        pytest.param(lambda n: np.zeros((n, 1)), id="2-d"),
        pytest.param(lambda n: np.full(n, np.nan), id="nan"),
        pytest.param(lambda n: ["a"] * n, id="text"),
    ],
)
def test_assigning_bad_weights_is_refused_naming_weights(small_law, kernel, bad):
    dig = _digital(small_law, kernel)
    n = dig.controller.n_weights
    buffer = dig.weights
    with pytest.raises(PinadaptError, match="weights") as info:
        dig.weights = bad(n)
    assert "nan" in str(bad(n)) or f"({n},)" in str(info.value)  # the expected shape is named
    assert dig.weights is buffer and dig.weights.shape == (n,)
    x, d = _sample(dig)
    assert np.all(np.isfinite(dig.step(0.3, x, d)))  # the controller still works


@pytest.mark.parametrize("kernel", ["compiled", "numpy"])
def test_float32_read_only_and_strided_weights_are_copied_into_the_controllers_buffer(small_law, kernel):
    ref = _digital(small_law, kernel)
    n = ref.controller.n_weights
    w = 0.01 * np.arange(n, dtype=np.float64)
    x, d = _sample(ref)
    ref.weights = w
    u_ref = ref.step(0.3, x, d).copy()
    w_ref = ref.weights.copy()
    ro = w.copy()
    ro.setflags(write=False)
    big = np.zeros(2 * n)
    big[::2] = w
    for value in (ro, big[::2], list(w)):
        dig = _digital(small_law, kernel)
        buffer = dig.weights
        dig.weights = value
        assert dig.weights is buffer  # copied in, not aliased
        assert dig.weights.flags.writeable and dig.weights.flags.c_contiguous and dig.weights.dtype == np.float64
        np.testing.assert_array_equal(dig.step(0.3, x, d), u_ref)
        np.testing.assert_array_equal(dig.weights, w_ref)
    np.testing.assert_array_equal(ro, w)  # the caller's array is untouched
    dig = _digital(small_law, kernel)
    dig.weights = w.astype(np.float32)  # converted on assignment
    assert dig.weights.dtype == np.float64
    assert np.all(np.isfinite(dig.step(0.3, x, d)))


def test_a_compiled_step_after_assigning_float32_weights_compiles_nothing_new(small_law):
    numba = pytest.importorskip("numba")
    del numba
    dig = _digital(small_law, "compiled")
    x, d = _sample(dig)
    dig.step(0.3, x, d)
    from pinadapt.control import kernels

    mod = kernels.compiled_module()
    before = len(mod.digital_step.signatures)
    dig.weights = np.zeros(dig.controller.n_weights, dtype=np.float32)
    dig.step(0.301, x, d)
    ro = np.zeros(dig.controller.n_weights)
    ro.setflags(write=False)
    dig.weights = ro
    dig.step(0.302, x, d)
    assert len(mod.digital_step.signatures) == before


# ------------------------------------------------------------------ MJCF actuator limits
_ARM = """<mujoco model="one">
  <worldbody>
    <body name="link">
      <joint name="j" type="hinge" axis="0 0 1" {joint}/>
      <geom type="capsule" size="0.05" fromto="0 0 0 0.5 0 0" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    {actuators}
  </actuator>
</mujoco>
"""

_ACTUATORS = {
    "motor gear 0.01, forcerange 500": ('<motor joint="j" gear="0.01" forcerange="-500 500"/>', ""),
    "general gain 0.01, ctrlrange 500": ('<general joint="j" gainprm="0.01" ctrlrange="-500 500"/>', ""),
    "motor gear -3, forcerange 2": ('<motor joint="j" gear="-3" forcerange="-2 2"/>', ""),
    "general gain 4 gear 0.5, ctrlrange 10 and forcerange 30": (
        '<general joint="j" gainprm="4" gear="0.5" ctrlrange="-10 10" forcerange="-30 30"/>',
        "",
    ),
    "two motors on one joint": ('<motor joint="j" ctrlrange="-1 1"/><motor joint="j" gear="2" ctrlrange="-3 3"/>', ""),
    "joint actuatorfrcrange above the motor's": ('<motor joint="j" ctrlrange="-3 3"/>', 'actuatorfrcrange="-7 7"'),
    "joint actuatorfrcrange below the motor's": (
        '<motor joint="j" gear="0.5" forcerange="-40 40"/>',
        'actuatorfrcrange="-7 7"',
    ),
    "replaced position servo, forcerange 20, gear 2": (
        '<position joint="j" kp="100" gear="2" forcerange="-20 20"/>',
        "",
    ),
}


def _mujoco_own_reach(path) -> float:
    """max |qfrc_actuator| MuJoCo's own actuators give at full ctrl, both ways (the smaller)."""
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(path))
    reach = []
    for sign in (1.0, -1.0):
        data = mujoco.MjData(model)
        for i in range(model.nu):
            data.ctrl[i] = sign * 1e9 * np.sign(model.actuator_gear[i, 0])
        mujoco.mj_forward(model, data)
        reach.append(abs(float(data.qfrc_actuator[0])))
    return min(reach)


@pytest.mark.parametrize("case", list(_ACTUATORS))
def test_an_mjcf_effort_limit_is_what_mujocos_own_actuator_delivers_at_the_joint(tmp_path, case):
    pytest.importorskip("mujoco")
    from pinadapt.plant.mujoco_plant import MujocoPlant

    actuators, joint = _ACTUATORS[case]
    path = tmp_path / "arm.xml"
    path.write_text(_ARM.format(actuators=actuators, joint=joint))
    plant = MujocoPlant.from_mjcf(path, actuators="replace" if "servo" in case else "refuse")
    expected = _mujoco_own_reach(path)
    assert np.isfinite(expected) and expected < 1e8  # the file's actuators are bounded
    np.testing.assert_allclose(plant.effort_limit, [expected], rtol=1e-12)


def test_an_unstable_mujoco_state_ends_the_run_with_the_reason_and_leaves_no_log_file(tmp_path, monkeypatch):
    pytest.importorskip("mujoco")
    from pinadapt.design.paper import paper_constants
    from pinadapt.plant.engines import PlantChoice
    from pinadapt.plant.robot import RobotModel
    from pinadapt.studies.experiment import run_tracking

    monkeypatch.chdir(tmp_path)
    run = run_tracking(
        robot=RobotModel.load("two_link"),
        constants=paper_constants(1.0),
        mode="sampled",
        rate_hz=1000.0,
        t_final=0.05,
        plant=PlantChoice(kind="mujoco", damping=1e308),
    )
    s = run.summary
    assert s["completed"] is False
    assert "MuJoCo" in s["reason"] and "unstable" in s["reason"] and "--damping" in s["reason"], s["reason"]
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT in the working directory


# ------------------------------------------------------------------ run: inputs checked before the design
def _no_design(monkeypatch):
    import pinadapt.design.setup as design_setup

    def refuse(*args, **kwargs):
        raise AssertionError("the design ran before the inputs were checked")

    monkeypatch.setattr(design_setup, "setup", refuse)


def _cli_error(argv, capsys) -> str:
    from pinadapt.cli import main

    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("pinadapt: error: ") and "internal error" not in err, err
    return err


def test_run_refuses_a_urdf_joint_with_effort_zero_before_the_design(tmp_path, monkeypatch, capsys):
    from pathlib import Path

    src = (Path(__file__).resolve().parents[1] / "robots" / "two_link.urdf").read_text()
    urdf = tmp_path / "zero.urdf"
    urdf.write_text(src.replace('effort="500"', 'effort="0"', 1))
    _no_design(monkeypatch)
    err = _cli_error(["run", "--robot", str(urdf), "--out", str(tmp_path / "o")], capsys)
    assert "joint1" in err and "effort" in err and "--no-actuator-limits" in err, err


def test_run_with_replaced_servos_without_force_ranges_is_refused_before_the_design(tmp_path, monkeypatch, capsys):
    pytest.importorskip("mujoco")
    path = tmp_path / "servo.xml"
    path.write_text(_ARM.format(actuators='<position joint="j" kp="100"/>', joint=""))
    _no_design(monkeypatch)
    argv = ["run", "--robot", str(path), "--plant", "mujoco", "--mjcf-actuators", "replace"]
    err = _cli_error([*argv, "--out", str(tmp_path / "o")], capsys)
    assert "joint(s) j " in err and "no finite effort limit" in err, err  # refused when the MJCF is loaded
    assert "actuatorfrcrange" in err and "forcerange" in err, err


def test_run_refuses_a_wrong_length_mujoco_knob_list_before_the_design(tmp_path, monkeypatch, capsys):
    pytest.importorskip("mujoco")
    _no_design(monkeypatch)
    argv = ["run", "--plant", "mujoco", "--damping", "1", "2", "3", "--out", str(tmp_path / "o")]
    err = _cli_error(argv, capsys)
    assert "--damping" in err and "3 values" in err and "2-joint" in err, err


# ------------------------------------------------------------------ ψ_f = 0 (f ≡ 0) is the best case
@pytest.mark.parametrize(("dof", "psi_mu"), [(1, 0.0), (2, 0.01)])
def test_the_design_accepts_psi_f_zero(dof, psi_mu):
    from pinadapt import design_constants

    report = design_constants(b_lower=0.152, psi_f=0.0, psi_mu=psi_mu, dof=dof, bound_deg=1.0)
    c = report.constants
    assert c.psi_f == 0.0 and c.k_s > 0.0
    assert all(row.holds for row in report.inequalities), report.inequalities
    assert {name for name, _ in report.chosen} >= {"k_s", "sigma_v", "sigma_f", "sigma_mu"}


# ------------------------------------------------------------------ design --check files: the CLI's checks
_PAPER_SET = {
    "b_lower": 0.152,
    "psi_f": 1.0,
    "psi_mu": 0.01,
    "delta_mu": 0.002,
    "Delta": 0.002,
    "Phi": 0.34,
    "lambdas": 20.0,
    "k_s": 5.0,
    "sigma_v": 0.2,
    "sigma_f": 0.2,
    "sigma_mu": 0.071,
    "dof": 2,
    "bound_deg": 1.0,
}


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"bound_deg": [1.0, 1.0, 1.0]}, "bound_deg"),
        ({"lambdas": {"a": 1}}, "lambdas"),
        ({"lambdas": [20.0, 20.0, 20.0]}, "lambdas"),
        ({"k_f": ["1", "2"]}, "k_f"),
        ({"dof": 10**9}, "dof"),
        ({"dof": 2.5}, "dof"),
        ({"Phi": "0.34"}, "Phi"),
        ({"k_s": True}, "k_s"),
        ({"mu_sign": "1"}, "mu_sign"),
        ({"sigmav": 0.2}, "unknown key(s) sigmav"),
    ],
)
def test_design_check_files_get_the_clis_checks(tmp_path, capsys, change, expected):
    import json

    path = tmp_path / "set.json"
    path.write_text(json.dumps({**_PAPER_SET, **change}))
    err = _cli_error(["design", "--check", str(path)], capsys)
    assert expected in err, err


# ------------------------------------------------------------------ library calls: a PinadaptError naming the argument
def _constants(**change):
    from pinadapt import DesignConstants

    base = dict(
        b_lower=0.152,
        psi_f=1.0,
        psi_mu=0.01,
        delta_mu=0.002,
        Delta=0.002,
        Phi=0.3,
        lambdas=20.0,
        k_s=20.0,
        sigma_v=0.15,
        sigma_f=0.15,
        sigma_mu=0.15,
        k_f=1.0,
        k_mu=0.01,
    )
    return DesignConstants(**{**base, **change})


def _two_link():
    from pinadapt.plant.robot import RobotModel

    return RobotModel.load("two_link")


def _b_bounds(**change):
    from pinadapt import box_workspace, estimate_b_bounds

    args = dict(
        input_matrices=lambda q: np.tile(np.eye(2), (len(q), 1, 1)),
        workspace=box_workspace([0.0, 0.0], [1.0, 1.0]),
        samples=100,
        refine_starts=0,
    )
    return estimate_b_bounds(**{**args, **change})


def _call(name):
    import pinadapt
    from pinadapt import JointLimits, check_trajectory, default_setup, design_constants, quintic_move

    calls = {
        "lambdas": lambda: _constants(lambdas={"a": 1.0}),
        "Phi": lambda: _constants(Phi="0.3"),
        "k_f": lambda: _constants(k_f=[[1.0, 1.0]]),
        "t_final": lambda: check_trajectory(paper_trajectory(), JointLimits.from_robot(_two_link()), t_final=1e308),
        "robot": lambda: default_setup("ur5"),
        "t": lambda: paper_trajectory().sample("0"),
        "q_goal": lambda: quintic_move([0.0, 0.0], [1.0, 1.0, 1.0], 1.0),
        "q_start": lambda: quintic_move("a", [1.0, 1.0], 1.0),
        "duration": lambda: quintic_move([0.0, 0.0], [1.0, 1.0], "x"),
        "samples": lambda: _b_bounds(samples="10"),
        "workspace": lambda: _b_bounds(workspace=None),
        "input_matrices": lambda: _b_bounds(input_matrices=3),
        "bound_deg": lambda: design_constants(b_lower=0.152, psi_f=1.0, psi_mu=0.01, dof=2, bound_deg=[1.0] * 3),
        "dof": lambda: design_constants(b_lower=0.152, psi_f=1.0, psi_mu=0.01, dof="2", bound_deg=1.0),
        "rate_hz=1e-300": lambda: pinadapt.setup("two_link", rate_hz=1e-300),
        "rate_hz=1e308": lambda: pinadapt.setup("two_link", rate_hz=1e308),
        "bound_deg=1e308": lambda: pinadapt.setup("two_link", bound_deg=1e308),
        "bound_deg=1e-300": lambda: pinadapt.setup("two_link", bound_deg=1e-300),
    }
    return calls[name]


@pytest.mark.parametrize(
    "name",
    [
        "lambdas",
        "Phi",
        "k_f",
        "t_final",
        "robot",
        "t",
        "q_goal",
        "q_start",
        "duration",
        "samples",
        "workspace",
        "input_matrices",
        "bound_deg",
        "dof",
        "rate_hz=1e-300",
        "rate_hz=1e308",
        "bound_deg=1e308",
        "bound_deg=1e-300",
    ],
)
def test_a_bad_library_argument_is_a_pinadapt_error_naming_it(name):
    with pytest.raises(PinadaptError) as info:
        _call(name)()
    assert name.split("=")[0] in str(info.value), str(info.value)


def test_numpy_scalars_are_numbers_in_design_constants():
    c = _constants(lambdas=np.int64(20), k_f=np.float32(1.0), mu_sign=np.int64(-1))
    assert c.lambdas == 20.0 and c.k_f == 1.0 and c.mu_sign == -1 and type(c.mu_sign) is int


def test_setup_and_the_cli_share_the_rate_and_bound_ranges(capsys):
    from pinadapt._validate import BOUND_RANGE_DEG, RATE_RANGE_HZ
    from pinadapt.cli._common import bound_type, rate_type

    assert RATE_RANGE_HZ == (1.0, 1e6) and BOUND_RANGE_DEG[1] == 360.0
    import argparse

    for parse, bad in ((rate_type, "1e-300"), (bound_type, "1e308"), (bound_type, "1e-300")):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(bad)
    err = _cli_error(["run", "--bound", "1e308", "--out", "unused"], capsys)
    assert "--bound" in err and "360" in err, err


def test_bounds_samples_has_an_upper_bound(capsys):
    err = _cli_error(["bounds", "--samples", str(10**12)], capsys)
    assert "--samples" in err and "10000000" in err, err


def test_concurrent_b_bound_estimates_restore_the_blas_thread_count():
    import threading

    import scipy.linalg  # noqa: F401  (its BLAS too)
    from threadpoolctl import threadpool_info, threadpool_limits

    before = [p["num_threads"] for p in threadpool_info()]
    if not before or max(before) < 2:
        pytest.skip("BLAS runs one thread here: nothing to restore")
    a_in, b_in, a_done = threading.Event(), threading.Event(), threading.Event()
    eye = lambda q: np.tile(np.eye(2), (len(q), 1, 1))  # noqa: E731

    def first(q):  # estimate A is inside its limit until estimate B is inside its own
        a_in.set()
        b_in.wait(10)
        return eye(q)

    def second(q):  # estimate B leaves its limit after estimate A has left its own
        b_in.set()
        a_done.wait(10)
        return eye(q)

    def run_a():
        _b_bounds(input_matrices=first, samples=10)
        a_done.set()

    try:
        ta = threading.Thread(target=run_a)
        ta.start()
        assert a_in.wait(10)
        tb = threading.Thread(target=lambda: _b_bounds(input_matrices=second, samples=10))
        tb.start()
        ta.join(20)
        tb.join(20)
        after = [p["num_threads"] for p in threadpool_info()]
    finally:
        threadpool_limits(limits=max(before))  # whatever happened, leave the process as it was
    assert after == before


# ------------------------------------------------------------------ the controller's model of the drive
class _ConstantLaw:
    """A digital law that asks for the same v every sample (no weights to speak of)."""

    def __init__(self, v):
        self.v = np.asarray(v, dtype=np.float64)
        self.weights = np.zeros(1)
        self.last = None

    def _step(self, x, desired):
        return self.v.copy()

    def describe(self):
        return {}


def _loop(v=(0.0, 0.0), **options):
    from pinadapt.control.actuated import ActuatedLoop

    args = dict(sample_time=0.01, effort=[5.0, 50.0], rate=[100.0, 100.0])
    return ActuatedLoop(_ConstantLaw(v), **{**args, **options})


def test_the_rate_limit_holds_for_falling_torques_too():
    """Falling or rising, no joint steps more than R T; the step keeps the direction of the (effort-clipped)
    command: one factor for both joints, set by the joint that would step furthest."""
    loop = _loop()  # R T = 1 N·m per sample
    prev = np.array([4.0, 30.0])
    tau = loop.apply_limits(np.array([-40.0, 0.0]), prev)  # towards (-5, 0): steps (-9, -30) scaled by 1/30
    np.testing.assert_allclose(tau, [3.7, 29.0])
    assert np.all(np.abs(tau - prev) <= 1.0 + 1e-12)
    prev = np.array([-4.0, 30.0])
    tau = loop.apply_limits(np.array([40.0, 45.0]), prev)  # towards (5, 45): steps (9, 15) scaled by 1/15
    np.testing.assert_allclose(tau, [-3.4, 31.0])
    assert np.all(np.abs(tau - prev) <= 1.0 + 1e-12)


def test_each_joint_is_clipped_at_its_own_effort_limit():
    loop = _loop(rate=[1e6, 1e6])
    tau = loop.apply_limits(np.array([100.0, -100.0]), np.array([4.5, -45.0]))
    np.testing.assert_allclose(tau, [5.0, -50.0])


def test_the_command_filter_moves_by_one_minus_exp_of_minus_t_over_tau_c():
    T, tau_c = 0.01, 0.03
    loop = _loop(v=(1.0, 2.0), effort=[1e9, 1e9], rate=[1e12, 1e12], filter_time=tau_c, sample_time=T)
    alpha = 1.0 - np.exp(-T / tau_c)
    x, d = np.zeros(4), np.zeros((2, 3))
    for k in range(1, 4):
        tau = loop._step(x, d)
        np.testing.assert_allclose(tau, np.array([1.0, 2.0]) * (1.0 - (1.0 - alpha) ** k), rtol=1e-12)


def test_a_falling_torques_rate_counts_in_the_peak_rate_over_the_limit():
    from pinadapt.sim.torque import torque_metrics

    t = np.array([0.0, 1.0, 2.0, 3.0])
    tau = np.array([[0.0, 0.0], [1.0, -1.0], [2.0, -2.0], [-8.0, 8.0]])  # slow rises, fast falls (and back)
    out = torque_metrics(t, tau, window=(0.0, 3.0), effort=[10.0, 10.0], rate=[5.0, 5.0], enforced=True)
    assert out["peak_torque_rate_Nm_per_s"] == [10.0, 10.0]
    assert out["peak_torque_rate_over_limit"] == [2.0, 2.0]


# ------------------------------------------------------------------ the suite on a loaded machine
@pytest.mark.wall(0.5)
def test_the_per_test_budget_counts_cpu_time_not_time_spent_waiting_for_a_core():
    import time

    time.sleep(1.0)  # 1 s of wall time, no CPU: what a test sees while other jobs hold the cores


# ------------------------------------------------------------------ outputs, descriptions, configs (the low ones)
def test_timeseries_npz_embeds_strict_json(tmp_path, closed_form_plant):
    import json

    from pinadapt.sim.simulate import simulate

    nets = default_networks(paper_trajectory(), n_f=16, n_b=4)
    ctl = RobustAdaptiveController(paper_constants(1.0), nets, OutputLayout.manipulator(2))
    r = simulate(plant=closed_form_plant, controller=ctl, trajectory=paper_trajectory(), t_final=0.002)
    r.info["peak"], r.info["missing"] = float("inf"), float("nan")
    path = r.save_npz(tmp_path / "timeseries.npz")
    with np.load(path, allow_pickle=False) as data:
        text = str(data["info"])
    info = json.loads(text, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert info["peak"] is None and info["missing"] is None


def test_a_users_own_summary_json_in_out_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.json").write_text('{"my": "notes"}')
    _no_design(monkeypatch)
    err = _cli_error(["run", "--out", str(out)], capsys)
    assert "summary.json" in err and "not the summary of a pinadapt run" in err, err
    assert (out / "summary.json").read_text() == '{"my": "notes"}'


def test_a_pinadapt_summary_in_out_may_be_replaced(tmp_path):
    import json

    from pinadapt.studies.experiment import check_replaceable

    (tmp_path / "summary.json").write_text(
        json.dumps({"robot": "two_link", "dof": 2, "bound_deg": 1.0, "met": True, "params": {}})
    )
    check_replaceable(tmp_path)  # no error
    (tmp_path / "summary.json").write_text("[1, 2]")
    with pytest.raises(PinadaptError, match="not the summary of a pinadapt run"):
        check_replaceable(tmp_path)


def test_mimic_joints_are_named_in_the_robot_description(tmp_path):
    from pathlib import Path

    from pinadapt.plant.robot import RobotModel

    src = (Path(__file__).resolve().parents[1] / "robots" / "two_link.urdf").read_text()
    marker = '<joint name="joint2" type="revolute">'
    assert marker in src
    urdf = tmp_path / "mimic.urdf"
    urdf.write_text(src.replace(marker, marker + '<mimic joint="joint1" multiplier="1" offset="0"/>', 1))
    d = RobotModel.from_urdf(urdf).describe()
    assert d["mimic_joints"] == {"joint2": "joint1"}
    assert any("independent joints" in n and "joint2 mimics joint1" in n for n in d["notes"]), d["notes"]


@pytest.mark.parametrize(
    ("toml", "expected"),
    [
        ("rates_hz = [1000, 1e308]\n", "rates_hz"),
        ("rates_hz = [1e-300]\n", "rates_hz"),
        ("bound_deg = 1e308\n", "bound_deg"),
        ("t_final_s = 1e6\nrates_hz = [1000]\n", "samples a run"),
    ],
)
def test_sweep_configs_with_absurd_rates_are_refused_at_load(tmp_path, toml, expected):
    from pinadapt.studies.sweep_config import load_config

    path = tmp_path / "c.toml"
    path.write_text(toml)
    with pytest.raises(PinadaptError, match=expected):
        load_config(path)


def test_an_entity_expanding_urdf_gives_an_error_line_of_sane_length(tmp_path, capsys):
    one = "&a0;" * 10
    ents = (
        '<!ENTITY a0 "'
        + "x" * 100
        + '">'
        + "".join(f'<!ENTITY a{i} "{one.replace("a0", f"a{i - 1}")}">' for i in range(1, 4))
    )
    urdf = tmp_path / "bomb.urdf"
    urdf.write_text(f'<?xml version="1.0"?><!DOCTYPE robot [{ents}]><robot name="&a3;"><link name="base"/></robot>')
    err = _cli_error(["run", "--robot", str(urdf), "--out", str(tmp_path / "o")], capsys)
    assert len(err) <= 2100 and "characters left out" in err, len(err)
