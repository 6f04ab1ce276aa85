"""Closed-loop simulation of a second-order plant under the robust adaptive law.

Two modes:

* ``"continuous"``: the paper's setting. The ODE state is z = [q, q̇, θ]
  (the weights are part of it) and ``scipy.integrate.solve_ivp`` integrates
  it with error control. The soft-projection phase of (54b) is stiff
  (rates of order k_μ·1e6/s right after t = 0). With the default
  k_μ = 0.01 an explicit error-controlled method (RK45, the default of
  ``pinadapt run``) is fastest: 31 k evaluations for the paper's 2 s case.
  With large k_μ use ``method="LSODA"`` or ``"BDF"`` (stiff; their
  finite-difference Jacobian costs one evaluation per state, ~900 here).
* ``"sampled"``: a digital loop. A :class:`~pinadapt.control.digital.DigitalController`
  is called every T = 1/rate seconds; its torque is held (zero-order hold)
  while the plant is integrated over [t_k, t_k + T) by ``substeps`` classical
  Runge-Kutta (RK4) steps. Options of a real loop: measurement noise
  (``noise=(σ_q, σ_q̇)``, white Gaussian, seeded; the controller sees the noisy
  state, the result records the true one) and ``delay_samples`` d: the torque
  computed at t_k reaches the plant at t_{k+d} (d = 1: one sample of
  computational latency). The controller is told d (``input_delay``).

No non-finite torque reaches the plant: a NaN/inf output of the law ends the
run (``completed = False``, the reason in ``failure``) before it is applied.
An optional :class:`~pinadapt.sim.guard.RunGuard` ends a run whose state leaves
Ω (|e_i|, |q̇_i| too large) or that exceeds its wall-time budget.

The plant is any object with ``forward_dynamics(q, q̇, τ)`` and ``m``
(:mod:`pinadapt.plant.base`). The controller is any
:class:`~pinadapt.control.interface.Controller` (the paper's law or a
baseline); in sampled mode the paper's law runs as a
:class:`~pinadapt.control.digital.DigitalController` and any other law as a
:class:`~pinadapt.control.interface.ForwardEulerLoop`. The controller sees
only x = [q_1, q̇_1, ...] and the desired sample. ``input_limit`` ends a run
whose input blows up (|u_i| reaches the limit), keeping the run up to then.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from pinadapt._validate import as_array, positive
from pinadapt.control.controller import ControlTerms, RobustAdaptiveController
from pinadapt.control.digital import DEFAULT_KAPPA, DigitalController
from pinadapt.control.interface import Controller, ForwardEulerLoop
from pinadapt.control.layout import manipulator_state
from pinadapt.control.sensing import Sensing
from pinadapt.deploy.controller import ArmController
from pinadapt.errors import DesignConstantError, NonFiniteError, PinadaptError
from pinadapt.plant.actuators import ActuatorModel, default_drive
from pinadapt.plant.base import Plant, plant_engine
from pinadapt.sim.guard import GuardTrippedError, RunGuard
from pinadapt.sim.loop_conditions import LoopConditions, loop_conditions
from pinadapt.sim.result import SimulationResult
from pinadapt.sim.sensors import SensorModel
from pinadapt.sim.zoh import HoldIntegrator, acceleration_function
from pinadapt.trajectories.base import Trajectory
from pinadapt.trajectories.blend import blended

FloatArray = NDArray[np.float64]
Disturbance = Callable[[float, FloatArray, FloatArray], FloatArray]

MODES = ("continuous", "sampled")

#: The most samples one run may record (t_final/output_dt in continuous mode, t_final·rate_hz
#: sampled); a run above it is refused before any work. A recorded sample costs about
#: 400 + 500·m bytes (the law's terms at it): 1e6 samples of the two-link arm are ~1.4 GB.
MAX_SAMPLES = 1_000_000


def _drive_of(plant: Plant, actuators: ActuatorModel | bool | None) -> ActuatorModel | None:
    """The sampled loop's drive: the one given, the plant's default (None/True), or none (False)."""
    if isinstance(actuators, ActuatorModel):
        return actuators
    if actuators is False:
        return None
    return default_drive(plant)


def simulate(
    *,
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    t_final: float,
    q0: ArrayLike | None = None,
    qdot0: ArrayLike | None = None,
    mode: str = "continuous",
    rate_hz: float = 1000.0,
    substeps: int = 4,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float = 1e-3,
    output_dt: float = 1e-3,
    torque_limit: ArrayLike | None = None,
    disturbance: Disturbance | None = None,
    weights0: ArrayLike | None = None,
    noise: tuple[float, float] | None = None,
    delay_samples: int | None = None,
    seed: int | None = None,
    gain_limit: bool = True,
    input_limit: float | None = None,
    guard: RunGuard | None = None,
    actuators: ActuatorModel | bool | None = None,
    blend_s: float | None = None,
    scale: ArrayLike | None = None,
    filter_time: float = 0.0,
    adaptation: str = "frozen",
    wrap_digital: bool | None = None,
    sensing: Sensing | None = None,
    arm_controller: ArmController | None = None,
    feedforward: float = 0.0,
    kappa: float | None = None,
    gain_bound: float | None = None,
) -> SimulationResult:
    """Run the closed loop from rest (or q0, q̇0) for t_final seconds.

    Args:
        plant: q̈ = plant.forward_dynamics(q, q̇, τ).
        controller: the law (any :class:`~pinadapt.control.interface.Controller`);
            its layout must be a manipulator's (r_i = 2).
        trajectory: y_d(t) with order >= 2.
        t_final: duration [s].
        q0: initial joint positions, shape (m,) [rad]; default zeros.
        qdot0: initial joint velocities, shape (m,) [rad/s]; default zeros.
        mode: ``"continuous"`` or ``"sampled"``.
        rate_hz: control rate in sampled mode [Hz].
        substeps: RK4 steps per control period in sampled mode.
        method, rtol, atol, max_step: solve_ivp settings (continuous mode).
        output_dt: spacing of the recorded samples in continuous mode [s];
            in sampled mode every control sample is recorded.
        torque_limit: per-joint |τ| limit [N·m], shape (m,); None = no limit.
        disturbance: τ_ext(t, q, q̇) [N·m] added to the torque at the plant.
        weights0: initial θ; default zero.
        noise: sampled mode: standard deviations (σ_q [rad], σ_q̇ [rad/s]) of
            white Gaussian measurement noise on q and q̇; None = exact.
        delay_samples: sampled mode: samples between computing a torque and
            applying it, >= 0.
        seed: seed of the noise generator; None with noise draws one (it is
            recorded in ``info["seed"]``).
        gain_limit: sampled mode: the ZOH gain limit of
            :class:`~pinadapt.control.digital.DigitalController` (default on).
        input_limit: end the run when some |u_i| reaches this [N·m] (the input
            blew up); the run up to then is kept. None = no limit.
        guard: end the run when the state leaves Ω or the wall time runs out
            (:class:`~pinadapt.sim.guard.RunGuard`); None = no guard.
        actuators: sampled mode: the arm's drive (:class:`~pinadapt.plant.actuators.ActuatorModel`,
            effort and torque-rate limits) applied to every command. None (default) or True:
            the plant's own, its ``effort_limit`` [N·m] and 10 × effort per second (a plant
            without effort limits is refused: give a model, or False); False: the unlimited
            arm. Continuous mode has no actuator model: None, False or ``enforced=False``
            (the paper's idealised arm).
        blend_s: the controller's reference starts at the initial state and blends into
            the trajectory over this many seconds (:class:`~pinadapt.trajectories.blend.BlendedStart`);
            None or 0 = the unblended start. The recorded error is against the trajectory.
        scale, filter_time, adaptation: sampled mode: the law runs in z = P q
            (``scale`` = P) behind a command low-pass (``filter_time`` [s]) and
            knows the actuator's limits (:class:`~pinadapt.control.actuated.ActuatedLoop`);
            the controller must then have been designed in z.
        wrap_digital: use :class:`~pinadapt.control.actuated.ActuatedLoop`; default:
            when ``actuators`` or ``scale`` is given.
        sensing: sampled mode: the loop's sensing (:class:`~pinadapt.control.sensing.Sensing`):
            the plant's measurements (:mod:`pinadapt.sim.sensors`), the latency and the
            controller's velocity filter. Default ``Sensing()`` (one sample of delay, an 18-bit
            encoder with noise, the finite-difference velocity low-passed at 100 Hz);
            ``Sensing.exact()`` is the ideal loop. ``delay_samples`` and ``noise``, when given,
            change the delay and add white Gaussian noise on top.
        arm_controller: sampled mode: the controller object to run
            (:class:`~pinadapt.deploy.controller.ArmController`, e.g. ``Setup.make_controller()``);
            ``controller`` must then be its law. Default: one is built from the arguments above.
        feedforward, kappa, gain_bound: sampled mode, for the controller built here: the learned
            feedforward c_ff, the gain limit's κ and its gain bound ḡ (:mod:`pinadapt.design.margins`).

    Returns:
        A :class:`SimulationResult`; ``completed`` is False (with ``failure``)
        if the state left the finite range or the guard's Ω, the law's output
        was not finite (it is not applied), or the solver failed.
    """
    m = plant.m
    layout = controller.layout
    if layout.relative_degrees != (2,) * m:
        raise DesignConstantError("controller layout", layout.relative_degrees, f"a manipulator's (2,)*{m}")
    if trajectory.m != m or trajectory.order < 2:
        raise DesignConstantError("trajectory", f"m={trajectory.m}, order={trajectory.order}", f"m={m}, order>=2")
    if mode not in MODES:
        raise DesignConstantError("mode", mode, f"one of {MODES}")
    limited = actuators is True or (isinstance(actuators, ActuatorModel) and actuators.enforced)
    if mode == "continuous" and (limited or scale is not None):
        raise DesignConstantError(
            "actuators/scale",
            "continuous mode",
            "sampled mode (the drive is a sampled device); continuous mode "
            "is the paper's idealised arm: actuators None, False or enforced=False",
        )
    actuators = _drive_of(plant, actuators) if mode == "sampled" else None
    t_final = positive(t_final, "t_final")
    check_sample_count(t_final=t_final, mode=mode, rate_hz=rate_hz, output_dt=output_dt, m=m)
    q_init = np.zeros(m) if q0 is None else as_array(q0, (m,), "q0")
    v_init = np.zeros(m) if qdot0 is None else as_array(qdot0, (m,), "qdot0")
    w_init = (
        controller.initial_weights() if weights0 is None else as_array(weights0, (controller.n_weights,), "weights0")
    )
    limit = None if torque_limit is None else as_array(torque_limit, (m,), "torque_limit")
    if mode != "sampled":  # continuous time is the exact state: the sensing model is the sampled loop's
        sensing = None
    else:
        sensing = Sensing() if sensing is None else sensing
        if arm_controller is not None:
            sensing = arm_controller.sensing
        if delay_samples is not None and arm_controller is None:
            sensing = sensing.with_delay(delay_samples)
        elif delay_samples is not None and arm_controller is not None and delay_samples != sensing.delay_samples:
            raise DesignConstantError(
                "delay_samples",
                delay_samples,
                f"the controller's own latency ({sensing.delay_samples} samples, arm_controller.sensing) or None",
            )
    loop = loop_conditions(
        mode=mode,
        noise=noise,
        delay_samples=(sensing.delay_samples if sensing is not None else (delay_samples or 0)),
        seed=seed,
    )
    u_stop = None if input_limit is None else positive(input_limit, "input_limit")
    warm = _warm_kernels(controller) if mode == "sampled" else 0.0  # not part of the run's wall time
    started, cpu_started = time.perf_counter(), time.process_time()
    if mode == "continuous":
        out = _continuous(
            plant,
            controller,
            trajectory,
            t_final,
            q_init,
            v_init,
            w_init,
            method,
            rtol,
            atol,
            positive(max_step, "max_step"),
            positive(output_dt, "output_dt"),
            limit,
            disturbance,
            u_stop,
            guard,
            blended(trajectory, q_init, v_init, blend_s),
        )
    else:
        if int(substeps) < 1:
            raise DesignConstantError("substeps", substeps, ">= 1")
        out = _sampled(
            plant,
            controller,
            trajectory,
            t_final,
            q_init,
            v_init,
            w_init,
            positive(rate_hz, "rate_hz"),
            int(substeps),
            limit,
            disturbance,
            loop,
            bool(gain_limit),
            u_stop,
            guard,
            actuators,
            blend_s,
            scale,
            float(filter_time),
            adaptation,
            (actuators is not None or scale is not None) if wrap_digital is None else bool(wrap_digital),
            sensing if sensing is not None else Sensing(),
            arm_controller,
            float(feedforward),
            kappa,
            gain_bound,
        )
    out.info["wall_time_s"] = time.perf_counter() - started
    out.info["cpu_time_s"] = time.process_time() - cpu_started  # wall minus what other load took
    out.info["kernel_warm_up_s"] = warm
    out.info["sim_time_s"] = float(out.t[-1]) if out.t.size else 0.0
    out.info["t_final_s"] = t_final
    out.info["q0_rad"] = q_init.tolist()
    out.info["qdot0_rad_s"] = v_init.tolist()
    out.info["torque_limit_Nm"] = None if limit is None else limit.tolist()
    out.info["disturbance"] = None if disturbance is None else getattr(disturbance, "__name__", repr(disturbance))
    out.info["input_limit_Nm"] = u_stop
    out.info["guard"] = None if guard is None else guard.describe()
    out.info["plant"] = plant_engine(plant)
    if mode == "continuous" and "timestep_s" in out.info["plant"]:  # solve_ivp integrates the engine's q̈
        out.info["plant"].update(
            {"integrator": f"none (continuous mode: solve_ivp {method} on its forward dynamics)", "timestep_s": None}
        )
        out.info["plant"]["substeps"] = None
    out.info["actuator_limits"] = (
        actuators.describe() if actuators is not None else {"effort_Nm": None, "rate_Nm_per_s": None, "enforced": False}
    )
    out.info["blend_s"] = blend_s if blend_s else 0.0
    return out


def check_sample_count(*, t_final: float, mode: str, rate_hz: float, output_dt: float, m: int) -> None:
    """Refuse, before any work, a run that would record more than :data:`MAX_SAMPLES` samples.

    Args:
        t_final: duration [s]; mode: ``"continuous"`` (one sample per ``output_dt`` [s])
            or ``"sampled"`` (one per control period 1/``rate_hz``); m: joints.

    Raises:
        DesignConstantError: with the sample count and the memory it would take.
    """
    t_final = positive(t_final, "t_final")
    step = positive(output_dt, "output_dt") if mode == "continuous" else 1.0 / positive(rate_hz, "rate_hz")
    n = t_final / step
    if not n <= MAX_SAMPLES:
        gb = n * (400 + 500 * m) / 1e9
        raise DesignConstantError(
            "t_final",
            t_final,
            f"at most {MAX_SAMPLES:.0e} recorded samples: {t_final:g} s at a {step:g} s step is {n:.3g} samples "
            f"(about {gb:.3g} GB); shorten the run, or lower the rate (sampled) or raise output_dt (continuous)",
        )


def _warm_kernels(controller: Controller) -> float:
    """Load the compiled kernels before the clock starts (a first call in a process loads them from
    numba's cache: tens of ms, once); the seconds it took."""
    if getattr(controller, "kernel", "auto") == "numpy":
        return 0.0
    from pinadapt.control import warmup

    t0 = time.perf_counter()
    if warmup.warm_up():
        HoldIntegrator(lambda q, v, tau: -v, 1, 1e-3, 1)(np.zeros(1), np.zeros(1), np.zeros(1), 0.0)
    return time.perf_counter() - t0


def _apply(u: FloatArray, limit: FloatArray | None) -> FloatArray:
    return u if limit is None else np.clip(u, -limit, limit)


def _continuous(
    plant: Plant,
    ctl: Controller,
    traj: Trajectory,
    t_final: float,
    q0: FloatArray,
    v0: FloatArray,
    w0: FloatArray,
    method: str,
    rtol: float,
    atol: float,
    max_step: float,
    output_dt: float,
    limit: FloatArray | None,
    disturbance: Disturbance | None,
    u_stop: float | None,
    guard: RunGuard | None,
    ref: Trajectory,
) -> SimulationResult:
    m = plant.m
    started = time.perf_counter()
    nonfinite_at: list[float] = []  # when the law's output was not finite (the run stops there)

    def rhs(t: float, z: FloatArray) -> FloatArray:
        q, v, w = z[:m], z[m : 2 * m], z[2 * m :]
        d = traj.sample(t)
        if guard is not None and (reason := guard.check(t, q, v, d[:, 0], started)):
            raise GuardTrippedError(reason)
        u, dw = ctl.weight_rate(manipulator_state(q, v), d if ref is traj else ref.sample(t), w)
        tau = _apply(u, limit)
        if not np.all(np.isfinite(tau)):
            nonfinite_at.append(t)
            raise NonFiniteError(f"controller output not finite at t={t:.6g} s: u={u.tolist()}; not applied")
        if disturbance is not None:
            tau = tau + disturbance(t, q, v)
        out = np.empty_like(z)
        out[:m] = v
        out[m : 2 * m] = plant.forward_dynamics(q, v, tau)
        out[2 * m :] = dw
        return out

    n_out = math.floor(t_final / output_dt + 1e-9) + 1
    t_eval = np.linspace(0.0, (n_out - 1) * output_dt, n_out)
    if t_eval[-1] < t_final * (1.0 - 1e-9):  # t_final off the output grid (or below one step): end there too
        t_eval = np.append(t_eval, t_final)
    z0 = np.concatenate([q0, v0, w0])
    failure: str | None = None
    events = None if u_stop is None else [_input_event(ctl, ref, m, u_stop)]
    t_hit: float | None = None
    try:
        if events is not None and not events[0](0.0, z0) > 0.0:  # blown up at the start
            t_hit = 0.0
            raise FloatingPointError(f"input blew up at t=0 s: max |u_i| >= input_limit {u_stop:g} N*m")
        with np.errstate(over="raise", invalid="raise"):
            sol = solve_ivp(
                rhs,
                (0.0, t_eval[-1]),
                z0,
                method=method,
                t_eval=t_eval,
                rtol=rtol,
                atol=atol,
                max_step=max_step,
                events=events,
            )
        ts, zs = sol.t, sol.y.T
        if sol.status == 1:  # the input event: keep the state where it fired as the last sample
            t_hit = float(sol.t_events[0][0])
            failure = f"input blew up at t={t_hit:.6g} s: max |u_i| reached input_limit {u_stop:g} N*m"
            ts, zs = np.append(ts, t_hit), np.vstack([zs, sol.y_events[0][:1]])
        elif not sol.success:
            failure = f"solver {method} failed at t={sol.t[-1] if sol.t.size else 0.0:.6g} s: {sol.message}"
        nfev = int(sol.nfev)
    except GuardTrippedError as exc:
        failure = str(exc)
        ts, zs, nfev = np.zeros(0), np.zeros((0, z0.size)), 0
    except (FloatingPointError, PinadaptError, ValueError) as exc:
        failure = f"integration stopped: {exc}"
        ts, zs, nfev = np.zeros(0), np.zeros((0, z0.size)), 0
    if ts.size == 0:
        ts, zs = np.zeros(1), z0[None, :]
    result = _record(ctl, traj, ts, zs[:, :m], zs[:, m : 2 * m], zs[:, 2 * m :], limit, ref)
    result.info.update(
        {
            "mode": "continuous",
            "solver": {"method": method, "rtol": rtol, "atol": atol, "max_step_s": max_step},
            "output_dt_s": output_dt,
            "nfev": nfev,
            "input_limit_hit_s": t_hit,
            "input_nonfinite_s": nonfinite_at[0] if nonfinite_at else None,
        }
    )
    result.completed = failure is None
    result.failure = failure
    return result


def _input_event(ctl: Controller, traj: Trajectory, m: int, u_stop: float) -> Callable[[float, FloatArray], float]:
    """A terminal solve_ivp event: input_limit - max_i |u_i| (crosses zero when the input blows up)."""

    def input_margin(t: float, z: FloatArray) -> float:
        u, _ = ctl.weight_rate(manipulator_state(z[:m], z[m : 2 * m]), traj.sample(t), z[2 * m :])
        peak = float(np.max(np.abs(u)))
        return u_stop - peak if np.isfinite(peak) else -math.inf

    input_margin.terminal = True  # type: ignore[attr-defined]
    return input_margin


def _record(
    ctl: Controller,
    traj: Trajectory,
    ts: FloatArray,
    qs: FloatArray,
    vs: FloatArray,
    ws: FloatArray,
    limit: FloatArray | None,
    ref: Trajectory | None = None,
) -> SimulationResult:
    """Re-evaluate the law at the recorded states (continuous mode); ``ref``: the controller's reference."""
    terms: list[ControlTerms] = []
    desired = []
    for t, q, v, w in zip(ts, qs, vs, ws, strict=False):
        d = traj.sample(float(t))
        desired.append(d)
        r = d if ref is None or ref is traj else ref.sample(float(t))
        terms.append(ctl.evaluate(manipulator_state(q, v), r, w))
    return _assemble(ts, qs, vs, np.stack(desired), terms, ws[-1].copy(), limit)


def _assemble(
    ts: FloatArray,
    qs: FloatArray,
    vs: FloatArray,
    desired: FloatArray,
    terms: list[ControlTerms],
    w_final: FloatArray,
    limit: FloatArray | None,
    applied: FloatArray | None = None,
) -> SimulationResult:
    u = np.stack([_apply(tm.u, limit) for tm in terms]) if applied is None else applied
    return SimulationResult(
        t=np.asarray(ts, dtype=np.float64),
        q=qs,
        qdot=vs,
        q_d=desired[:, :, 0],
        qdot_d=desired[:, :, 1],
        e=qs - desired[:, :, 0],
        S=np.stack([tm.S for tm in terms]),
        norm_S=np.array([tm.norm_S for tm in terms]),
        u=u,
        rho=np.array([tm.rho for tm in terms]),
        mu_hat=np.array([tm.mu_hat for tm in terms]),
        f_hat=np.stack([tm.f_hat for tm in terms]),
        weights_final=w_final,
        info={},
    )


def _sampled(
    plant: Plant,
    ctl: Controller,
    traj: Trajectory,
    t_final: float,
    q0: FloatArray,
    v0: FloatArray,
    w0: FloatArray,
    rate_hz: float,
    substeps: int,
    limit: FloatArray | None,
    disturbance: Disturbance | None,
    loop: LoopConditions,
    gain_limit: bool,
    u_stop: float | None,
    guard: RunGuard | None,
    actuators: ActuatorModel | None = None,
    blend_s: float | None = None,
    scale: ArrayLike | None = None,
    filter_time: float = 0.0,
    adaptation: str = "frozen",
    wrap: bool = False,
    sensing: Sensing | None = None,
    arm: ArmController | None = None,
    feedforward: float = 0.0,
    kappa: float | None = None,
    gain_bound: float | None = None,
) -> SimulationResult:
    T = 1.0 / rate_hz
    n = math.floor(t_final * rate_hz + 1e-9) + 1
    sensing = Sensing() if sensing is None else sensing
    if arm is None:  # the one controller object, built from the arguments (every route runs one)
        law_loop: DigitalController | ForwardEulerLoop
        is_law = isinstance(ctl, RobustAdaptiveController)
        if is_law:  # its kernel (pinadapt.control.kernels) is the controller's
            law_loop = DigitalController(
                ctl,  # type: ignore[arg-type]
                T,
                weights=w0,
                gain_limit=gain_limit,
                input_delay=loop.delay,
                kappa=DEFAULT_KAPPA if kappa is None else kappa,
                gain_bound=gain_bound,
            )
        else:
            law_loop = ForwardEulerLoop(ctl, T, weights=w0)
        E = actuators.effort if (wrap and actuators is not None) else np.full(plant.m, np.inf)
        R = actuators.rate if (wrap and actuators is not None) else np.full(plant.m, np.inf)
        arm = ArmController(
            ctl,  # type: ignore[arg-type]
            sample_time=T,
            trajectory=traj,
            effort=E,
            rate=R,
            enforced=bool(wrap and actuators is not None and actuators.enforced),
            scale=scale if wrap else None,
            command_filter_s=filter_time if wrap else 0.0,
            blend_s=blend_s or 0.0,
            adaptation=adaptation,
            feedforward=feedforward if (wrap and is_law) else 0.0,
            sensing=sensing,
            law_loop=law_loop,
        )
    elif arm.sample_time != T:
        raise DesignConstantError("arm_controller.sample_time", arm.sample_time, f"= 1/rate_hz = {T}")
    arm.reset()
    digital = arm
    sensors = SensorModel(arm.sensing, T, seed=0 if loop.seed is None else loop.seed)  # deterministic by default
    sensors.reset(q0, v0)
    tau_prev = np.zeros(plant.m)
    rng = loop.generator()
    pending = deque(np.zeros(plant.m) for _ in range(loop.delay))
    applied = np.empty((n, plant.m))
    h = T / substeps
    q, v = q0.copy(), v0.copy()
    ts = np.arange(n, dtype=np.float64) * T
    qs, vs = np.empty((n, plant.m)), np.empty((n, plant.m))
    desired = np.empty((n, plant.m, traj.order + 1))
    terms: list[ControlTerms] = []
    failure: str | None = None
    kernel = getattr(ctl, "kernel", "auto")
    own_hold = callable(getattr(plant, "hold", None)) and callable(getattr(plant, "set_hold", None))
    hold: Callable[[FloatArray, FloatArray, FloatArray, float], tuple[FloatArray, FloatArray]]
    if own_hold:  # the plant integrates itself (e.g. MuJoCo: substeps of its own integrator, step T/substeps)
        plant.set_hold(T, substeps)  # type: ignore[attr-defined]
        step = plant.hold  # type: ignore[attr-defined]
        h = float(getattr(plant, "timestep", h))
        method = f"{plant_engine(plant).get('engine')} {getattr(plant, 'integrator', '')}".strip()
        integrator: dict[str, Any] = {"method": method, "substeps": substeps, "step_s": h}

        def hold(q: FloatArray, v: FloatArray, tau: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
            return step(q, v, tau, t, disturbance)
    else:
        hold = HoldIntegrator(acceleration_function(plant), plant.m, h, substeps, disturbance, kernel=kernel)
        integrator = {"method": "RK4, zero-order-hold torque", "substeps": substeps, "step_s": h}
    t_hit: float | None = None
    t_nonfinite: float | None = None
    started = time.perf_counter()

    for k in range(n):
        t = ts[k]
        d = traj.sample(t)
        if k and guard is not None and (reason := guard.check(t, q, v, d[:, 0], started)):
            failure = reason
            n = k
            break
        qs[k], vs[k] = q, v
        desired[k] = d
        q_m, v_m = sensors.measure(q, v)
        q_m, v_m = loop.measure(q_m, v_m, rng)  # the optional white noise on top (``noise``)
        try:
            pending.append(arm.step(t, q_m, v_m))
        except NonFiniteError as exc:  # never apply it: the run ends here, with no torque
            failure = f"at t={t:.6g} s: {exc}; not applied"
            t_nonfinite = float(t)
            applied[k] = 0.0
            terms.append(digital.last)  # type: ignore[arg-type]  # set by _step
            n = k + 1
            break
        tau = _apply(pending.popleft(), limit)
        if actuators is not None:
            tau = actuators.apply(tau, tau_prev, T)
        tau_prev = tau
        applied[k] = tau
        terms.append(digital.last)  # type: ignore[arg-type]  # set by _step
        if u_stop is not None and not np.max(np.abs(tau)) < u_stop:
            failure = f"input blew up at t={t:.6g} s: max |u_i| reached input_limit {u_stop:g} N*m"
            t_hit = float(t)
            n = k + 1
            break
        if k == n - 1:
            break
        q, v = hold(q, v, tau, t)  # RK4 with the torque held (pinadapt.sim.zoh), or the plant's own step
        # one test for NaN/inf in either (a sum propagates them; a finite state near 1e308 has blown up anyway)
        if not math.isfinite(q.sum() + v.sum()):
            why = getattr(plant, "unstable_reason", None)  # e.g. MuJoCo reset an unstable state
            failure = f"state not finite after t={t + T:.6g} s" + (f": {why}" if why else "")
            n = k + 1
            break
    # u: the torque the plant received (delayed, clipped, rate-limited)
    result = _assemble(ts[:n], qs[:n], vs[:n], desired[:n], terms[:n], digital.weights.copy(), limit, applied[:n])
    inner = arm.digital
    limited = [tm.mu_law != tm.mu_hat for tm in terms[:n]] if isinstance(inner, DigitalController) else []
    result.info.update(
        {
            "mode": "sampled",
            "rate_hz": rate_hz,
            "sample_time_s": T,
            "plant_integrator": integrator,
            "digital": arm.loop.describe(),
            "controller_object": "pinadapt.ArmController (the object Setup.make_controller() returns)",
            "sensing": {**sensors.describe(), "seed": sensors.seed},
            "gain_limit_active_fraction": float(np.mean(limited)) if limited else 0.0,
            "input_limit_hit_s": t_hit,
            "input_nonfinite_s": t_nonfinite,
            **loop.describe(),
        }
    )
    result.completed = failure is None
    result.failure = failure
    return result
