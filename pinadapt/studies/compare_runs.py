"""One comparison run: the shared loop settings, the perturbed plant, and the blow-up test.

Every controller of ``pinadapt compare`` runs through :class:`LoopSettings.run`
with the same mode, rate, duration and input limit. :func:`input_blowup`
decides whether a run's input blew up; :func:`default_perturbation` gives the
perturbed plant for a robot (a :class:`~pinadapt.plant.perturbation.Perturbation`;
pinadapt's defaults scale with the robot's effort limits).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from pinadapt.control.interface import Controller
from pinadapt.plant.actuators import ActuatorModel
from pinadapt.plant.base import Plant
from pinadapt.plant.perturbation import Payload, Perturbation, StepDisturbance, last_link_mass
from pinadapt.plant.robot import RobotModel
from pinadapt.sim.result import SimulationResult
from pinadapt.sim.simulate import Disturbance, simulate
from pinadapt.studies.experiment import RUN_DEFAULTS
from pinadapt.trajectories.base import Trajectory

#: pinadapt's perturbation and blow-up defaults (printed with every comparison).
PERTURBATION_DEFAULTS: dict[str, float] = {
    "payload_fraction": 0.3,
    "friction_fraction": 0.01,
    "step_fraction": 0.1,
    "step_window_fraction": 0.25,
    "effort_fallback_Nm": 100.0,
    "input_limit_factor": 100.0,
}


@dataclass(frozen=True)
class LoopSettings:
    """The loop every controller runs in.

    Attributes:
        mode: ``"continuous"`` (solve_ivp, ``pinadapt run``'s settings) or ``"sampled"``.
        rate_hz: sampled mode: the loop rate [Hz].
        t_final: duration [s].
        input_limit: |u_i| that ends a run as blown up [N·m]; None: none ends it.
    """

    mode: str
    rate_hz: float
    t_final: float
    input_limit: float | None
    actuators: ActuatorModel | None = None
    blend_s: float | None = None
    filter_time: float = 0.0

    def run(
        self,
        plant: Plant,
        controller: Controller,
        trajectory: Trajectory,
        *,
        disturbance: Disturbance | None = None,
        weights0: ArrayLike | None = None,
        scale: ArrayLike | None = None,
        arm_controller: Any = None,
        q0: ArrayLike | None = None,
        qdot0: ArrayLike | None = None,
        seed: int | None = None,
    ) -> SimulationResult:
        """One closed-loop run, from rest at q = 0 unless ``q0``/``qdot0`` [rad, rad/s] are given, with
        ``pinadapt run``'s solver settings (RUN_DEFAULTS); ``seed`` is the sensor noise's.

        In sampled mode every law runs behind the same actuator model, blended start and
        command filter; ``scale`` (P of a law designed in z = P q) only for such a law.
        """
        sampled = self.mode == "sampled"
        return simulate(
            plant=plant,
            controller=controller,
            trajectory=trajectory,
            t_final=self.t_final,
            q0=q0,
            qdot0=qdot0,
            seed=seed,
            mode=self.mode,
            rate_hz=self.rate_hz,
            substeps=RUN_DEFAULTS["substeps"],
            method=RUN_DEFAULTS["method"],
            rtol=RUN_DEFAULTS["rtol"],
            atol=RUN_DEFAULTS["atol"],
            max_step=RUN_DEFAULTS["max_step"],
            output_dt=RUN_DEFAULTS["output_dt"],
            input_limit=self.input_limit,
            disturbance=disturbance,
            weights0=weights0,
            actuators=self.actuators if sampled and self.actuators is not None else False,
            blend_s=self.blend_s,
            scale=scale if sampled else None,
            filter_time=self.filter_time if sampled else 0.0,
            wrap_digital=sampled and (self.actuators is not None or scale is not None or self.filter_time > 0),
            arm_controller=arm_controller if sampled else None,
        )

    def describe(self) -> dict[str, Any]:
        """Every solver setting, as plain data."""
        if self.mode == "continuous":
            keys = ("method", "rtol", "atol", "max_step", "output_dt")
            solver = {k: RUN_DEFAULTS[k] for k in keys}
        else:
            solver = {
                "rate_hz": self.rate_hz,
                "hold": "zero-order",
                "plant": "RK4 (Pinocchio plant; a MuJoCo plant steps itself, see the plant engine)",
                "substeps": RUN_DEFAULTS["substeps"],
            }
        return {
            "mode": self.mode,
            "t_final_s": self.t_final,
            "input_limit_Nm": self.input_limit,
            "actuator_limits": self.actuators.describe()
            if self.actuators is not None and self.mode == "sampled"
            else {"effort_Nm": None, "rate_Nm_per_s": None, "enforced": False},
            "blend_s": self.blend_s or 0.0,
            "command_filter_s": self.filter_time if self.mode == "sampled" else 0.0,
            **solver,
        }


def effort_or_fallback(robot: RobotModel) -> np.ndarray:
    """The URDF effort limits [N·m], shape (m,); a joint without one counts 100 N·m."""
    e = robot.effort_limit
    return np.where(np.isfinite(e) & (e > 0), e, PERTURBATION_DEFAULTS["effort_fallback_Nm"])


def default_input_limit(robot: RobotModel) -> float:
    """100 × the largest effort limit [N·m] (two-link arm: 5e4 N·m)."""
    return PERTURBATION_DEFAULTS["input_limit_factor"] * float(effort_or_fallback(robot).max())


def input_blowup(result: SimulationResult, input_limit: float, mu_sign: int = 1) -> dict[str, Any]:
    """Did the input blow up? True if the run hit ``input_limit`` or the law's output was not finite.

    Also reports the smallest sgn(μ)·μ̂ after t = 0 (``min_mu_hat``, in the sign
    convention of μ) and whether μ̂ reached zero or the wrong sign then
    (``mu_hat_crossed_zero``); both None for a law without μ̂ (its μ̂ is NaN).
    A run that stopped at t = 0 reports μ̂(0).

    Args:
        result: a finished run.
        input_limit: the |u_i| that counts as blown up [N·m].
        mu_sign: sgn(μ) (Assumption 1), +1 for an arm.
    """
    hit, nonfinite = result.info.get("input_limit_hit_s"), result.info.get("input_nonfinite_s")
    finite = np.isfinite(result.u).all(axis=1)
    peak = np.abs(np.where(np.isfinite(result.u), result.u, np.inf)).max(axis=1)
    over = np.nonzero(peak >= input_limit)[0]
    times = [float(t) for t in (hit, nonfinite, result.t[over[0]] if over.size else None) if t is not None]
    if not finite.all():
        times.append(float(result.t[int(np.argmin(finite))]))
    later = result.mu_hat[1:] if result.mu_hat.size > 1 else result.mu_hat
    mu = mu_sign * later[np.isfinite(later)]
    return {
        "blew_up": bool(times),
        "t_blowup_s": min(times) if times else None,
        "input_limit_Nm": float(input_limit),
        "min_mu_hat": float(mu.min()) if mu.size else None,
        "mu_hat_crossed_zero": bool(mu.min() <= 0.0) if mu.size else None,
    }


def default_perturbation(
    robot: RobotModel,
    window: tuple[float, float],
    *,
    payload_fraction: float | None = None,
    friction: float | None = None,
    step_torque: float | None = None,
    step_time: float | None = None,
) -> tuple[Perturbation, dict[str, Any]]:
    """The perturbed plant of the comparison (:mod:`pinadapt.plant.perturbation`) and how its numbers were chosen.

    Defaults (:data:`PERTURBATION_DEFAULTS`): a point payload of 30% of the
    last link's mass at the tool point, viscous friction D_i = 1% of joint i's
    effort limit per rad/s, a step torque τ_d,i = 10% of it from a quarter into
    the steady-state window. ``friction`` [N·m·s/rad] and ``step_torque`` [N·m]
    give one value for every joint, ``step_time`` the step's time [s].

    Returns:
        The perturbation, and its description (``Perturbation.describe()``) with the rule.
    """
    effort = effort_or_fallback(robot)
    d = PERTURBATION_DEFAULTS
    last = last_link_mass(robot)
    frac = d["payload_fraction"] if payload_fraction is None else float(payload_fraction)
    fric = d["friction_fraction"] * effort if friction is None else np.full(robot.m, float(friction))
    step = d["step_fraction"] * effort if step_torque is None else np.full(robot.m, float(step_torque))
    t0 = window[0] + d["step_window_fraction"] * (window[1] - window[0]) if step_time is None else float(step_time)
    pert = Perturbation(
        payload=Payload(mass_kg=frac * last),
        friction_Nms_rad=tuple(fric.tolist()),
        step=StepDisturbance(t0, tuple(step.tolist())),
    )
    rule = {
        "payload_fraction_of_last_link": frac,
        "last_link_mass_kg": last,
        "friction": "given" if friction is not None else f"{d['friction_fraction']:g} x effort limit per rad/s",
        "step": "given" if step_torque is not None else f"{d['step_fraction']:g} x effort limit",
        "step_time": "given" if step_time is not None else f"{d['step_window_fraction']:g} into the window",
    }
    return pert, {**pert.describe(), "rule": rule}
