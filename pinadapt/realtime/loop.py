"""The controller on the wall clock: :func:`run_loop` with deadline accounting and an overrun policy.

One **cycle** answers one measurement: ``read`` returns the robot's newest state (t_k, q, q̇),
the loop samples y_d(t_k) at the robot's time stamp, takes one
:meth:`DigitalController.step <pinadapt.control.digital.DigitalController.step>` and ``send`` s
the torque. The loop's timing figures, all on the wall clock (``time.perf_counter``):

* **cycle time**: from ``read`` returning to ``send`` returning (what the controller costs,
  including packing and the socket call) [µs];
* **jitter**: |Δ_k - T|, Δ_k the wall time between two successive ``read`` returns and
  T = 1/rate_hz; ``jitter_us`` is its 99th percentile, ``jitter_max_us`` its maximum;
* **missed deadlines**: a cycle whose cycle time exceeds the budget (T by default: the robot
  needs the torque before its next tick); each measurement the loop never saw (the robot's
  time stamp advanced by more than 1.5 T: the robot ticked without an answer); and each
  ``read`` that returned nothing within 2 T.

**Overrun policy.** A missed deadline never sends anything new in a hurry: the robot keeps
applying the last torque it received (zero-order hold; after a ``read`` timeout the loop
re-sends that last torque itself). After ``max_consecutive_misses`` (K, default 10, i.e.
10 ms at 1 kHz) missed deadlines in a row, *or* when the misses are persistent: more than
``max_miss_rate`` (default 0.2) of the last ``miss_window`` (default 100) deadlines, the loop
stops safely: it sends zero torque, closes the interface (the robot server then zeroes the
torque and ends the session; a real arm brakes) and returns the run up to then with the
reason. A non-finite controller output, a robot fault (its watchdog, its reflexes), the
wall-time bound (t_final + max(2 s, t_final)) or an exception in the loop stop it the same way
(zero torque is sent whatever ended the loop early).

**Reflexes** (on by default, :class:`OverrunPolicy`): each measurement is checked before the
controller runs; the loop stops safely when a joint is outside the model's position limits
(``position_reflex``; the URDF's, ``setup.robot.lower_limit/upper_limit``), faster than its
velocity limit (``velocity_reflex``; ``setup.robot.velocity_limit``), or when a tracking error
|q_i - q_d,i| exceeds ``max_error_deg`` (default 90°). The robot server has its own position and
velocity reflexes (:mod:`pinadapt.realtime.server`), which stop the arm itself.

**Start-up, before the first cycle:** :func:`pinadapt.control.warmup.warm_up` with the loop's
own controller (so no cycle compiles or loads a kernel: ``compiled_in_loop`` in the record
counts specialisations added during the loop, expected 0), the record arrays are allocated,
and Python's garbage collector is disabled for the duration of the loop (a collection can take
milliseconds); it is re-enabled afterwards. The loop asks for a real-time priority
(SCHED_FIFO, :mod:`pinadapt.realtime.sched`) and reports whether it got it.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from pinadapt._validate import positive
from pinadapt.control import warmup
from pinadapt.control.controller import RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.deploy.controller import ArmController
from pinadapt.errors import DesignConstantError, NonFiniteError
from pinadapt.realtime.interface import RobotFaultError, RobotInterface
from pinadapt.realtime.reflexes import JointReflexes
from pinadapt.realtime.sched import realtime_priority
from pinadapt.sim.result import SimulationResult
from pinadapt.trajectories.base import Trajectory

FloatArray = NDArray[np.float64]


class LoopSetup(Protocol):
    """What :func:`run_loop` needs of a set-up (``pinadapt.setup(...)``'s result has these fields).

    Attributes:
        controller: the law. digital: the :class:`DigitalController` to run (its sample time is
            1/rate_hz). trajectory: y_d(t), order >= 2. robot: the nominal model (for names only;
            the loop never evaluates it). q0: the start, shape (m,) [rad]. t_final: run length [s].
        window: steady-state window (t0, t1) [s].
    """

    controller: RobustAdaptiveController
    digital: DigitalController
    trajectory: Trajectory
    robot: Any
    q0: FloatArray
    t_final: float
    window: tuple[float, float]


@dataclass(frozen=True)
class OverrunPolicy:
    """The overrun policy of :func:`run_loop` (module docstring).

    Attributes:
        max_consecutive_misses: K: stop safely after this many missed deadlines in a row (>= 1).
        budget_fraction: a cycle's time budget as a fraction of T (0 < f <= 1).
        read_timeout_periods: a ``read`` that waits longer than this many periods is a miss.
        miss_window: the sliding window of the miss rate, in deadlines (>= 1).
        max_miss_rate: stop safely when more than this fraction of the last ``miss_window``
            deadlines were missed (0 < r <= 1; None: no rate rule, K only).
        max_error_deg: tracking-error reflex: stop when some |q_i - q_d,i| exceeds this [deg]
            (> 0; None: off).
        position_reflex: stop when a joint leaves the model's position limits.
        velocity_reflex: stop when a joint exceeds the model's velocity limit.
    """

    max_consecutive_misses: int = 10
    budget_fraction: float = 1.0
    read_timeout_periods: float = 2.0
    miss_window: int = 100
    max_miss_rate: float | None = 0.2
    max_error_deg: float | None = 90.0
    position_reflex: bool = True
    velocity_reflex: bool = True

    def __post_init__(self) -> None:
        if int(self.max_consecutive_misses) != self.max_consecutive_misses or self.max_consecutive_misses < 1:
            raise DesignConstantError("max_consecutive_misses", self.max_consecutive_misses, "an integer >= 1")
        if isinstance(self.miss_window, bool) or int(self.miss_window) != self.miss_window or self.miss_window < 1:
            raise DesignConstantError("miss_window", self.miss_window, "an integer >= 1")
        if self.max_miss_rate is not None and not 0.0 < self.max_miss_rate <= 1.0:
            raise DesignConstantError("max_miss_rate", self.max_miss_rate, "in (0, 1], or None")
        if self.max_error_deg is not None and not (0.0 < self.max_error_deg < math.inf):
            raise DesignConstantError("max_error_deg", self.max_error_deg, "a finite number > 0, or None")
        if not 0.0 < self.budget_fraction <= 1.0:
            raise DesignConstantError("budget_fraction", self.budget_fraction, "in (0, 1]")
        if not self.read_timeout_periods >= 1.0:
            raise DesignConstantError("read_timeout_periods", self.read_timeout_periods, ">= 1")

    def describe(self) -> dict[str, Any]:
        return {
            "on_miss": "hold the last torque (the robot's zero-order hold; re-sent after a read timeout)",
            "stop_after_consecutive_misses": self.max_consecutive_misses,
            "stop": "send zero torque, close the interface (the robot zeroes its torque), return the run so far",
            "budget_fraction_of_period": self.budget_fraction,
            "read_timeout_periods": self.read_timeout_periods,
            "stop_when_miss_rate_over": self.max_miss_rate,
            "miss_window": self.miss_window,
            "reflexes": {
                "position": self.position_reflex,
                "velocity": self.velocity_reflex,
                "max_error_deg": self.max_error_deg,
            },
        }


class _MissWindow:
    """The misses among the last ``n`` deadlines (a ring of booleans; no allocation per event)."""

    def __init__(self, n: int) -> None:
        self.ring = np.zeros(n, dtype=bool)
        self.i = self.count = self.worst = 0

    def add(self, missed: bool, times: int = 1) -> int:
        """Record ``times`` deadlines (capped at the window); the misses in the window after them."""
        n = self.ring.size
        for _ in range(min(times, n)):
            self.count += int(missed) - int(self.ring[self.i])
            self.ring[self.i] = missed
            self.i = (self.i + 1) % n
        self.worst = max(self.worst, self.count)
        return self.count


def _quantiles(values_us: FloatArray) -> dict[str, float | None]:
    if values_us.size == 0:
        return {"median": None, "p99": None, "p99_9": None, "max": None}
    p = np.percentile(values_us, [50.0, 99.0, 99.9])
    return {"median": float(p[0]), "p99": float(p[1]), "p99_9": float(p[2]), "max": float(values_us.max())}


def run_loop(
    interface: RobotInterface,
    setup: LoopSetup,
    rate_hz: float,
    *,
    policy: OverrunPolicy | None = None,
    t_final: float | None = None,
    priority: int | None = None,
) -> SimulationResult:
    """Run ``setup.digital`` against ``interface`` on the wall clock until the robot's time reaches t_final.

    Args:
        interface: the robot (:class:`~pinadapt.realtime.interface.RobotInterface`); not yet connected.
        setup: controller, trajectory and timing (:class:`LoopSetup`).
        rate_hz: the robot's control rate [Hz]; ``setup.digital.sample_time`` must be 1/rate_hz.
        policy: the overrun policy (default :class:`OverrunPolicy`).
        t_final: run length [s] on the robot's clock; default ``setup.t_final``.
        priority: SCHED_FIFO priority asked for during the loop (:mod:`pinadapt.realtime.sched`:
            granted or not, it is reported; None its default, 0 off); restored afterwards.

    Returns:
        The run as a :class:`~pinadapt.sim.result.SimulationResult` (one row per cycle, the
        robot's time stamps in ``t``, the torque sent in ``u``); ``info["deadline"]`` holds the
        timing figures and the policy, ``completed`` is False with ``failure`` if the loop stopped early.
    """
    rate = positive(rate_hz, "rate_hz")
    T = 1.0 / rate
    policy = policy or OverrunPolicy()
    digital: Any = setup.digital
    arm = isinstance(digital, ArmController)
    if arm:
        digital.reset()  # the reference starts at the first measured state
    if abs(digital.sample_time - T) > 1e-9 * T:
        raise DesignConstantError("setup.digital.sample_time", digital.sample_time, f"= 1/rate_hz = {T:g} s")
    traj = setup.trajectory
    law = digital.law if arm else digital.controller
    m = law.layout.m
    if traj.m != m or traj.order < 2:
        raise DesignConstantError("setup.trajectory", f"m={traj.m}, order={traj.order}", f"m={m}, order>=2")
    duration = positive(setup.t_final if t_final is None else t_final, "t_final")

    started = time.perf_counter()
    warmup.warm_up(digital.digital if arm else digital)
    signatures = warmup.compiled_signatures()
    warm_s = time.perf_counter() - started

    n_max = math.floor(duration * rate + 1e-9) + 1
    rec = _Record(n_max, m, law.n_f)
    budget = policy.budget_fraction * T
    read_timeout = policy.read_timeout_periods * T
    wall_limit = duration + max(2.0, duration)
    joints = (
        JointReflexes.from_model(
            setup.robot,
            position=policy.position_reflex,
            velocity_factor=1.0 if policy.velocity_reflex else None,
        )
        if (policy.position_reflex or policy.velocity_reflex) and hasattr(setup.robot, "lower_limit")
        else None
    )
    max_error = math.inf if policy.max_error_deg is None else math.radians(policy.max_error_deg)
    window = _MissWindow(policy.miss_window)
    rate_limit = math.inf if policy.max_miss_rate is None else policy.max_miss_rate * policy.miss_window
    missed_late = missed_skipped = missed_timeout = 0
    consecutive = worst_run = 0
    stopped: str | None = None
    clean = False
    zero = np.zeros(m)
    last_tau = zero
    t_prev: float | None = None
    scheduler, restore = realtime_priority(priority)
    try:
        interface.connect()
    except BaseException:
        restore()
        raise
    gc_was_enabled = gc.isenabled()
    gc.disable()
    loop_start = time.perf_counter()
    try:
        while True:
            now = time.perf_counter()
            if now - loop_start > wall_limit:
                stopped = f"wall-time bound {wall_limit:g} s reached before the robot's time reached {duration:g} s"
                break
            meas = interface.read(read_timeout)
            t_read = time.perf_counter()
            if meas is None:  # nothing within the read timeout: hold the last torque, count a miss
                interface.send(last_tau)
                missed_timeout += 1
                consecutive += 1
                worst_run = max(worst_run, consecutive)
                if consecutive >= policy.max_consecutive_misses:
                    stopped = _stop_text(consecutive, policy, t_prev)
                    break
                if window.add(True) > rate_limit:
                    stopped = _rate_text(window.count, policy, t_prev)
                    break
                continue
            t, q, v = meas
            lost = 0
            if t_prev is not None and t - t_prev > 1.5 * T:  # robot ticks this loop never answered
                lost = max(1, round((t - t_prev) / T) - 1)
                missed_skipped += lost
            run = consecutive + lost
            worst_run = max(worst_run, run)
            if run >= policy.max_consecutive_misses:
                stopped = _stop_text(run, policy, t)
                break
            if lost and window.add(True, lost) > rate_limit:
                stopped = _rate_text(window.count, policy, t)
                break
            t_prev = t
            d = traj.sample(t)
            why = None if joints is None else joints.check(q, v)
            if why is None and max_error < math.inf:
                err = np.abs(q - d[:, 0])
                if not np.all(err <= max_error):
                    i = int(np.argmax(~(err <= max_error)))
                    why = (
                        f"tracking-error reflex: |e| = {math.degrees(err[i]):.4g} deg on joint {i + 1}, over the "
                        f"limit {policy.max_error_deg:g} deg"
                    )
            if why is not None:
                stopped = f"at t={t:.6g} s: {why}; stopped safely (zero torque sent)"
                break
            try:
                if arm:  # the controller object: measured q, q̇ apart; its reference, filters and drive inside
                    u = digital.step(t, q, v)
                else:
                    x = np.empty(2 * m)
                    x[0::2], x[1::2] = q, v  # the paper's x = [q_1, q̇_1, ..., q_m, q̇_m]
                    u = digital.step(t, x, d)
            except NonFiniteError as exc:
                stopped = f"at t={t:.6g} s: {exc}; stopped safely (zero torque sent)"
                break
            interface.send(u)
            t_sent = time.perf_counter()
            last_tau = u
            cycle = t_sent - t_read
            late = cycle > budget
            missed_late += late
            consecutive = run + 1 if late else 0
            worst_run = max(worst_run, consecutive)
            rec.add(t, q, v, d, u, digital.last, t_read, cycle)
            if t >= duration - 0.5 * T:
                break
            if consecutive >= policy.max_consecutive_misses:
                stopped = _stop_text(consecutive, policy, t)
                break
            if window.add(late) > rate_limit:
                stopped = _rate_text(window.count, policy, t)
                break
        clean = True
    except RobotFaultError as exc:
        stopped = str(exc)
        clean = True
    finally:
        restore()
        if gc_was_enabled:
            gc.enable()
        loop_wall = time.perf_counter() - loop_start
        if stopped is not None or not clean:  # stopped early, or an exception leaves the loop: zero torque
            with contextlib.suppress(Exception):
                interface.send(zero)
        report = interface.close()
    compiled_in_loop = warmup.compiled_signatures() - signatures
    result = rec.result(digital)
    cycles = rec.cycle_us()
    starts = rec.starts()
    jitter = np.abs(np.diff(starts) - T) * 1e6 if starts.size > 1 else np.zeros(0)
    result.info.update(
        {
            "mode": "realtime",
            "rate_hz": rate,
            "sample_time_s": T,
            "digital": digital.describe(),
            "interface": interface.describe() if hasattr(interface, "describe") else type(interface).__name__,
            "wall_time_s": loop_wall,
            "sim_time_s": float(result.t[-1]) if result.t.size else 0.0,
            "t_final_s": duration,
            "deadline": {
                "rate_hz": rate,
                "period_us": T * 1e6,
                "budget_us": budget * 1e6,
                "cycles": int(cycles.size),
                "missed": int(missed_late + missed_skipped + missed_timeout),
                "missed_late": int(missed_late),
                "missed_skipped": int(missed_skipped),
                "missed_timeout": int(missed_timeout),
                "max_consecutive_missed": int(worst_run),
                "max_missed_in_window": int(window.worst),
                "cycle_us": _quantiles(cycles),
                "jitter_us": float(np.percentile(jitter, 99)) if jitter.size else None,
                "jitter_max_us": float(jitter.max()) if jitter.size else None,
                "policy": policy.describe(),
                "reflexes": None if joints is None else joints.describe(),
                "stopped": stopped,
                "warm_up_s": warm_s,
                "compiled_in_loop": int(compiled_in_loop),
                "gc_disabled_in_loop": True,
                "scheduler": scheduler,
                "robot_report": report,
                "definitions": "cycle: read return -> send return; jitter: |interval between read returns - T| "
                "(p99, max); missed: cycles over budget + robot ticks never answered + read timeouts (2 T)",
            },
        }
    )
    result.completed = stopped is None
    result.failure = stopped
    return result


def _rate_text(count: int, policy: OverrunPolicy, t: float | None) -> str:
    return (
        f"{count} of the last {policy.miss_window} deadlines missed (more than {policy.max_miss_rate:g} of them) "
        f"at t={0.0 if t is None else t:.6g} s: persistent misses, stopped safely (zero torque sent)"
    )


def _stop_text(run: int, policy: OverrunPolicy, t: float | None) -> str:
    return (
        f"{run} consecutive missed deadlines (K = {policy.max_consecutive_misses}) at "
        f"t={0.0 if t is None else t:.6g} s: stopped safely (zero torque sent)"
    )


class _Record:
    """Preallocated per-cycle arrays (no allocation growth in the loop)."""

    def __init__(self, n: int, m: int, n_f: int) -> None:
        self.n, self.k = n, 0
        self.t = np.empty(n)
        self.q, self.v, self.u = np.empty((n, m)), np.empty((n, m)), np.empty((n, m))
        self.qd, self.vd = np.empty((n, m)), np.empty((n, m))
        self.S, self.f_hat = np.empty((n, m)), np.empty((n, m))
        self.norm_S, self.rho, self.mu_hat = np.empty(n), np.empty(n), np.empty(n)
        self.start, self.cycle = np.empty(n), np.empty(n)

    def add(
        self,
        t: float,
        q: FloatArray,
        v: FloatArray,
        d: FloatArray,
        u: FloatArray,
        terms: Any,
        start: float,
        cycle: float,
    ) -> None:
        k = self.k
        if k >= self.n:
            return
        self.t[k], self.q[k], self.v[k], self.u[k] = t, q, v, u
        self.qd[k], self.vd[k] = d[:, 0], d[:, 1]
        if terms is not None:
            self.S[k], self.f_hat[k] = terms.S, terms.f_hat
            self.norm_S[k], self.rho[k], self.mu_hat[k] = terms.norm_S, terms.rho, terms.mu_hat
        self.start[k], self.cycle[k] = start, cycle
        self.k = k + 1

    def cycle_us(self) -> FloatArray:
        return self.cycle[: self.k] * 1e6

    def starts(self) -> FloatArray:
        return self.start[: self.k]

    def result(self, digital: DigitalController) -> SimulationResult:
        k = max(self.k, 0)
        sl = slice(0, k)
        return SimulationResult(
            t=self.t[sl].copy(),
            q=self.q[sl].copy(),
            qdot=self.v[sl].copy(),
            q_d=self.qd[sl].copy(),
            qdot_d=self.vd[sl].copy(),
            e=self.q[sl] - self.qd[sl],
            S=self.S[sl].copy(),
            norm_S=self.norm_S[sl].copy(),
            u=self.u[sl].copy(),
            rho=self.rho[sl].copy(),
            mu_hat=self.mu_hat[sl].copy(),
            f_hat=self.f_hat[sl].copy(),
            weights_final=digital.weights.copy(),
            info={},
        )


@dataclass
class RealtimeSetup:
    """A plain :class:`LoopSetup` (the fields of ``pinadapt.setup(...)``'s result)."""

    controller: RobustAdaptiveController
    digital: DigitalController
    trajectory: Trajectory
    robot: Any
    q0: FloatArray
    t_final: float
    window: tuple[float, float]
