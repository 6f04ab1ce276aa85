"""How fast pinadapt runs: the library function behind ``pinadapt bench`` (it writes nothing).

:func:`run_benchmark` measures, with BLAS limited to one thread (one core):

1. **Controller step** (``DigitalController.step``, the public call with its
   checks) in a closed loop at 1 kHz: median, p99, p99.9, max and mean in µs
   over every step, for the compiled kernel (at least ``step_samples`` =
   100k steps, in runs of ``steps`` samples from rest) and the numpy reference
   (``repeats`` runs of ``steps``) (:mod:`pinadapt.control.kernels`). Each
   controller is warmed up first and the garbage collector is off while
   timing, as in the real-time loop. Robots: the two-link arm
   with the paper's case 1 (its trajectory (87), from rest at q = 0); UR5
   (6 joints) and Panda (7, fingers locked) with gravity, following
   :func:`home_sinusoid` from rest at q_d(0). UR5 and Panda use the paper's
   constants and :func:`~pinadapt.design.placement.default_networks`: the cost of a
   step depends on the sizes, not on the values (their designs are the
   any-arm issue's).
2. **Closed-loop simulation** of the paper's 2 s case
   (:func:`~pinadapt.studies.experiment.run_tracking`, as ``pinadapt run`` does it),
   continuous (solve_ivp RK45) and sampled-data at 1 kHz (ZOH, RK4 with 4
   substeps): the median wall time of ``repeats`` runs and the real-time
   factor 2 s / wall.
3. **``pinadapt bounds``' sampling stage**: configurations per second of
   :func:`~pinadapt.plant.bounds.estimate_b_bounds` (no refinement), two-link and Panda.
4. **Peers** (:mod:`pinadapt.studies.bench_peers`): the sampled-data 1 kHz case in
   Drake and in Robotics Toolbox for Python, with the ratio of their wall time
   to pinadapt's.

5. **The controller object** (:func:`controller_object_times`): ``ArmController.step`` of
   ``pinadapt.setup("two_link").make_controller()``, what a user's loop calls (velocity filter,
   blended reference, conditioning, feedforward, command filter, drive limits), interleaved with the
   bare law's ``DigitalController.step`` on the same law; median and p99 of each, their ratio, and the
   whole closed loop's wall time per simulated second.

6. **The step-time contract**: the compiled step's memory (tracemalloc: net
   growth and transient peak; numba's own allocations when its statistics are
   on), the bare sampled loop (step and hold, nothing recorded) against
   ``simulate(mode="sampled")``, ``pinadapt run --mode sampled --rate 1000``'s
   recorded ``wall_time_s``, and ``import pinadapt`` in a fresh interpreter.

Every table carries the machine (CPU model, cores, numpy's BLAS and its
threads) and ``os.getloadavg()`` before and after: on a shared machine the
load is part of the figure.
"""

from __future__ import annotations

import gc
import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_info, threadpool_limits

from pinadapt._validate import positive
from pinadapt.control import kernels, warmup
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.control.layout import OutputLayout, manipulator_state
from pinadapt.control.sensing import Sensing
from pinadapt.design.paper import paper_constants
from pinadapt.design.placement import default_networks
from pinadapt.errors import DesignConstantError
from pinadapt.plant.robot import RobotModel
from pinadapt.sim.simulate import simulate
from pinadapt.sim.zoh import HoldIntegrator, acceleration_function
from pinadapt.studies import bench_peers
from pinadapt.studies.experiment import RUN_DEFAULTS
from pinadapt.trajectories.base import Sinusoid, Trajectory, paper_trajectory

FloatArray = NDArray[np.float64]

#: The speed targets (printed with the tables).
TARGETS: dict[str, float] = {
    "step_us_two_link": 30.0,
    "step_us_panda": 80.0,
    "sampled_1khz_wall_s": 0.1,
    "step_max_us": 200.0,
    "simulate_over_bare": 1.2,
    "run_sampled_wall_s": 0.12,
    "import_s": 0.3,
    "object_over_law": 1.5,
    "drake_ratio": 1.5,
    "rtb_ratio": 10.0,
}
ROBOTS = ("two_link", "ur5", "panda")
PEERS = ("drake", "rtb")
RATE_HZ = 1000.0


def machine_info() -> dict[str, Any]:
    """CPU model, cores, Python, numpy and its BLAS (with threads), numba, Pinocchio, and the load."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu)
    except OSError:
        pass
    blas = [
        {
            **{k: lib.get(k) for k in ("internal_api", "version", "num_threads", "architecture")},
            "package": os.path.basename(os.path.dirname(str(lib.get("filepath", "")))),  # numpy.libs, scipy.libs
        }
        for lib in threadpool_info()
        if lib.get("user_api") == "blas"
    ]
    import pinocchio

    mod = kernels.compiled_module()
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "blas": blas,
        "numba": None if mod is None else __import__("numba").__version__,
        "pinocchio": pinocchio.__version__,
        "openblas_env": {k: os.environ[k] for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE") if k in os.environ},
        "threads_used": 1,
    }


def home_sinusoid(robot: RobotModel, *, amplitude: float = 0.3, frequency: float = 0.5) -> Sinusoid:
    """q_d = home + a cos(2π f t): home the middle of each joint's limits, a <= 0.2 × its range [rad]."""
    home = 0.5 * (robot.lower_limit + robot.upper_limit)
    amp = np.minimum(amplitude, 0.2 * (robot.upper_limit - robot.lower_limit))
    return Sinusoid(amplitude=amp, frequency=frequency, offset=home)


def _setup(name: str) -> tuple[RobotModel, Trajectory, FloatArray]:
    robot = RobotModel.load(name)
    if name == "two_link":
        return robot, paper_trajectory(), np.zeros(robot.m)
    traj = home_sinusoid(robot)
    return robot, traj, traj.sample(0.0)[:, 0].copy()


def _percentiles(samples_us: FloatArray) -> dict[str, float]:
    p50, p99, p999 = np.percentile(samples_us, [50.0, 99.0, 99.9])
    return {
        "median_us": float(p50),
        "p99_us": float(p99),
        "p999_us": float(p999),
        "max_us": float(np.max(samples_us)),
        "mean_us": float(np.mean(samples_us)),
    }


def step_times(*, robot: str, kernel: str, steps: int, repeats: int, pause_s: float = 0.0) -> dict[str, Any]:
    """Time ``DigitalController.step`` in a closed loop at 1 kHz (see the module docstring, item 1).

    ``repeats`` runs of ``steps`` samples from rest, each controller warmed up first
    (:func:`~pinadapt.control.warmup.warm_up` with it: no step compiles or loads a kernel);
    Python's garbage collector is off while the steps are timed, as in
    :func:`~pinadapt.realtime.loop.run_loop`. ``pause_s``: sleep between runs (under SCHED_FIFO,
    so that Linux's real-time throttling, 50 ms in every second of real-time use, never lands
    inside a timed run).
    """
    plant, traj, q0 = _setup(robot)
    ctl = RobustAdaptiveController(
        paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(plant.m), kernel=kernel
    )
    T = 1.0 / RATE_HZ
    hold = HoldIntegrator(acceleration_function(plant), plant.m, T / 4, 4)
    times, cpu_times = np.empty((repeats, steps)), np.empty((repeats, steps))
    adapting = 0
    signatures = warmup.compiled_signatures()
    gc_was_enabled = gc.isenabled()
    for r in range(repeats):
        digital = DigitalController(ctl, T, kernel=kernel)
        if pause_s > 0.0:
            time.sleep(pause_s)
        warmup.warm_up(digital)
        if r == 0:
            signatures = warmup.compiled_signatures()
        q, v = q0.copy(), np.zeros(plant.m)
        gc.disable()
        try:
            for k in range(steps):
                t = k * T
                x, d = manipulator_state(q, v), traj.sample(t)
                started, cpu = time.perf_counter_ns(), time.thread_time_ns()
                u = digital.step(t, x, d)
                times[r, k] = time.perf_counter_ns() - started
                cpu_times[r, k] = time.thread_time_ns() - cpu
                adapting += digital.last is not None and digital.last.s_phi > 0.0
                q, v = hold(q, v, u, t)
        finally:
            if gc_was_enabled:
                gc.enable()
    return {
        "robot": robot,
        "dof": plant.m,
        "weights": ctl.n_weights,
        "kernel": "compiled" if digital.compiled else "numpy",
        "steps": steps * repeats,
        "adapting_fraction": adapting / (steps * repeats),
        **_percentiles(times.ravel() / 1e3),
        "cpu_median_us": float(np.median(cpu_times) / 1e3),
        "cpu_max_us": float(np.max(cpu_times) / 1e3),
        "compiled_while_timed": warmup.compiled_signatures() - signatures,
        "gc_disabled": True,
    }


_SETUPS: dict[str, Any] = {}


def _design(robot: str) -> Any:
    """``pinadapt.setup(robot)``, designed once per process (no pickle: the design is rebuilt, not loaded)."""
    if robot not in _SETUPS:
        from pinadapt.design.setup import setup

        _SETUPS[robot] = setup(robot)
    return _SETUPS[robot]


def controller_object_times(
    *,
    robot: str = "two_link",
    calls: int = 20_000,
    warm_up_calls: int = 2_000,
    t_final: float = 2.0,
    repeats: int = 3,
) -> dict[str, Any]:
    """What a user's loop pays: ``ArmController.step`` (its filters included) beside the bare law's step.

    The controller is ``pinadapt.setup(robot).make_controller()`` (its sensing, reference blend,
    conditioning, feedforward, command filter and drive limits), run in a closed loop at its rate on the
    set-up's arm through the sensors of its sensing (delay, encoder, noise) and the drive; the bare law
    is a :class:`DigitalController` of the same law and settings (compiled kernel), fed at each sample
    what the controller's law was fed (z = P q, ż = P q̇_f, P y_d, computed outside the timing); a
    second copy of the controller on its numpy path (the reference the compiled sample reproduces,
    :mod:`pinadapt.deploy._fast`) gets the same measurements. The three calls are timed interleaved,
    sample by sample, after ``warm_up_calls`` untimed samples, with the garbage collector off. Also:
    the whole closed loop (``pinadapt.simulate`` of the controller, sensors, drive and RK4 plant
    included) in wall seconds per simulated second: the median of ``repeats`` runs of ``t_final`` s.
    """
    from pinadapt.plant.actuators import actuator_model
    from pinadapt.sim.closed_loop import simulate_controller
    from pinadapt.sim.sensors import SensorModel

    s = _design(robot)
    ctrl = s.make_controller()
    numpy_ctrl = s.make_controller()  # the same controller on its numpy path (the reference of the compiled sample)
    numpy_ctrl._use_compiled = False
    T = ctrl.sample_time
    bare = DigitalController(
        ctrl.law,
        T,
        kappa=ctrl.kappa,
        input_delay=ctrl.sensing.delay_samples,
        gain_bound=ctrl.gain_bound,
        kernel="compiled" if kernels.compiled_module() is not None else "numpy",
    )
    warmup.warm_up(bare)
    plant = s.robot
    m = plant.m
    hold = HoldIntegrator(acceleration_function(plant), m, T / 4, 4)
    drive = actuator_model(plant.effort_limit)
    sensors = SensorModel(ctrl.sensing, T, seed=0)
    P = ctrl.loop.scale
    n = int(calls) + int(warm_up_calls)
    a_ns, b_ns, c_ns = np.empty(n), np.empty(n), np.empty(n)
    q = np.asarray(s.q0 if s.q0 is not None else ctrl.trajectory.sample(0.0)[:, 0], dtype=np.float64).copy()
    v = np.zeros(m)
    sensors.reset(q, v)
    pending = [np.zeros(m) for _ in range(ctrl.sensing.delay_samples)]
    tau_prev = np.zeros(m)
    xz = np.empty(2 * m)
    clock = time.perf_counter_ns
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for k in range(n):
            t = k * T
            q_m, v_m = sensors.measure(q, v)
            started = clock()
            tau = ctrl.step(t, q_m, v_m)
            a_ns[k] = clock() - started
            started = clock()
            numpy_ctrl.step(t, q_m, v_m)
            c_ns[k] = clock() - started
            xz[0::2] = P @ q_m
            xz[1::2] = P @ ctrl.velocity_filter._y
            dz = P @ ctrl.reference.sample(t)
            started = clock()
            bare.step(t, xz, dz)
            b_ns[k] = clock() - started
            pending.append(tau)
            applied = drive.apply(pending.pop(0), tau_prev, T)
            tau_prev = applied
            q, v = hold(q, v, applied, t)
    finally:
        if gc_was_enabled:
            gc.enable()
    w = int(warm_up_calls)
    a_us, b_us, c_us = a_ns[w:] / 1e3, b_ns[w:] / 1e3, c_ns[w:] / 1e3
    sim_t = float(t_final)
    walls = []
    for _ in range(max(1, int(repeats))):
        started_s = time.perf_counter()
        simulate_controller(ctrl, plant=plant, t_final=sim_t)
        walls.append(time.perf_counter() - started_s)
    obj = _percentiles(a_us)
    law_row = _percentiles(b_us)
    return {
        "robot": robot,
        "dof": m,
        "calls": int(calls),
        "warm_up_calls": int(warm_up_calls),
        "controller": {**obj, "call": "ArmController.step(t, q, qdot)"},
        "bare_law": {**law_row, "call": "DigitalController.step(t, x, desired)", "compiled": bare.compiled},
        "controller_numpy": {**_percentiles(c_us), "call": "ArmController.step, numpy path"},
        "compiled_sample": ctrl._fast is not None,
        "ratio_median": obj["median_us"] / law_row["median_us"],
        "ratio_p99": obj["p99_us"] / law_row["p99_us"],
        "limited_fraction": ctrl.loop.limited_samples / max(ctrl.loop.samples, 1),
        "closed_loop": {
            "call": f"pinadapt.simulate(ctrl, plant=setup.robot, t_final={sim_t:g})",
            "simulated_s": sim_t,
            "wall_s_per_simulated_s": float(np.median(walls)) / sim_t,
            "all_wall_s": walls,
        },
    }


def step_allocations(*, robot: str = "two_link", steps: int = 10_000) -> dict[str, Any]:
    """Memory of ``DigitalController.step`` (compiled) over ``steps`` steps after warm-up, by tracemalloc.

    ``net_bytes``: traced memory after the steps minus before (0: nothing kept, no leak);
    ``peak_transient_bytes``: the largest traced memory above the start during the steps
    (the step's short-lived output arrays); ``blocks_per_step``: Python memory blocks allocated
    per step (tracemalloc's count, released by the next step). numba's own allocations are not
    seen by tracemalloc: ``kernel`` has them from a fresh interpreter with numba's statistics on
    (:func:`kernel_allocations`); ``nrt_allocations_per_step`` is the same in this process when
    ``NUMBA_NRT_STATS=1`` is set, else None.
    """
    import tracemalloc

    _, traj, _ = _setup(robot)
    m = traj.m
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(m))
    digital = DigitalController(ctl, 1.0 / RATE_HZ)
    if not warmup.warm_up(digital):
        return {"robot": robot, "skipped": "numba not available"}
    x, d = manipulator_state(traj.sample(0.1)[:, 0] + 0.01, np.zeros(m)), traj.sample(0.1)
    for _ in range(100):
        digital.step(0.0, x, d)
    nrt = _nrt_allocations(lambda: [digital.step(0.0, x, d) for _ in range(1000)])
    kernel = kernel_allocations()
    gc_was_enabled = gc.isenabled()
    gc.disable()
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        snap0 = tracemalloc.take_snapshot()
        tracemalloc.reset_peak()
        for _ in range(steps):
            digital.step(0.0, x, d)
        _, peak = tracemalloc.get_traced_memory()
        snap1 = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
        if gc_was_enabled:
            gc.enable()
    here = {tracemalloc.__file__}
    stats = [st for st in snap1.compare_to(snap0, "filename") if st.traceback[0].filename not in here]
    return {
        "robot": robot,
        "steps": steps,
        "net_bytes": int(sum(st.size_diff for st in stats)),
        "peak_transient_bytes": int(peak - base),
        "nrt_allocations_per_step": nrt,
        "kernel": kernel,
        "measured_with": "tracemalloc (Python and numpy allocations); numba NRT statistics for the kernel",
    }


def _nrt_allocations(work: Callable[[], Any]) -> float | None:
    """numba runtime allocations per step of ``work`` (1000 steps); None when numba's statistics are off."""
    try:
        from numba.core.runtime import rtsys

        before = rtsys.get_allocation_stats()
        work()
        after = rtsys.get_allocation_stats()
    except (ImportError, RuntimeError):
        return None
    return (after.alloc - before.alloc) / 1000.0


def kernel_allocations() -> dict[str, Any]:
    """numba's allocations per compiled step, measured in a fresh interpreter with ``NUMBA_NRT_STATS=1``.

    numba's dispatcher wraps every array argument of a call in a fresh reference-counted
    structure (one allocation each, freed on return); ``in_kernel_body`` is what the step
    allocates beyond those: 0 means its arithmetic allocates nothing (every scratch array
    is the controller's ``work``, allocated once).
    """
    import json
    import subprocess
    import sys

    code = "from pinadapt.studies.benchmark import _nrt_probe; _nrt_probe()"
    env = {**os.environ, "NUMBA_NRT_STATS": "1"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    try:
        out: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        return {"skipped": f"probe failed: {proc.stderr.strip()[-300:]}"}
    return out


def _nrt_probe() -> None:
    """Print (JSON) numba's allocations per ``DigitalController.step`` and its array arguments (see above)."""
    import json

    from numba.core.runtime import rtsys

    _, traj, _ = _setup("two_link")
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
    digital = DigitalController(ctl, 1.0 / RATE_HZ)
    warmup.warm_up(digital)
    x, d = manipulator_state(np.array([0.1, 0.2]), np.array([0.0, 0.1])), traj.sample(0.1)
    for _ in range(100):
        digital.step(0.0, x, d)
    before = rtsys.get_allocation_stats()
    for _ in range(1000):
        digital.step(0.0, x, d)
    after = rtsys.get_allocation_stats()
    per_step = (after.alloc - before.alloc) / 1000.0
    assert digital._kernel_args is not None
    law, est = digital._kernel_args
    state = kernels.estimator_state(digital.estimator, 2)
    arrays = sum(
        isinstance(a, np.ndarray) for a in (x, d, digital.weights, *law, *est, *state, np.empty(1), digital._work)
    )
    row = {"allocations_per_step": per_step, "array_arguments": arrays, "in_kernel_body": per_step - arrays}
    print(json.dumps(row))


def bare_loop_time(*, t_final: float = 2.0) -> float:
    """Wall time [s] of the paper's sampled case at 1 kHz as a bare loop: step, hold, nothing recorded.

    The same work as ``simulate(mode="sampled")`` (:func:`simulation_times`) without the
    library's entry: its checks, records and result; the ratio of the two is its overhead.
    """
    plant = RobotModel.load("two_link")
    traj = paper_trajectory()
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
    T = 1.0 / RATE_HZ
    n = math.floor(t_final * RATE_HZ + 1e-9) + 1
    warmup.warm_up()
    started = time.perf_counter()
    digital = DigitalController(ctl, T)
    hold = HoldIntegrator(acceleration_function(plant), 2, T / RUN_DEFAULTS["substeps"], RUN_DEFAULTS["substeps"])
    q, v = np.zeros(2), np.zeros(2)
    for k in range(n):
        t = k * T
        u = digital.step(t, manipulator_state(q, v), traj.sample(t))
        if k < n - 1:
            q, v = hold(q, v, u, t)
    return time.perf_counter() - started


def run_command_wall(*, repeats: int) -> dict[str, Any]:
    """``pinadapt run --mode sampled --rate 1000``'s recorded ``wall_time_s`` (fresh processes, median)."""
    import json
    import subprocess
    import sys
    import tempfile

    walls, cpus = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as out:
            cmd = [sys.executable, "-m", "pinadapt", "run", "--mode", "sampled", "--rate", "1000"]
            proc = subprocess.run(
                [*cmd, "--no-figures", "--json", "--out", out], capture_output=True, text=True, timeout=600
            )
            summary = json.loads(proc.stdout)
            walls.append(float(summary["wall_time_s"]))
            cpus.append(float(summary["params"]["simulation"].get("cpu_time_s", float("nan"))))
    return {
        "command": "pinadapt run --mode sampled --rate 1000",
        "wall_time_s": float(np.median(walls)),
        "cpu_time_s": float(np.median(cpus)),
        "all": walls,
    }


def clock_gaps(*, seconds: float = 2.0, threshold_us: float = 200.0) -> dict[str, Any]:
    """The machine's own stall floor: the largest gap between two reads of the clock in a busy loop.

    A loop that does nothing but read ``time.perf_counter`` sees every pause
    the operating system or the hypervisor makes (preemption, interrupts, a
    virtual machine's stolen time). No code timed on this machine can show a
    maximum below this floor, so the step's ``max_us`` is read against it.
    """
    import gc
    import time

    was = gc.isenabled()
    gc.disable()
    try:
        start = prev = time.perf_counter()
        reads, largest, over = 0, 0.0, 0
        while prev - start < seconds:
            now = time.perf_counter()
            gap = now - prev
            prev = now
            reads += 1
            if gap > largest:
                largest = gap
            if gap > threshold_us * 1e-6:
                over += 1
    finally:
        if was:
            gc.enable()
    return {
        "seconds": float(seconds),
        "reads": reads,
        "max_gap_us": largest * 1e6,
        "threshold_us": float(threshold_us),
        "gaps_over_threshold": over,
    }


def import_time(*, repeats: int) -> dict[str, Any]:
    """``import pinadapt`` in fresh interpreters: wall time (best of ``repeats``) and ``-X importtime``'s total."""
    import subprocess
    import sys

    code = "import time; t = time.perf_counter(); import pinadapt; print(time.perf_counter() - t)"
    walls = [
        float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout)
        for _ in range(repeats)
    ]
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import pinadapt"], capture_output=True, text=True, timeout=120
    )
    rows = [ln.split("|") for ln in proc.stderr.splitlines() if ln.startswith("import time:") and "|" in ln]
    total = next((int(r[1]) for r in rows if r[2].strip() == "pinadapt"), None)
    heavy = sorted(((int(r[1]), r[2].strip()) for r in rows[:-1] if r[1].strip().isdigit()), reverse=True)[:5]
    return {
        "wall_s": min(walls),
        "all_s": walls,
        "importtime_total_s": None if total is None else total / 1e6,
        "largest_cumulative": [{"module": name, "s": us / 1e6} for us, name in heavy],
    }


def simulation_times(*, mode: str, kernel: str, repeats: int, t_final: float = 2.0) -> dict[str, Any]:
    """Wall time of the paper's 2 s case with ``pinadapt run``'s settings, the median of ``repeats`` runs."""
    plant = RobotModel.load("two_link")
    traj = paper_trajectory()
    ctl = RobustAdaptiveController(
        paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2), kernel=kernel
    )
    settings = {k: RUN_DEFAULTS[k] for k in ("substeps", "method", "rtol", "atol", "max_step", "output_dt")}
    walls, cpus, result = [], [], None
    for _ in range(repeats):
        cpu = time.process_time()
        result = simulate(
            plant=plant,
            controller=ctl,
            trajectory=traj,
            mode=mode,
            rate_hz=RATE_HZ,
            t_final=t_final,
            actuators=False,  # the paper's law on the unlimited arm: the bare loop it is compared with has no drive
            **settings,
        )
        cpus.append(time.process_time() - cpu)
        walls.append(result.info["wall_time_s"])
    if result is None:
        raise DesignConstantError("repeats", repeats, ">= 1")
    wall = float(np.median(walls))
    info = result.info
    return {
        "case": "continuous" if mode == "continuous" else f"sampled {RATE_HZ / 1000:g} kHz",
        "mode": mode,
        "kernel": "compiled" if ctl.compiled else "numpy",
        "sim_time_s": info["sim_time_s"],
        "wall_s": wall,
        "wall_all_s": walls,
        "cpu_s": float(np.median(cpus)),
        "real_time_factor": info["sim_time_s"] / wall,
        "integrator": info.get("solver") or info.get("plant_integrator"),
        "nfev": info.get("nfev"),
        "max_abs_error_deg": _window_error(result.e, result.window(t_final / 2, t_final)),
    }


def _window_error(e: FloatArray, window: Any) -> list[float]:
    """max |e_i| over the steady-state window [deg] (the summary's figure)."""
    return np.degrees(np.abs(e[window]).max(axis=0)).tolist()


def bounds_rate(*, robot: str, samples: int, repeats: int) -> dict[str, Any]:
    """Configurations per second of ``pinadapt bounds``' sampling stage (best of ``repeats``)."""
    from pinadapt.plant.bounds import estimate_b_bounds
    from pinadapt.plant.workspace import robot_input_matrices, robot_workspace

    plant = RobotModel.load(robot)
    ws, B_of = robot_workspace(plant), robot_input_matrices(plant)
    rates = [
        estimate_b_bounds(input_matrices=B_of, workspace=ws, samples=samples, refine_starts=0).rate_per_s
        for _ in range(repeats)
    ]
    return {"robot": robot, "dof": plant.m, "samples": samples, "configurations_per_s": float(max(rates))}


#: Drake's settings in the peer table: its default, tighter accuracies, and pinadapt's step (matched steps).
DRAKE_CONFIGS: tuple[dict[str, float], ...] = ({}, {"accuracy": 1e-6}, {"accuracy": 1e-8}, {"fixed_step": 0.25e-3})
#: RK4 substeps per sample of the reference solution the replays are compared with.
REFERENCE_SUBSTEPS = 64


def _replay(plant: RobotModel, torques: FloatArray, T: float, substeps: int) -> FloatArray:
    """q at the samples (N, m) [rad] from rest at 0 with ``torques`` (N, m) [N·m] held, by RK4."""
    hold = HoldIntegrator(acceleration_function(plant), plant.m, T / substeps, substeps)
    q, v = np.zeros(plant.m), np.zeros(plant.m)
    out = np.empty_like(torques)
    for k in range(len(torques)):
        out[k] = q
        q, v = hold(q, v, torques[k], k * T)
    return out


def _error_deg(q: FloatArray, q_ref: FloatArray) -> float:
    n = min(len(q), len(q_ref))
    return float(np.degrees(np.abs(q[:n] - q_ref[:n]).max()))


def peer_times(*, peers: Sequence[str], repeats: int, t_final: float = 2.0) -> list[dict[str, Any]]:
    """The sampled-data 1 kHz case in pinadapt and each installed peer (:mod:`pinadapt.studies.bench_peers`).

    Each row: wall time of the closed loop (median of ``repeats``; RTB once), max |e| in the
    window, and ``integration_error_deg``: the largest |q - q_ref| at the samples when the
    simulator replays pinadapt's torque sequence open-loop, q_ref from RK4 with
    :data:`REFERENCE_SUBSTEPS` substeps. ``ratio`` = row wall / pinadapt's (default substeps).
    """
    plant = RobotModel.load("two_link")
    traj = paper_trajectory()
    ctl = RobustAdaptiveController(paper_constants(1.0), default_networks(traj), OutputLayout.manipulator(2))
    T, window = 1.0 / RATE_HZ, (t_final / 2, t_final)
    rows: list[dict[str, Any]] = []
    q_ref: FloatArray | None = None
    torques: FloatArray | None = None
    for sub in (int(RUN_DEFAULTS["substeps"]), 1):
        walls, cpus, result = [], [], None
        for _ in range(repeats):
            cpu = time.process_time()
            result = simulate(
                plant=plant,
                controller=ctl,
                trajectory=traj,
                t_final=t_final,
                mode="sampled",
                rate_hz=RATE_HZ,
                substeps=sub,
                actuators=False,  # as the bare loop
                sensing=Sensing.exact(),  # the integrators are compared on one smooth run of the paper's law
            )
            cpus.append(time.process_time() - cpu)
            walls.append(result.info["wall_time_s"])
        assert result is not None
        if torques is None:
            torques = result.u
            q_ref = _replay(plant, torques, T, REFERENCE_SUBSTEPS)
        assert q_ref is not None
        rows.append(
            {
                "simulator": "pinadapt",
                "integrator": f"pinadapt RK4, {sub} step{'s' if sub > 1 else ''} per sample",
                "wall_s": float(np.median(walls)),
                "wall_all_s": walls,
                "cpu_s": float(np.median(cpus)),
                "steps": sub * (len(result.t) - 1),
                "max_abs_error_deg": bench_peers.window_error_deg(result.t, result.e, window),
                "integration_error_deg": _error_deg(_replay(plant, torques, T, sub), q_ref),
            }
        )
    assert torques is not None and q_ref is not None
    common: dict[str, Any] = {
        "plant": plant,
        "controller": ctl,
        "trajectory": traj,
        "t_final": t_final,
        "rate_hz": RATE_HZ,
        "window": window,
    }
    runs: list[tuple[str, Callable[..., dict[str, Any]], dict[str, Any], int]] = []
    if "drake" in peers:
        runs += [("drake", bench_peers.drake_sampled, dict(cfg), repeats) for cfg in DRAKE_CONFIGS]
    if "rtb" in peers:
        runs.append(("rtb", bench_peers.rtb_sampled, {}, 1))
    for peer, fn, cfg, n in runs:
        if not bench_peers.peer_available(peer):
            if not any(r.get("simulator") == peer for r in rows):
                rows.append(
                    {"simulator": peer, "skipped": f"not installed: pip install {bench_peers.PEER_PACKAGES[peer]}"}
                )
            continue
        results = [fn(**common, **cfg) for _ in range(n)]
        replay = fn(**common, **cfg, torques=torques)
        row = {"simulator": peer, **results[-1]}
        del row["q"]
        row["wall_s"] = float(np.median([r["wall_s"] for r in results]))
        row["wall_all_s"] = [r["wall_s"] for r in results]
        row["cpu_s"] = float(np.median([r["cpu_s"] for r in results]))
        row["integration_error_deg"] = _error_deg(replay["q"], q_ref)
        rows.append(row)
    base, base_cpu = rows[0]["wall_s"], rows[0]["cpu_s"]
    for row in rows:
        if "wall_s" in row:
            row["ratio"] = row["wall_s"] / base  # > 1: slower than pinadapt with its default substeps
            row["cpu_ratio"] = row["cpu_s"] / base_cpu
    return rows


def same_work(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Pair each pinadapt row with each peer's fastest setting at least as accurate (integration error),
    or, if none is, its most accurate one; and with the peer's default setting. Ratios are wall (CPU)
    time of the peer row over the pinadapt row's; a ratio above 1 means pinadapt is faster."""
    out = []
    ours = [r for r in rows if r.get("simulator") == "pinadapt"]
    for peer, target in (("drake", TARGETS["drake_ratio"]), ("rtb", TARGETS["rtb_ratio"])):
        theirs = [r for r in rows if r.get("simulator") == peer and "wall_s" in r]
        for mine in ours if theirs else []:
            fair = [r for r in theirs if r["integration_error_deg"] <= mine["integration_error_deg"]]
            picks = [
                ("at least as accurate, fastest", min(fair, key=lambda r: r["wall_s"]))
                if fair
                else ("none as accurate; the most accurate", min(theirs, key=lambda r: r["integration_error_deg"]))
            ]
            default = next((r for r in theirs if "default" in r["integrator"]), None)
            if default is not None and default is not picks[0][1]:
                picks.append(("the peer's default", default))
            for how, r in picks:
                ratio = r["wall_s"] / mine["wall_s"]
                out.append(
                    {
                        "pinadapt": mine["integrator"],
                        "peer": r["integrator"],
                        "match": how,
                        "ratio": ratio,
                        "cpu_ratio": r["cpu_s"] / mine["cpu_s"],
                        "error_ratio": r["integration_error_deg"] / max(mine["integration_error_deg"], 1e-300),
                        "target": target,
                        "met": ratio >= target,
                    }
                )
    return out


def run_benchmark(
    *,
    robots: Sequence[str] = ROBOTS,
    steps: int = 2000,
    repeats: int = 3,
    peers: Sequence[str] = PEERS,
    bounds_samples: int = 100_000,
    reference: bool = True,
    t_final: float = 2.0,
    progress: Callable[[str], None] | None = None,
    step_samples: int = 100_000,
    contract: bool = True,
    rt_priority: int = 0,
    object_calls: int = 20_000,
) -> dict[str, Any]:
    """Run every measurement of the module docstring; returns plain data (JSON-ready).

    Args:
        robots: robots for the controller step (names for :meth:`RobotModel.load`).
        steps: closed-loop samples per step-time run; repeats: runs per measurement.
        peers: peers to run (``"drake"``, ``"rtb"``); a missing one is skipped with a note.
        bounds_samples: configurations per ``bounds`` run.
        reference: also time the numpy reference kernel.
        t_final: simulated time of the simulation cases and the peers [s] (the paper's 2 s).
        progress: called with a short line before each measurement.
        step_samples: steps per compiled step-time row (in runs of ``steps``), >= 100k for the contract.
        contract: also measure the step-time contract's other figures: allocations, the bare
            loop, ``pinadapt run``'s wall time and ``import pinadapt`` (fresh processes).
        rt_priority: time the controller step under SCHED_FIFO at this priority, as a real-time
            loop runs (:mod:`pinadapt.realtime.sched`; 0, the default: the ordinary scheduler).
            The timing loop does not block, so it holds one core for its duration.
        object_calls: timed calls of the controller object's step beside the bare law's
            (:func:`controller_object_times`; it designs the two-link set-up first); 0: skip.
    """
    for name, value in (
        ("steps", steps),
        ("repeats", repeats),
        ("bounds_samples", bounds_samples),
        ("step_samples", step_samples),
    ):
        if int(value) < 1:
            raise DesignConstantError(name, value, ">= 1")
    t_final = positive(t_final, "t_final")
    unknown = sorted(set(peers) - set(PEERS))
    if unknown:
        raise DesignConstantError("peers", unknown, f"a subset of {PEERS}")
    for robot in robots:  # a bad name fails now, not after minutes of measuring
        RobotModel.load(robot)
    say = progress or (lambda _line: None)
    load_before = list(os.getloadavg())
    started = time.perf_counter()
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        compiled = warmup.warm_up()
        warm = time.perf_counter() - t0
        kinds = (["compiled"] if compiled else []) + (["numpy"] if reference or not compiled else [])
        loads: dict[str, list[float]] = {}

        def section(name: str) -> None:
            loads[name] = list(os.getloadavg())  # each table carries the load it was measured under
            say(name)

        section("controller_step")
        step_scheduler, restore = "ordinary scheduler", None
        if int(rt_priority) > 0:
            from pinadapt.realtime.sched import realtime_priority

            step_scheduler, restore = realtime_priority(int(rt_priority))
        compiled_runs = max(1, -(-int(step_samples) // int(steps)))  # ceil: at least step_samples steps
        step_rows = [
            step_times(
                robot=robot,
                kernel=kind,
                steps=int(steps),
                repeats=compiled_runs if kind == "compiled" else int(repeats),
                pause_s=0.1 if restore is not None else 0.0,
            )
            for robot in robots
            for kind in kinds
        ]
        if restore is not None:
            restore()
        if int(object_calls) > 0:
            section("controller_object")
            object_row: dict[str, Any] = controller_object_times(
                calls=int(object_calls),
                warm_up_calls=min(2_000, int(object_calls)),
                t_final=t_final,
                repeats=int(repeats),
            )
        else:
            object_row = {"skipped": "not asked for"}
        section("simulation")
        sim_rows = [
            simulation_times(mode=mode, kernel=kind, repeats=int(repeats), t_final=t_final)
            for mode in ("continuous", "sampled")
            for kind in kinds
        ]
        if contract and compiled:
            section("contract")
            bare = [bare_loop_time(t_final=t_final) for _ in range(int(repeats))]
            sampled = next(r for r in sim_rows if r["mode"] == "sampled" and r["kernel"] == "compiled")
            contract_rows: dict[str, Any] = {
                "allocations": step_allocations(),
                "bare_loop_wall_s": float(np.median(bare)),
                "bare_loop_all_s": bare,
                "simulate_wall_s": sampled["wall_s"],
                "simulate_over_bare": sampled["wall_s"] / float(np.median(bare)),
                "run": run_command_wall(repeats=int(repeats)),
                "import": import_time(repeats=max(3, int(repeats))),
                "clock_gaps": clock_gaps(),
            }
        else:
            contract_rows = {"skipped": "numba not available" if contract else "not asked for"}
        section("bounds")
        bounds_rows = [
            bounds_rate(robot=r, samples=int(bounds_samples), repeats=int(repeats)) for r in ("two_link", "panda")
        ]
        section("peers")
        peer_rows = peer_times(peers=peers, repeats=int(repeats), t_final=t_final)
    return {
        "machine": machine_info(),
        "load_before": load_before,
        "load_after": list(os.getloadavg()),
        "load_at_start_of": loads,
        "total_wall_s": time.perf_counter() - started,
        "kernel_warm_up_s": warm,
        "settings": {
            "t_final_s": t_final,
            "steps": steps,
            "repeats": repeats,
            "step_samples": step_samples,
            "step_scheduler": step_scheduler,
            "rate_hz": RATE_HZ,
            "bounds_samples": bounds_samples,
            "substeps": RUN_DEFAULTS["substeps"],
            "blas_threads": 1,
        },
        "targets": TARGETS,
        "controller_step": step_rows,
        "controller_object": object_row,
        "contract": contract_rows,
        "simulation": sim_rows,
        "bounds": bounds_rows,
        "peers": peer_rows,
        "same_work": same_work(peer_rows),
        "reference": f"RK4, {REFERENCE_SUBSTEPS} substeps per sample (integration_error_deg)",
    }
