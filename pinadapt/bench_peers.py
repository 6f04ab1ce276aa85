"""Peers for ``pinadapt bench``: the same closed loop simulated by Drake and by Robotics Toolbox for Python.

The work is the paper's case 1 in sampled data at 1 kHz: the two-link arm of
pinadapt's ``robots/two_link.urdf`` (parsed by each tool itself), from rest at
q = 0, following (87) for 2 s, under the same
:class:`~pinadapt.digital.DigitalController` (the same object type, the same
kernel, a fresh one per run), its torque held between samples. Only the plant
integration and the simulator around it differ:

* **Drake** (``pip install drake``): a ``MultibodyPlant`` (continuous,
  ``time_step=0``) from the URDF, the controller a Python ``LeafSystem`` with
  a periodic discrete update at T whose discrete state (the held torque) is
  its output, fed to the plant's applied generalised force, run by
  ``Simulator``. Two integrator settings: Drake's default (RK3 with error
  control, accuracy 1e-4, ``SimulatorConfig()``), and RK3 at the fixed step
  h = T/substeps, pinadapt's own RK4 step (matched work: the same number of
  steps, 3 evaluations each against RK4's 4).
* **Robotics Toolbox** (``pip install roboticstoolbox-python``): a ``Robot``
  from the same URDF (``URDF_read``); each sample period is one ``fdyn`` call
  over T with a torque function that returns the held torque (SciPy RK45,
  its default), from the state where the last one ended.

Each peer first checks that it simulates the same arm: its q̈(q, q̇, τ) at
random states against Pinocchio's ABA (reported as ``arm_check_max_abs``).
A peer that is not installed is skipped with a note.
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt.controller import RobustAdaptiveController
from pinadapt.digital import DigitalController
from pinadapt.robot import RobotModel, shipped_urdf
from pinadapt.trajectory import Trajectory

FloatArray = NDArray[np.float64]

#: The pip package that brings each peer.
PEER_PACKAGES = {"drake": "drake", "rtb": "roboticstoolbox-python"}


def peer_available(name: str) -> bool:
    """True if the peer's package can be imported (``drake``: pydrake, ``rtb``: roboticstoolbox)."""
    module = {"drake": "pydrake", "rtb": "roboticstoolbox"}[name]
    return importlib.util.find_spec(module) is not None


def _window_error_deg(ts: FloatArray, e: FloatArray, window: tuple[float, float]) -> list[float]:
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


def drake_sampled(
    *,
    plant: RobotModel,
    controller: RobustAdaptiveController,
    trajectory: Trajectory,
    t_final: float,
    rate_hz: float,
    fixed_step: float | None,
    window: tuple[float, float],
) -> dict[str, Any]:
    """The sampled-data loop in Drake; ``fixed_step`` [s] None: Drake's default integrator."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    T = 1.0 / rate_hz
    m = plant.m
    digital = DigitalController(controller, T, kernel=controller.kernel)
    log: list[tuple[float, FloatArray]] = []

    class AdaptiveController(LeafSystem):
        def __init__(self) -> None:
            super().__init__()
            self.x_in = self.DeclareVectorInputPort("state", 2 * m)
            held = self.DeclareDiscreteState(m)
            self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, self._update)
            self.DeclareStateOutputPort("tau", held)

        def _update(self, context: Any, discrete_state: Any) -> None:
            t = context.get_time()
            s: Any = self.x_in.Eval(context)  # [q, q̇]
            x = np.empty(2 * m)
            x[0::2], x[1::2] = s[:m], s[m:]
            d = trajectory.sample(t)
            log.append((t, s[:m] - d[:, 0]))
            discrete_state.get_mutable_vector().SetFromVector(digital._step(x, d))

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
        M = mbp.CalcMassMatrix(ctx)
        return np.asarray(np.linalg.solve(M, tau - mbp.CalcBiasTerm(ctx)))

    check = _arm_check(accel, plant)
    sim = Simulator(diagram)
    config = SimulatorConfig()
    if fixed_step is not None:
        config.use_error_control = False
        config.max_step_size = fixed_step
    ApplySimulatorConfig(config, sim)
    sim.Initialize()
    started = time.perf_counter()
    sim.AdvanceTo(t_final)
    wall = time.perf_counter() - started
    integrator = sim.get_integrator()
    ts = np.array([t for t, _ in log])
    es = np.array([e for _, e in log])
    return {
        "wall_s": wall,
        "integrator": f"{config.integration_scheme}, "
        + (f"error control, accuracy {config.accuracy:g}" if fixed_step is None else f"fixed step {fixed_step:g} s"),
        "steps": int(integrator.get_num_steps_taken()),
        "evaluations": int(integrator.get_num_derivative_evaluations()),
        "samples": len(log),
        "max_abs_error_deg": _window_error_deg(ts, es, window),
        "arm_check_max_abs": check,
    }


def rtb_sampled(
    *,
    plant: RobotModel,
    controller: RobustAdaptiveController,
    trajectory: Trajectory,
    t_final: float,
    rate_hz: float,
    window: tuple[float, float],
) -> dict[str, Any]:
    """The sampled-data loop with Robotics Toolbox's ``fdyn``, one call per sample period."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import roboticstoolbox as rtb
        from roboticstoolbox.models.URDF.URDFRobot import URDF_read

        links, name, _ = URDF_read(str(shipped_urdf("two_link")))
        robot = rtb.Robot(links, name=name)
    check = _arm_check(lambda q, v, tau: np.asarray(robot.accel(q, v, tau)), plant)
    T = 1.0 / rate_hz
    m = plant.m
    digital = DigitalController(controller, T, kernel=controller.kernel)
    n = int(np.floor(t_final * rate_hz + 1e-9))
    q, v = np.zeros(m), np.zeros(m)
    ts: FloatArray = np.arange(n + 1, dtype=np.float64) * T
    es, evaluations = np.empty((n + 1, m)), 0
    started = time.perf_counter()
    for k in range(n + 1):
        x = np.empty(2 * m)
        x[0::2], x[1::2] = q, v
        d = trajectory.sample(ts[k])
        es[k] = q - d[:, 0]
        u = digital._step(x, d)
        if k == n:
            break

        def held(_robot: Any, _t: float, _q: FloatArray, _qd: FloatArray, u: FloatArray = u) -> FloatArray:
            return u

        out = robot.fdyn(T, q, held, qd0=v)
        q, v = np.asarray(out.q[-1]), np.asarray(out.qd[-1])
        evaluations += 1
    wall = time.perf_counter() - started
    return {
        "wall_s": wall,
        "integrator": "fdyn: SciPy RK45 (default tolerances), one call per sample period",
        "steps": None,
        "evaluations": None,
        "samples": n + 1,
        "fdyn_calls": evaluations,
        "max_abs_error_deg": _window_error_deg(ts, es, window),
        "arm_check_max_abs": check,
    }
