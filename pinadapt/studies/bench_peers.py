"""Peers for ``pinadapt bench``: the same closed loop simulated by Drake and by Robotics Toolbox for Python.

The work is the paper's case 1 in sampled data at 1 kHz: the two-link arm of
pinadapt's ``robots/two_link.urdf`` (parsed by each tool itself), from rest at
q = 0, following (87) for 2 s, under the same
:class:`~pinadapt.control.digital.DigitalController` (the same class and kernel, a
fresh one per run), its torque held between samples. Only the plant
integration and the simulator around it differ:

* **Drake** (``pip install drake``): a ``MultibodyPlant`` (continuous,
  ``time_step=0``) from the URDF; the controller a Python ``LeafSystem`` with
  a periodic discrete update at T whose discrete state (the held torque) is
  its output, wired to the plant's applied generalised force; run by
  ``Simulator`` with a ``SimulatorConfig``: RK3 with error control at a given
  accuracy (Drake's default: 1e-4), or RK3 at a fixed step.
* **Robotics Toolbox** (``pip install roboticstoolbox-python``): a ``Robot``
  from the same URDF (``URDF_read``); each sample period is one ``fdyn`` call
  over T with a torque function that returns the held torque (SciPy RK45 with
  its default tolerances), from the state where the last call ended.

Same work also means the same accuracy. So every simulator also *replays* a
fixed torque sequence (``torques``: the one pinadapt's closed loop applied)
open-loop; the benchmark compares the joint angles at the samples with a
reference (pinadapt's RK4 with 64 substeps per sample). Each peer first checks
that it simulates the same arm: its q̈(q, q̇, τ) at random states against
Pinocchio's ABA (``arm_check_max_abs``, rad/s²). A peer that is not installed
is skipped with a note.
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.plant.robot import RobotModel, shipped_urdf
from pinadapt.trajectories.base import Trajectory

FloatArray = NDArray[np.float64]

#: The pip package that brings each peer.
PEER_PACKAGES = {"drake": "drake", "rtb": "roboticstoolbox-python"}
_MODULES = {"drake": "pydrake", "rtb": "roboticstoolbox"}


def peer_available(name: str) -> bool:
    """True if the peer's package can be imported (``drake``: pydrake, ``rtb``: roboticstoolbox)."""
    return importlib.util.find_spec(_MODULES[name]) is not None


def window_error_deg(ts: FloatArray, e: FloatArray, window: tuple[float, float]) -> list[float]:
    """max |e_i| over samples with t in the window [deg]; ts shape (N,) [s], e shape (N, m) [rad]."""
    sel = (ts >= window[0] - 1e-9) & (ts <= window[1] + 1e-9)
    return np.degrees(np.abs(e[sel]).max(axis=0)).tolist()


def _arm_check(accel: Callable[[FloatArray, FloatArray, FloatArray], FloatArray], plant: RobotModel) -> float:
    """max |q̈_peer - q̈_pinocchio| over 20 random states [rad/s²]."""
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        q, v, tau = rng.uniform(-3, 3, plant.m), rng.uniform(-5, 5, plant.m), rng.uniform(-500, 500, plant.m)
        worst = max(worst, float(np.abs(accel(q, v, tau) - plant.forward_dynamics(q, v, tau)).max()))
    return worst


class _Loop:
    """One sample of the loop: the torque to hold from the measured (q, q̇), logging q and e."""

    def __init__(self, controller: RobustAdaptiveController, trajectory: Trajectory, rate_hz: float, torques: Any):
        self.T = 1.0 / rate_hz
        self.m = controller.layout.m
        self.digital = DigitalController(controller, self.T, kernel=controller.kernel)
        self.trajectory, self.torques = trajectory, torques
        self.ts: list[float] = []
        self.qs: list[FloatArray] = []
        self.es: list[FloatArray] = []

    def __call__(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        k = len(self.ts)
        d = self.trajectory.sample(t)
        self.ts.append(t)
        self.qs.append(np.array(q, dtype=np.float64))
        self.es.append(q - d[:, 0])
        if self.torques is not None:  # open-loop replay
            return np.asarray(self.torques[min(k, len(self.torques) - 1)], dtype=np.float64)
        x = np.empty(2 * self.m)
        x[0::2], x[1::2] = q, v
        return self.digital._step(x, d)

    def record(self, window: tuple[float, float]) -> dict[str, Any]:
        ts, es = np.array(self.ts), np.array(self.es)
        return {"samples": len(self.ts), "q": np.array(self.qs), "max_abs_error_deg": window_error_deg(ts, es, window)}


def drake_sampled(
    *,
    plant: RobotModel,
    controller: RobustAdaptiveController,
    trajectory: Trajectory,
    t_final: float,
    rate_hz: float,
    window: tuple[float, float],
    fixed_step: float | None = None,
    accuracy: float | None = None,
    torques: FloatArray | None = None,
) -> dict[str, Any]:
    """The sampled-data loop in Drake: RK3 at ``fixed_step`` [s], else with error control at ``accuracy``
    (None: Drake's default). ``torques`` shape (N, m) [N·m]: replay them instead of running the controller."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    loop = _Loop(controller, trajectory, rate_hz, torques)
    m = plant.m

    class AdaptiveController(LeafSystem):
        def __init__(self) -> None:
            super().__init__()
            self.x_in = self.DeclareVectorInputPort("state", 2 * m)
            held = self.DeclareDiscreteState(m)
            self.DeclarePeriodicDiscreteUpdateEvent(loop.T, 0.0, self._update)
            self.DeclareStateOutputPort("tau", held)

        def _update(self, context: Any, discrete_state: Any) -> None:
            s: Any = self.x_in.Eval(context)  # [q, q̇]
            discrete_state.get_mutable_vector().SetFromVector(loop(context.get_time(), s[:m], s[m:]))

    builder = DiagramBuilder()
    mbp: Any = builder.AddSystem(MultibodyPlant(0.0))
    Parser(mbp).AddModels(shipped_urdf("two_link"))
    mbp.WeldFrames(mbp.world_frame(), mbp.GetFrameByName("base"))
    mbp.Finalize()
    ctl: Any = builder.AddSystem(AdaptiveController())
    builder.Connect(mbp.get_state_output_port(), ctl.x_in)
    builder.Connect(ctl.get_output_port(0), mbp.get_applied_generalized_force_input_port())
    diagram = builder.Build()
    ctx = mbp.CreateDefaultContext()

    def accel(q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        mbp.SetPositions(ctx, q)
        mbp.SetVelocities(ctx, v)
        return np.asarray(np.linalg.solve(mbp.CalcMassMatrix(ctx), tau - mbp.CalcBiasTerm(ctx)))

    check = _arm_check(accel, plant)
    sim = Simulator(diagram)
    config = SimulatorConfig()
    if fixed_step is not None:
        config.use_error_control = False
        config.max_step_size = fixed_step
    elif accuracy is not None:
        config.accuracy = accuracy
    ApplySimulatorConfig(config, sim)
    sim.Initialize()
    started, cpu = time.perf_counter(), time.process_time()
    sim.AdvanceTo(t_final + 0.5 * loop.T)  # the update at t_final included, as in pinadapt's loop
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    integrator = sim.get_integrator()
    if fixed_step is not None:
        how = f"fixed step {fixed_step * 1e3:g} ms"
    else:
        how = f"accuracy {config.accuracy:g}" + (" (Drake's default)" if accuracy is None else "")
    scheme = {"runge_kutta3": "RK3"}.get(config.integration_scheme, config.integration_scheme)
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "integrator": f"Drake {scheme}, {how}",
        "steps": int(integrator.get_num_steps_taken()),
        "evaluations": int(integrator.get_num_derivative_evaluations()),
        "arm_check_max_abs": check,
        **loop.record(window),
    }


def rtb_sampled(
    *,
    plant: RobotModel,
    controller: RobustAdaptiveController,
    trajectory: Trajectory,
    t_final: float,
    rate_hz: float,
    window: tuple[float, float],
    torques: FloatArray | None = None,
) -> dict[str, Any]:
    """The sampled-data loop with Robotics Toolbox's ``fdyn``, one call per sample period
    (``torques``: replay them instead of running the controller)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import roboticstoolbox as rtb
        from roboticstoolbox.models.URDF.URDFRobot import URDF_read

        links, name, _ = URDF_read(str(shipped_urdf("two_link")))
        robot = rtb.Robot(links, name=name)
    check = _arm_check(lambda q, v, tau: np.asarray(robot.accel(q, v, tau)), plant)
    loop = _Loop(controller, trajectory, rate_hz, torques)
    n = int(np.floor(t_final * rate_hz + 1e-9))
    q, v = np.zeros(plant.m), np.zeros(plant.m)
    calls = 0
    started, cpu = time.perf_counter(), time.process_time()
    for k in range(n + 1):
        u = loop(k * loop.T, q, v)
        if k == n:
            break

        def held(_robot: Any, _t: float, _q: FloatArray, _qd: FloatArray, u: FloatArray = u) -> FloatArray:
            return u

        out = robot.fdyn(loop.T, q, held, qd0=v)
        q, v = np.asarray(out.q[-1]), np.asarray(out.qd[-1])
        calls += 1
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "integrator": "RTB fdyn, SciPy RK45 defaults, one call per sample",
        "steps": None,
        "evaluations": None,
        "fdyn_calls": calls,
        "arm_check_max_abs": check,
        **loop.record(window),
    }
