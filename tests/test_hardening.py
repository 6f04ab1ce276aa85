"""Hostile input and faults: nothing lost, nothing garbage, nothing hangs.

Each test here pins one guarantee of docs/guarantees.md: the public law refuses
wrong shapes and non-finite values before a kernel runs; a sweep file has one
writer; every output file is created under a unique name and renamed; a run's
directory never mixes two runs; every value has a sane range checked before the
work; JSON output is strict; nothing waits forever.
"""

from __future__ import annotations

import contextlib
import json
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from pinadapt import (
    DigitalController,
    NonFiniteError,
    OutputLayout,
    PinadaptError,
    RobustAdaptiveController,
    ShapeError,
    default_networks,
    paper_constants,
    paper_trajectory,
)
from pinadapt.cli import main
from pinadapt.errors import AssumptionError, DesignConstantError, PinadaptTypeError


def _strict(text: str):
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))


def _one_line_exit_2(argv, capsys) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("pinadapt: error: ") and "internal error" not in err, err
    return err


@pytest.fixture(scope="module")
def law_parts():
    traj = paper_trajectory()
    nets = default_networks(traj, n_f=16, n_b=4)
    return traj, nets


def _controller(nets, kernel: str) -> RobustAdaptiveController:
    if kernel == "compiled":
        pytest.importorskip("numba")
    return RobustAdaptiveController(paper_constants(1.0), nets, OutputLayout.manipulator(2), kernel=kernel)


# ------------------------------------------------------------------ the law's public entries
@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_weight_rate_refuses_wrong_shapes_and_non_finite_values_before_any_kernel(law_parts, kernel):
    traj, nets = law_parts
    ctl = _controller(nets, kernel)
    x, d, w = np.array([0.1, 0.0, 0.2, 0.0]), traj.sample(0.3), 0.01 * np.ones(ctl.n_weights)
    u, rate = ctl.weight_rate(x, d, w)
    assert u.shape == (2,) and rate.shape == (ctl.n_weights,) and np.isfinite(u).all()
    for args, needle in (
        ((x[:1], d, w), "x: expected shape (4,), got (1,)"),
        ((x, d, w[:1]), f"weights: expected shape ({ctl.n_weights},), got (1,)"),
        ((x, d[:1, :1], w), "desired: expected shape (2, 3), got (1, 1)"),
        ((x.reshape(2, 2), d, w), "x: expected shape (4,), got (2, 2)"),
    ):
        with pytest.raises(ShapeError, match=re.escape(needle)):
            ctl.weight_rate(*args)
        with pytest.raises(ShapeError):
            ctl.evaluate(*args)
    for bad in (np.nan, np.inf):
        for k in range(3):
            args = [x.copy(), d.copy(), w.copy()]
            args[k].flat[0] = bad
            with pytest.raises(NonFiniteError, match="expected finite values"):
                ctl.weight_rate(*args)
    with pytest.raises(PinadaptTypeError):
        ctl.weight_rate(np.array(["a", "b", "c", "d"]), d, w)
    # lists and other dtypes of the right shape are converted, as by terms()
    u2, _ = ctl.weight_rate(x.tolist(), d.astype(np.float32).astype(np.float64), w)
    np.testing.assert_allclose(u2, u)


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_a_non_finite_input_is_an_error_not_a_quiet_nan_torque(law_parts, kernel):
    traj, nets = law_parts
    ctl = _controller(nets, kernel)
    d = traj.sample(0.0)
    x = np.array([d[0, 0], d[0, 1], d[1, 0], d[1, 1]])  # on the trajectory: dead zone, θ̇ = 0
    w = np.zeros(ctl.n_weights)
    w[-1] = np.nan  # one weight of θ_0
    with pytest.raises(NonFiniteError, match="weights: expected finite values"):
        ctl.weight_rate(x, d, w)


# ------------------------------------------------------------------ adaptive-law terms against the paper
def _paper_terms(ctl: RobustAdaptiveController, x, d, w):
    """(53), (54a), (54b), (55), (56) written out from the paper, independently of pinadapt.control.law."""
    c = ctl.constants
    m = 2
    lam = np.asarray(c.lambda_vector(m))
    q, qd = x[0::2], x[1::2]
    e, ed = q - d[:, 0], qd - d[:, 1]
    S = ed + lam * e  # (8) for r_i = 2
    v = lam * ed - d[:, 2]  # (10)
    nS = float(np.linalg.norm(S))
    S_phi = max(nS - c.Phi, 0.0)  # (28)
    S1 = S / max(nS, c.Phi)  # (27)
    l_f = ctl.networks.f_layer.size
    Theta_f, theta_0 = w[: m * l_f].reshape(m, l_f), w[m * l_f :]
    zeta_f = ctl.networks.f_layer.features(x)
    zeta_0 = ctl.networks.mu.regressor(x, np.column_stack([d[:, 0], d[:, 1]]).ravel(), S / nS)
    f_hat = Theta_f @ zeta_f  # (47a)
    mu = float(theta_0 @ zeta_0)  # (47b)
    bracket = -c.k_s * nS - S1 @ f_hat - S1 @ v - c.sigma_v * np.linalg.norm(v) - c.sigma_f * np.linalg.norm(f_hat)
    u0 = mu / (mu**2 + c.delta_mu) * bracket  # (53)
    u_prime = bracket / (mu**2 + c.delta_mu)  # (55)
    lim = c.b_lower - c.psi_mu
    rho = 1.0 if abs(mu) <= lim - c.Delta else (0.0 if abs(mu) >= lim else (lim - abs(mu)) / c.Delta)  # (56)
    k_f = np.asarray(c.k_f_vector(m))
    theta_f_dot = (k_f * S * S_phi / (S_phi + c.Phi))[:, None] * zeta_f[None, :]  # (54a)
    sgn = 1.0 if c.mu_sign >= 0 else -1.0
    theta_0_dot = (  # (54b)
        c.k_mu * S_phi * u0 * zeta_0 + rho * c.k_mu * c.sigma_mu * S_phi * sgn * (abs(u0) + abs(u_prime)) * zeta_0
    )
    return S1 * u0, np.concatenate([theta_f_dot.ravel(), theta_0_dot]), u_prime, rho


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_theta_f_dot_theta_0_dot_and_u_prime_follow_equations_54a_54b_55(law_parts, kernel):
    traj, nets = law_parts
    ctl = _controller(nets, kernel)
    rng = np.random.default_rng(3)
    seen_rho = set()
    for k in range(8):
        d = traj.sample(0.1 * k)
        x = np.column_stack([d[:, 0] + 0.2 * rng.standard_normal(2), d[:, 1] + rng.standard_normal(2)]).ravel()
        w = 0.02 * rng.standard_normal(ctl.n_weights)
        w[ctl.n_f :] += 0.07 * k / 8  # μ̂ across the ramp of ρ
        u_ref, rate_ref, u_prime, rho = _paper_terms(ctl, x, d, w)
        u, rate = ctl.weight_rate(x, d, w)
        terms = ctl.terms(x, d, w)
        seen_rho.add(round(rho, 6))
        np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(rate[: ctl.n_f], rate_ref[: ctl.n_f], rtol=1e-10, atol=1e-12)  # θ̇_f (54a)
        np.testing.assert_allclose(rate[ctl.n_f :], rate_ref[ctl.n_f :], rtol=1e-10, atol=1e-12)  # θ̇_0 (54b)
        assert terms.u_prime == pytest.approx(u_prime, rel=1e-10)  # (55)
        assert terms.rho == pytest.approx(rho, abs=1e-12)  # (56)
    assert len(seen_rho) >= 2  # ρ took more than one value: the σ-modification term was exercised


# ------------------------------------------------------------------ sweep: one writer, rows counted on disk
def test_a_second_sweep_on_the_same_file_is_refused_while_the_first_holds_it(tmp_path, capsys):
    from pinadapt._atomic import exclusive_lock
    from pinadapt.errors import OutputLockedError

    out = tmp_path / "s.csv"
    out.write_text("precious\n")
    code = "import sys, time; from pinadapt._atomic import exclusive_lock\n"
    code += f"with exclusive_lock({str(out)!r}, 'x'):\n    print('held', flush=True); time.sleep(60)\n"
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        argv = ["sweep", "--n", "2", "--workers", "0", "--t-final", "0.3", "--out", str(out), "--resume"]
        err = _one_line_exit_2(argv, capsys)
        assert "is being written by another process" in err
        assert out.read_text() == "precious\n"  # untouched
        with pytest.raises(OutputLockedError), exclusive_lock(out, "--out"):
            pass
    finally:
        holder.kill()
        holder.wait()
    with exclusive_lock(out, "--out"):  # the lock went with the process
        pass


def test_the_sweep_report_counts_the_rows_in_the_file_not_in_memory(tmp_path, capsys, monkeypatch):
    import pinadapt.studies.sweep_store as store

    real = store.RowAppender.append

    def lossy(self, row):  # as if another process had replaced the file under this one
        if row["index"] != 1:
            real(self, row)

    monkeypatch.setattr(store.RowAppender, "append", lossy)
    out = tmp_path / "s.csv"
    code = main(["sweep", "--n", "2", "--workers", "0", "--t-final", "0.3", "--out", str(out)])
    text = capsys.readouterr().out
    assert sorted(store.read_sweep(out).rows) == [0]
    assert "1 of 2 rows" in text and "INCOMPLETE: 1 rows missing" in text
    assert code == 1  # not every row is there


def test_a_run_that_raises_inside_its_simulation_is_a_row_and_the_summary_still_prints(tmp_path, capsys, monkeypatch):
    import pinadapt.studies.sweep as sweep

    def broken(*args):
        raise OverflowError("cannot convert float infinity to integer")

    monkeypatch.setattr(sweep, "_simulate", broken)
    out = tmp_path / "s.csv"
    code = main(["sweep", "--n", "1", "--workers", "0", "--t-final", "0.3", "--out", str(out)])
    std = capsys.readouterr()
    assert "internal error" not in std.err and code == 1
    assert "worst case: run 0" in std.out and "Φ = n/a, λ = n/a, k_s = n/a" in std.out


def test_resume_with_an_n_below_the_rows_in_the_file_is_refused(tmp_path, capsys):
    from pinadapt.studies.sweep_store import read_sweep

    out = tmp_path / "s.csv"
    argv = ["sweep", "--seed", "4", "--workers", "0", "--t-final", "0.3", "--out", str(out)]
    code = main([*argv, "--n", "3"])
    rows = read_sweep(out).rows
    assert sorted(rows) == [0, 1, 2] and code == (0 if all(r["met"] for r in rows.values()) else 1)
    capsys.readouterr()
    err = _one_line_exit_2([*argv, "--n", "2", "--resume"], capsys)
    assert "has rows up to index 2: --n 2 is too small" in err
    assert main([*argv, "--n", "3", "--resume"]) == code  # --n equal to the rows: nothing to run, same verdict
    assert "running 0 on" in capsys.readouterr().out


# ------------------------------------------------------------------ atomic output
@pytest.fixture(scope="module")
def short_run():
    from pinadapt.studies.experiment import run_tracking

    return run_tracking(t_final=0.05, window=(0.02, 0.05), mode="sampled", rate_hz=1000.0)


def test_a_symlink_planted_at_a_temporary_name_is_never_followed(tmp_path, short_run):
    from pinadapt.studies.experiment import write_outputs
    from pinadapt.studies.sweep_store import write_sweep

    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    out = tmp_path / "run"
    out.mkdir()
    for name in ("summary.json.part", "timeseries.npz.part", "tracking_error.part.png", "rho.part.png"):
        (out / name).symlink_to(victim)
    write_outputs(short_run, out, figures=True)
    (tmp_path / "s.csv.part").symlink_to(victim)
    write_sweep(tmp_path / "s.csv", {"kinds": {"index": "int"}, "n": 1}, ["index"], [{"index": 0}])
    assert victim.read_text() == "keep me\n"
    assert _strict((out / "summary.json").read_text())["dof"] == 2
    leftovers = [p.name for p in tmp_path.rglob("*.part") if not p.is_symlink()]
    assert leftovers == []


def test_a_symlink_at_the_sweep_file_is_not_appended_through(tmp_path):
    from pinadapt.studies.sweep_store import RowAppender

    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    (tmp_path / "s.csv").symlink_to(victim)
    with pytest.raises(OSError):
        RowAppender(tmp_path / "s.csv", ["index"], {"index": "int"})
    assert victim.read_text() == "keep me\n"


def test_an_output_directory_never_holds_a_mix_of_two_runs(tmp_path, short_run, monkeypatch):
    import pinadapt.studies.experiment as experiment

    out = tmp_path / "run"
    experiment.write_outputs(short_run, out, figures=True)
    assert (out / "rho.png").exists()
    experiment.write_outputs(short_run, out, figures=False)  # --no-figures over an old run
    assert not list(out.glob("*.png")) and (out / "summary.json").exists()

    real = experiment.atomic_write_text

    def killed(path, text):
        raise KeyboardInterrupt  # as if killed after the time series, before the summary

    monkeypatch.setattr(experiment, "atomic_write_text", killed)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(KeyboardInterrupt):
        experiment.write_outputs(short_run, out, figures=False)
    after = {p.name: p.read_bytes() for p in out.iterdir()}  # the previous set, untouched; no temporary file left
    assert sorted(after) == ["summary.json", "timeseries.npz"] and after == before
    monkeypatch.setattr(experiment, "atomic_write_text", real)


def test_a_failed_write_leaves_no_temporary_file(tmp_path):
    from pinadapt._atomic import atomic_file

    with pytest.raises(RuntimeError), atomic_file(tmp_path / "x.bin") as fh:
        fh.write(b"half")
        raise RuntimeError("disk full")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ ranges, checked before the work
@pytest.fixture
def no_work(monkeypatch):
    """Make any simulation fail the test: the refusal must come before it."""
    import pinadapt.studies.experiment as experiment

    def forbidden(**kwargs):
        pytest.fail("the run started although its input was bad")

    monkeypatch.setattr(experiment, "simulate", forbidden)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["run", "--t-final", "1e308"], "--t-final: expected a number in (0, 86400] s"),
        (["run", "--rate", "1e308"], "--rate: expected a number in [1, 1e+06] Hz"),
        (["run", "--amplitude", "1e308"], "--amplitude: expected a number in (0, 360] deg"),
        (["rates", "--rates", "1e308"], "--rates: expected a number in [1, 1e+06] Hz"),
        (["bench", "--t-final", "1e308"], "--t-final: expected a number in (0, 86400] s"),
        (["sweep", "--n", "1", "--rates", "1e308", "--out", "{d}/s.csv"], "--rates: expected a number in"),
        (["sweep", "--n", "1000000000", "--out", "{d}/s.csv"], "--n: expected a whole number in [1, 1000000]"),
        (["bounds", "--fit-samples", "1"], "--fit-samples: expected a whole number >= 10"),
        (["design", "--dof", "1000000000"], "--dof: expected a whole number in [1, 100]"),
        (["run", "--lock", "joint1", "joint1"], "joint(s) joint1 named more than once"),
        (["run", "--t-final", "1", "--window", "0.5", "2"], "window = [0.5, 2.0] must be 0 <= t0 < t1 <= t_final"),
        (["run", "--t-final", "1", "--window", "0.8", "0.2"], "window = [0.8, 0.2] must be"),
        (["run", "--out", "{d}/a_file"], "--out directory"),
        (["bench", "--out", "{d}/dir.json"], "is a directory"),
        (["bounds", "--save-weights", "{d}/a_file/w.npz"], "is not a directory"),
        (["design", "--check", "{d}/latin1.json"], "not UTF-8 text"),
        (["design", "--check", "{d}/deep.json"], "nested too deeply"),
        (["design", "--check", "{d}/list.json"], "constants = 'list' must be a JSON object"),
        (["design", "--check", "{d}/summary.json"], "a summary without params.controller.constants"),
        (["sweep", "--n", "1", "--config", "{d}/latin1.toml", "--out", "{d}/s.csv"], "not UTF-8 text"),
    ],
)
def test_every_value_has_a_range_checked_before_any_work(argv, needle, tmp_path, capsys, no_work):
    (tmp_path / "a_file").write_text("")
    (tmp_path / "dir.json").mkdir()
    (tmp_path / "latin1.json").write_bytes(b'{"b_lower": "\xe9"}')
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (tmp_path / "list.json").write_text('{"constants": [1, 2]}')
    (tmp_path / "summary.json").write_text('{"params": {"controller": 3}}')
    (tmp_path / "latin1.toml").write_bytes(b'design = "r\xe9gle"\n')
    full = [a.format(d=tmp_path) for a in argv]
    started = time.process_time()  # CPU time: a loaded machine does not fail the budget
    assert needle in _one_line_exit_2(full, capsys)
    assert time.process_time() - started < 30.0
    assert not (tmp_path / "s.csv").exists()


@pytest.mark.parametrize(
    "argv", [["run", "--mode", "sampled", "--rate", "1e6", "--no-rate-rule"], ["run", "--t-final", "2000"]]
)
def test_a_run_with_an_absurd_sample_count_is_refused_at_once(argv, tmp_path, capsys):
    started = time.process_time()  # CPU time: a loaded machine does not fail the budget
    err = _one_line_exit_2([*argv, "--out", str(tmp_path / "o")], capsys)
    assert "at most 1e+06 recorded samples" in err and "GB" in err
    assert time.process_time() - started < 30.0 and not (tmp_path / "o").exists()


def test_a_run_shorter_than_one_output_step_completes(closed_form_plant):
    from pinadapt.sim.simulate import simulate

    traj, nets = paper_trajectory(), default_networks(paper_trajectory(), n_f=16, n_b=4)
    ctl = RobustAdaptiveController(paper_constants(1.0), nets, OutputLayout.manipulator(2))
    r = simulate(plant=closed_form_plant, controller=ctl, trajectory=traj, t_final=0.0005)
    assert r.completed and r.t.tolist() == [0.0, 0.0005]


def test_a_run_of_absurd_length_is_refused_before_it_allocates(closed_form_plant):
    from pinadapt.sim.simulate import simulate

    traj, nets = paper_trajectory(), default_networks(paper_trajectory(), n_f=16, n_b=4)
    ctl = RobustAdaptiveController(paper_constants(1.0), nets, OutputLayout.manipulator(2))
    started = time.process_time()  # CPU time: a loaded machine does not fail the budget
    with pytest.raises(DesignConstantError, match="recorded samples"):
        simulate(plant=closed_form_plant, controller=ctl, trajectory=traj, t_final=1e5)
    with pytest.raises(DesignConstantError, match="recorded samples"):
        simulate(
            plant=closed_form_plant,
            controller=ctl,
            trajectory=traj,
            t_final=2.0,
            mode="sampled",
            rate_hz=1e7,
            actuators=False,
        )
    assert time.process_time() - started < 1.0


# ------------------------------------------------------------------ strict JSON
def test_json_output_writes_null_for_numbers_that_do_not_exist(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "--t-final", "0.05", "--window", "0.02", "0.05", "--max-wall", "1e-9", "--no-figures"]
    code = main([*argv, "--json", "--out", str(out)])
    printed = _strict(capsys.readouterr().out)
    written = _strict((out / "summary.json").read_text())
    assert code == 1 and printed["met"] is False and "wall time" in printed["reason"]
    assert printed["max_abs_error_deg"] == [None, None] and written["max_abs_error_deg"] == [None, None]


def test_strict_json_turns_every_non_finite_number_into_null():
    from pinadapt._atomic import json_text

    value = {"a": float("nan"), "b": [np.inf, -np.inf, np.float64("nan"), 1.5], "c": np.array([np.nan, 2.0])}
    assert _strict(json_text(value)) == {"a": None, "b": [None, None, None, 1.5], "c": [None, 2.0]}


# ------------------------------------------------------------------ bounds of a singular plant
def test_a_non_finite_B_is_an_error_not_uniformly_positive_definite():
    from pinadapt.plant.bounds import estimate_b_bounds
    from pinadapt.plant.workspace import Workspace

    ws = Workspace(("a", "b"), np.array([-1.0, -1.0]), np.array([1.0, 1.0]), ("test", "test"))

    def singular(Q):
        B = np.tile(np.eye(2), (Q.shape[0], 1, 1))
        B[Q[:, 0] > 0.5] = np.nan  # M(q) singular there: M⁻¹ is NaN
        return B

    with pytest.raises(AssumptionError, match="not finite"):
        estimate_b_bounds(input_matrices=singular, workspace=ws, samples=2000, refine_starts=0)


# ------------------------------------------------------------------ nothing waits forever
def test_the_viewer_closes_when_no_browser_opens_it_within_the_view_timeout(two_link):
    pytest.importorskip("meshcat")
    from pinadapt.cli.main import get_argument_parser
    from pinadapt.viz.viewer import view_live

    args = get_argument_parser().parse_args(["run", "--view"])
    assert args.view_timeout == 120.0  # run --view ends by itself by default
    lines = []
    t = np.linspace(0.0, 0.1, 11)
    started = time.process_time()  # CPU time: a loaded machine does not fail the budget
    view_live(
        two_link,
        t=t,
        q=np.zeros((11, 2)),
        wait_timeout=0.5,
        hold=lambda: pytest.fail("played and held although no browser opened the page"),
        log=lines.append,
    )
    assert time.process_time() - started < 60.0
    assert any("no browser opened the page within 0.5 s" in line for line in lines), lines
    assert lines[-1] == "meshcat viewer: closed"


def test_run_ends_a_stiff_run_at_max_wall_and_says_so(tmp_path, capsys):
    started = time.process_time()  # CPU time: a loaded machine does not fail the budget
    code = main(
        [
            "run",
            "--mode",
            "continuous",
            "--no-actuator-limits",
            "--k-mu",
            "1e6",
            "--max-wall",
            "0.5",
            "--no-figures",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    text = capsys.readouterr().out
    assert code == 1 and "wall time" in text and "max_wall_s = 0.5 s" in text
    assert time.process_time() - started < 60.0


def test_a_wall_time_only_guard_has_no_state_limits():
    from pinadapt.sim.guard import RunGuard

    g = RunGuard.wall_time_only(5.0)
    far = np.array([1e6, -1e6])
    assert g.check(0.1, far, far, np.zeros(2), time.perf_counter()) is None
    assert "wall time" in g.check(0.1, far, far, np.zeros(2), time.perf_counter() - 10.0)


# ------------------------------------------------------------------ the fuzz test of the public API
def _fuzz_arrays():
    from hypothesis import strategies as st
    from hypothesis.extra import numpy as hnp

    shapes = st.sampled_from([(), (0,), (1,), (3,), (4,), (5,), (2, 2), (2, 3), (1, 1), (3, 2), (4, 1)])
    floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
    numeric = shapes.flatmap(
        lambda s: st.one_of(
            hnp.arrays(np.float64, s, elements=floats),
            hnp.arrays(np.float32, s, elements=st.floats(width=32, allow_nan=True, allow_infinity=True)),
            hnp.arrays(np.int64, s, elements=st.integers(-5, 5)),
            hnp.arrays(np.bool_, s),
            hnp.arrays(np.complex128, s, elements=st.complex_numbers(max_magnitude=10)),
        )
    )
    others = st.one_of(st.none(), st.text(max_size=3), st.just([1.0, "a"]), st.just({"x": 1}), floats)
    return st.one_of(numeric, numeric, others)


def _valid(value, shape) -> bool:
    return (
        isinstance(value, np.ndarray)
        and value.dtype.kind in "iuf"
        and value.shape == shape
        and bool(np.isfinite(value).all())
    )


def test_fuzz_the_law_never_returns_a_finite_torque_for_invalid_input_nor_raises_outside_pinadapt_error(law_parts):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    traj, nets = law_parts
    ctls = [_controller(nets, "numpy")]
    with contextlib.suppress(pytest.skip.Exception):
        ctls.append(_controller(nets, "compiled"))
    n = ctls[0].n_weights
    good = {"x": np.array([0.1, 0.0, 0.2, 0.0]), "desired": traj.sample(0.2), "weights": np.zeros(n)}
    shapes = {"x": (4,), "desired": (2, 3), "weights": (n,)}

    @settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
    @given(which=st.sampled_from(["x", "desired", "weights"]), value=_fuzz_arrays(), entry=st.integers(0, 4))
    def check(which, value, entry):
        args = dict(good)
        args[which] = value
        valid = _valid(value, shapes[which])
        for ctl in ctls:
            digital = DigitalController(ctl, 1e-3, gain_limit=False)
            calls = [
                lambda c=ctl: c.weight_rate(args["x"], args["desired"], args["weights"])[0],
                lambda c=ctl: c.terms(args["x"], args["desired"], args["weights"]).u,
            ]
            if which != "weights":
                calls.append(lambda d=digital: d.step(0.0, args["x"], args["desired"]))
            call = calls[entry % len(calls)]
            try:
                u = call()
            except PinadaptError:
                continue  # refused, as it must be for an invalid input
            except Exception as exc:  # pragma: no cover - the failure this test looks for
                pytest.fail(f"{type(exc).__name__} outside PinadaptError for {which}={value!r}: {exc}")
            assert valid, f"{which}={value!r} (invalid) gave a torque {u!r}"
            assert u.shape == (2,)

    check()


def test_fuzz_the_state_helpers_refuse_what_is_not_a_state():
    from hypothesis import given, settings

    from pinadapt.control.layout import manipulator_desired, manipulator_state

    @settings(max_examples=100, deadline=None, derandomize=True)
    @given(q=_fuzz_arrays(), v=_fuzz_arrays())
    def check(q, v):
        try:
            x = manipulator_state(q, v)
        except PinadaptError:
            return
        except Exception as exc:  # pragma: no cover
            pytest.fail(f"{type(exc).__name__} outside PinadaptError for q={q!r}, v={v!r}: {exc}")
        assert _valid(np.asarray(q), np.asarray(q).shape) and np.asarray(q).ndim == 1, (q, x)
        assert x.shape == (2 * np.asarray(q).size,)
        with contextlib.suppress(PinadaptError):
            manipulator_desired(q, v, v)

    check()


# ------------------------------------------------------------------ URDF numbers and meshes
def _two_link_variant(tmp_path, name, edit):
    from pinadapt.plant.robot import shipped_urdf

    path = tmp_path / f"{name}.urdf"
    path.write_text(edit(shipped_urdf("two_link").read_text()))
    return path


def _link2_inertia(values: str):
    return lambda text: re.sub(r'(<link name="link2">.*?<inertia )[^/]*/>', rf"\1{values}/>", text, flags=re.S)


@pytest.mark.parametrize(
    "edit,needle",
    [
        (lambda t: t.replace('<mass value="1.0"/>', '<mass value="abc"/>'), "mass = 'abc' is not a number"),
        (lambda t: t.replace('<mass value="1.0"/>', '<mass value="nan"/>'), "mass = 'nan' is not finite"),
        (lambda t: t.replace('<mass value="1.0"/>', '<mass value="-1"/>'), "mass = -1 kg is negative"),
        (
            lambda t: _link2_inertia('ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"')(
                t.replace('<mass value="2.0"/>', '<mass value="0"/>')
            ),
            "M(q) at the neutral pose is singular",
        ),
        (_link2_inertia('ixx="1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"'), "I_1 + I_2 >= I_3"),
        (lambda t: t.replace('type="revolute"', 'type="prismatic"', 1), "joint 'joint1' is prismatic"),
    ],
)
def test_urdf_masses_inertias_and_joint_types_are_checked_at_load(edit, needle, tmp_path, capsys, no_work):
    from pinadapt.errors import RobotModelError
    from pinadapt.plant.robot import RobotModel

    path = _two_link_variant(tmp_path, "arm", edit)
    with pytest.raises(RobotModelError, match=re.escape(needle)):
        RobotModel.load(str(path))
    assert needle in _one_line_exit_2(["run", "--robot", str(path), "--out", str(tmp_path / "o")], capsys)


def test_record_with_a_missing_mesh_fails_before_the_run_and_names_the_mesh(tmp_path, capsys, no_work):
    pytest.importorskip("meshcat")

    def one_mesh(text):
        i = text.index("<geometry>")
        return text[:i] + '<geometry><mesh filename="missing_part.stl"/>' + text[text.index("</geometry>", i) :]

    path = _two_link_variant(tmp_path, "meshy", one_mesh)
    argv = ["run", "--robot", str(path), "--record", str(tmp_path / "r.html"), "--out", str(tmp_path / "o")]
    err = _one_line_exit_2(argv, capsys)
    assert "no visual geometry" in err and "missing_part.stl" in err
    assert not (tmp_path / "r.html").exists() and not (tmp_path / "o").exists()


# ------------------------------------------------------------------ library calls with the wrong kind of value
@pytest.mark.parametrize(
    "call",
    [
        lambda: __import__("pinadapt").manipulator_state(None, None),
        lambda: __import__("pinadapt").manipulator_state("0.1", "0.2"),
        lambda: __import__("pinadapt").manipulator_state(["a", "b"], [0.0, 0.0]),
        lambda: __import__("pinadapt").manipulator_state(np.zeros((2, 2)), np.zeros((2, 2))),
        lambda: __import__("pinadapt").manipulator_desired([0.0, 0.1], [0.0], [0.0, 0.0]),
    ],
)
def test_wrong_kinds_of_value_are_a_pinadapt_error(call):
    with pytest.raises(PinadaptError):
        call()


def test_extreme_values_print_no_numpy_warning(tmp_path, capsys):
    import warnings

    argv = ["run", "--lambda", "1e300", "--t-final", "0.05", "--window", "0.02", "0.05", "--no-figures"]
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        code = main([*argv, "--out", str(tmp_path / "o")])
    std = capsys.readouterr()
    assert code == 1 and "RuntimeWarning" not in std.err, std.err
    assert [str(w.message) for w in seen if issubclass(w.category, RuntimeWarning)] == []


@pytest.mark.parametrize(
    "call",
    [
        lambda r: r.forward_dynamics(np.zeros(1), np.zeros(2), np.zeros(2)),
        lambda r: r.forward_dynamics("a", np.zeros(2), np.zeros(2)),
        lambda r: r.inverse_dynamics(np.zeros(2), np.zeros(2), np.zeros(5)),
        lambda r: __import__("pinadapt").Sinusoid(amplitude=[1, "a"], frequency=1.0),
        lambda r: __import__("pinadapt").Sinusoid(amplitude=[1, 2], frequency=[1.0, 2, 3]),
        lambda r: __import__("pinadapt").paper_constants("a"),
        lambda r: __import__("pinadapt").OutputLayout(("a",)),
    ],
)
def test_raw_numpy_and_pinocchio_errors_become_pinadapt_errors(call, two_link):
    with pytest.raises(PinadaptError):
        call(two_link)


def test_a_long_run_on_a_terminal_shows_a_progress_bar_of_simulated_time():
    from pinadapt.cli.run import PROGRESS_AFTER_S, _ProgressGuard

    guard = _ProgressGuard.for_run(600.0, 2.0)
    object.__setattr__(guard, "_tty", True)  # as on a terminal
    q = np.zeros(2)
    assert guard.check(0.5, q, q, q, time.perf_counter()) is None and guard._bar is None  # a short run: no bar
    assert guard.check(1.25, q, q, q, time.perf_counter() - PROGRESS_AFTER_S - 1.0) is None
    assert guard._bar is not None and guard._bar.total == 2.0 and guard._bar.n == pytest.approx(1.25)
    guard.close()
    quiet = _ProgressGuard.for_run(600.0, 2.0)
    object.__setattr__(quiet, "_tty", False)  # not a terminal (a pipe, a log): never a bar
    quiet.check(1.0, q, q, q, time.perf_counter() - 100.0)
    assert quiet._bar is None and quiet.describe()["max_wall_s"] == 600.0
