"""A :class:`~pinadapt.realtime.interface.RobotInterface` for a Franka arm through pylibfranka's active torque control.

pylibfranka (libfranka's Python binding) offers torque control as an *active*
control object, not a callback: ``robot.start_torque_control()`` returns it,
``readOnce()`` blocks until the robot's next state (1 kHz) and returns
``(state, duration)``, ``writeOnce(Torques(tau))`` answers it. This class turns
that into the four calls of the interface:

* ``connect()``: ``Robot(address)``, then ``start_torque_control()``;
* ``read(timeout_s)``: one ``readOnce()``; t is the robot's own time stamp
  ``state.time`` (seconds since the first state of the session, so the run
  starts at t = 0; the sum of the ``duration`` values where a state has no
  time), q = ``state.q`` [rad], q̇ = ``state.dq`` [rad/s]. ``readOnce`` waits
  for the robot's tick, so ``timeout_s`` does not apply: libfranka raises on a
  lost connection, and so does this (:class:`RobotFaultError`);
* ``send(tau)``: the torque, clamped on this side, then ``writeOnce``;
* ``close()``: a last command with ``motion_finished = True`` (the held torque,
  no jump) and a report of what the clamps did.

**The clamps are the controller's job here.** libfranka's rate limiter
(``franka::limitRate``) runs only inside the C++ callback API
(``robot.control(callback, limit_rate=true)``); the active API that Python uses
applies none, and the robot aborts the motion on a torque-rate violation. So
every command is limited, in this order, to

1. a change of at most ``margin`` × ``rate_limit_Nm_s`` / ``rate_hz`` per joint
   from the previous command (default 0.9 × 1,000 N·m/s at 1 kHz = 0.9 N·m per
   tick; the first command starts from the robot's ``tau_J_d``, else zero);
2. the effort limits (default the Panda's and FR3's 87, 87, 87, 87, 12, 12, 12 N·m).

A NaN or inf entry is never sent: the previous command is held and counted.

**Gravity.** Franka's joint-torque command excludes gravity (and friction):
the robot adds g(q) to whatever it is sent. The controller must therefore be
designed for that plant (``gravity_compensated = True``; see
:func:`pinadapt.plant.gravity.gravity_compensated`), whose f(x) has no gravity
term; Coriolis and centrifugal forces stay in it.

pylibfranka is imported in :meth:`FrankaRobot.connect`, never when this module
is imported; tests give a fake module as ``pylibfranka=``.
"""

from __future__ import annotations

import contextlib
import importlib
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt.errors import ConfigError, DesignConstantError, ShapeError
from pinadapt.realtime.interface import Measurement, RobotFaultError

FloatArray = NDArray[np.float64]

__all__ = [
    "DEFAULT_RATE_MARGIN",
    "PANDA_EFFORT_LIMIT_NM",
    "PANDA_TORQUE_RATE_LIMIT_NM_S",
    "FrankaRobot",
]

#: The joint torque limits of Franka's Panda and FR3 [N·m] (Franka's robot and interface specifications).
PANDA_EFFORT_LIMIT_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: The joint torque-rate limit of Franka's Panda and FR3 [N·m/s], every joint.
PANDA_TORQUE_RATE_LIMIT_NM_S = 1000.0
#: The fraction of the rate limit the adapter allows itself (the margin under the robot's own check).
DEFAULT_RATE_MARGIN = 0.9


class FrankaRobot:
    """pylibfranka's active torque control as a RobotInterface (module docstring).

    Args:
        address: the robot's IP address or host name (its FCI).
        rate_hz: the robot's control rate [Hz] (1,000 for Franka); the rate clamp's tick.
        effort_limit_Nm: per-joint effort limits [N·m], shape (m,) (default the Panda's 7).
        rate_limit_Nm_s: torque-rate limit [N·m/s], one value or one per joint (default 1,000).
        margin: the fraction of the rate limit used, in (0, 1] (default 0.9).
        pylibfranka: the pylibfranka module (default: imported on :meth:`connect`).
        realtime_config: passed to ``Robot(address, realtime_config)`` when given
            (e.g. ``pylibfranka.RealtimeConfig.kIgnore`` on a kernel without PREEMPT_RT).

    Attributes:
        gravity_compensated: True: the robot adds g(q) to the command (design on that plant).
        cycles, rate_clipped, effort_clipped, refused_nonfinite: counters of the session.
    """

    gravity_compensated = True

    def __init__(
        self,
        address: str,
        *,
        rate_hz: float = 1000.0,
        effort_limit_Nm: ArrayLike = PANDA_EFFORT_LIMIT_NM,
        rate_limit_Nm_s: ArrayLike = PANDA_TORQUE_RATE_LIMIT_NM_S,
        margin: float = DEFAULT_RATE_MARGIN,
        pylibfranka: Any = None,
        realtime_config: Any = None,
    ) -> None:
        self.address = str(address)
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise DesignConstantError("rate_hz", rate_hz, "a positive rate [Hz]")
        if not (np.isfinite(margin) and 0.0 < margin <= 1.0):
            raise DesignConstantError("margin", margin, "a fraction in (0, 1]")
        effort = np.array(effort_limit_Nm, dtype=np.float64)
        if effort.ndim != 1 or not effort.size:
            raise ShapeError("effort_limit_Nm", effort.shape, (7,))
        if not (np.isfinite(effort).all() and (effort > 0).all()):
            raise DesignConstantError("effort_limit_Nm", effort.tolist(), "positive, finite limits [N·m]")
        self.m = int(effort.size)
        rate = np.broadcast_to(np.asarray(rate_limit_Nm_s, dtype=np.float64), (self.m,)).copy()
        if not (np.isfinite(rate).all() and (rate > 0).all()):
            raise DesignConstantError("rate_limit_Nm_s", rate.tolist(), "positive, finite limits [N·m/s]")
        self.rate_hz = float(rate_hz)
        self.effort_limit = effort
        self.rate_limit = rate
        self.margin = float(margin)
        #: the largest change of the command per tick [N·m], shape (m,)
        self.step_limit: FloatArray = self.margin * rate / self.rate_hz
        self._lib = pylibfranka
        self._realtime_config = realtime_config
        self._robot: Any = None
        self._control: Any = None
        self._prev: FloatArray | None = None
        self._t0: float | None = None
        self._t_sum = 0.0
        self._fault: str | None = None
        self.cycles = self.rate_clipped = self.effort_clipped = self.refused_nonfinite = 0

    # ------------------------------------------------------------------ the interface
    def describe(self) -> dict[str, Any]:
        return {
            "interface": "FrankaRobot (pylibfranka active torque control)",
            "address": self.address,
            "rate_hz": self.rate_hz,
            "gravity_compensated": self.gravity_compensated,
            "effort_limit_Nm": self.effort_limit.tolist(),
            "rate_limit_Nm_s": self.rate_limit.tolist(),
            "rate_margin": self.margin,
            "step_limit_Nm": self.step_limit.tolist(),
        }

    def connect(self) -> None:
        lib = self._module()
        try:
            if self._realtime_config is None:
                self._robot = lib.Robot(self.address)
            else:
                self._robot = lib.Robot(self.address, self._realtime_config)
            self._control = self._robot.start_torque_control()
        except Exception as exc:
            self._stop(f"connecting to the Franka robot at {self.address}: {exc}")
            raise RobotFaultError(self._fault) from exc

    def read(self, timeout_s: float) -> Measurement | None:
        """The robot's next state (t [s] from the session's start, q [rad], q̇ [rad/s]); blocks for the tick."""
        control = self._active()
        try:
            state, duration = control.readOnce()
        except Exception as exc:
            self._stop(f"pylibfranka readOnce: {exc}")
            raise RobotFaultError(self._fault) from exc
        q = np.array(state.q, dtype=np.float64)
        qdot = np.array(state.dq, dtype=np.float64)
        if q.shape != (self.m,) or qdot.shape != (self.m,):
            self._stop(f"the robot reports {q.size} joints, the adapter has limits for {self.m}")
            raise RobotFaultError(self._fault)
        stamp = getattr(state, "time", None)
        if stamp is not None:
            now = _seconds(stamp)
        else:
            self._t_sum += _seconds(duration)
            now = self._t_sum
        if self._t0 is None:
            self._t0 = now
            start = np.array(getattr(state, "tau_J_d", np.zeros(self.m)), dtype=np.float64)
            if start.shape != (self.m,) or not np.isfinite(start).all():
                start = np.zeros(self.m)
            self._prev = np.clip(start, -self.effort_limit, self.effort_limit)
        return now - self._t0, q, qdot

    def send(self, tau: FloatArray) -> None:
        """Clamp τ [N·m], shape (m,), to the rate and effort limits and write it (``writeOnce``)."""
        control = self._active()
        cmd = self.clamp(tau)
        try:
            control.writeOnce(self._torques(cmd, finished=False))
        except Exception as exc:
            self._stop(f"pylibfranka writeOnce: {exc}")
            raise RobotFaultError(self._fault) from exc
        self._prev = cmd
        self.cycles += 1

    def close(self) -> dict[str, Any]:
        """End the motion (the held command with ``motion_finished``); the session's counters."""
        if self._control is not None and self._fault is None and self._prev is not None:
            with contextlib.suppress(Exception):
                self._control.writeOnce(self._torques(self._prev, finished=True))
        self._control = None
        return self.report()

    # ------------------------------------------------------------------ the clamps
    def clamp(self, tau: ArrayLike) -> FloatArray:
        """The command sent for τ [N·m]: rate-limited from the previous command, then effort-limited.

        Counts the clamps; a non-finite τ holds the previous command.
        """
        want = np.asarray(tau, dtype=np.float64)
        if want.shape != (self.m,):
            raise ShapeError("tau", want.shape, (self.m,))
        prev = np.zeros(self.m) if self._prev is None else self._prev
        if not np.isfinite(want).all():
            self.refused_nonfinite += 1
            return prev.copy()
        step = want - prev
        limited = np.clip(step, -self.step_limit, self.step_limit)
        self.rate_clipped += bool(np.any(limited != step))
        cmd = prev + limited
        capped = np.clip(cmd, -self.effort_limit, self.effort_limit)
        self.effort_clipped += bool(np.any(capped != cmd))
        return capped

    def report(self) -> dict[str, Any]:
        """The counters of the session (plain data)."""
        return {
            "cycles": self.cycles,
            "rate_clipped": self.rate_clipped,
            "effort_clipped": self.effort_clipped,
            "refused_nonfinite": self.refused_nonfinite,
            "fault": self._fault,
        }

    # ------------------------------------------------------------------ plumbing
    def _module(self) -> Any:
        if self._lib is None:
            try:
                self._lib = importlib.import_module("pylibfranka")
            except ImportError:
                raise ConfigError(
                    "FrankaRobot needs pylibfranka (libfranka's Python binding, with the libfranka matching the "
                    "robot's firmware): pip install pylibfranka"
                ) from None
        return self._lib

    def _active(self) -> Any:
        if self._fault is not None:
            raise RobotFaultError(f"the Franka session has stopped: {self._fault}")
        if self._control is None:
            raise RobotFaultError("not connected: call connect() first")
        return self._control

    def _torques(self, cmd: FloatArray, *, finished: bool) -> Any:
        torques = self._lib.Torques(cmd.tolist())
        torques.motion_finished = finished
        return torques

    def _stop(self, why: str) -> None:
        """Record the fault and stop the robot's motion (best effort)."""
        self._fault = why
        self._control = None
        if self._robot is not None:
            with contextlib.suppress(Exception):
                self._robot.stop()


def _seconds(value: Any) -> float:
    """A libfranka Duration (``to_sec()``, ``toSec()``, ``to_msec()`` or ``toMSec()``) or a number, in seconds."""
    for name, scale in (("to_sec", 1.0), ("toSec", 1.0), ("to_msec", 1e-3), ("toMSec", 1e-3)):
        method = getattr(value, name, None)
        if callable(method):
            return float(method()) * scale
    return float(value)
