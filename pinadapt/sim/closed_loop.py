"""The public closed loop: ``pinadapt.simulate(setup_or_controller, plant=..., t_final=...)``.

One sampled loop at the controller's rate, as ``pinadapt run`` runs it: per sample
the plant's sensors (:mod:`pinadapt.sim.sensors`: quantised, noisy angles, the
finite-difference velocity), ``tau = ctrl.step(t, q_m, qdot_m)``, the latency of
the controller's sensing (the torque takes effect d samples later), the plant's
drive (its effort and torque-rate limits), and the plant integrated over the
sample with the torque held (RK4, or the plant's own integrator for MuJoCo).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from pinadapt.deploy.controller import ArmController
from pinadapt.errors import DesignConstantError
from pinadapt.sim.result import SimulationResult

__all__ = ["simulate_controller"]


def simulate_controller(
    target: Any,
    *,
    plant: Any = None,
    t_final: float | None = None,
    q0: ArrayLike | None = None,
    qdot0: ArrayLike | None = None,
    seed: int | None = 0,
    substeps: int = 4,
    actuators: Any = None,
    disturbance: Any = None,
    perturbation: Any = None,
) -> SimulationResult:
    """Run a set-up's controller, or a given controller, on a plant (module docstring).

    Args:
        target: a :class:`~pinadapt.design.setup.Setup` (its :meth:`~pinadapt.design.setup.Setup.make_controller`
            is run on ``setup.robot``) or an :class:`~pinadapt.deploy.controller.ArmController`.
        plant: the simulated arm (anything with ``forward_dynamics(q, q̇, τ)``, ``m`` and
            ``effort_limit``); default the set-up's robot. Required with a controller.
        t_final: duration [s]; default the set-up's. Required with a controller.
        q0, qdot0: the start, shape (m,) [rad, rad/s]; default the set-up's q0 (or y_d(0)) at rest.
        seed: the sensor noise's seed (recorded in ``info["sensing"]``).
        substeps: RK4 steps per sample.
        actuators: the plant's drive: None (its own effort limits and 10 × effort per second), an
            :class:`~pinadapt.plant.actuators.ActuatorModel`, or False (an unlimited arm).
        disturbance: τ_ext(t, q, q̇) [N·m] added at the plant.
        perturbation: a :class:`~pinadapt.plant.perturbation.Perturbation` of ``plant`` (payload,
            friction, step torque); the controller is unchanged.

    Returns:
        The :class:`SimulationResult` (true state, reference, applied torque, the law's terms).
    """
    from pinadapt.sim.simulate import simulate

    if isinstance(target, ArmController):
        ctrl = target
        if plant is None or t_final is None:
            raise DesignConstantError("plant/t_final", None, "both, when simulating a controller (a set-up has them)")
        start = ctrl.trajectory.sample(0.0)[:, 0] if q0 is None else q0
    elif hasattr(target, "make_controller"):
        ctrl = target.make_controller()
        plant = target.robot if plant is None else plant
        t_final = target.t_final if t_final is None else t_final
        start = target.q0 if q0 is None else q0
    else:
        raise DesignConstantError("target", type(target).__name__, "a pinadapt Setup or an ArmController")
    sim_plant = plant
    if perturbation is not None:
        from pinadapt.plant.perturbation import PerturbedPlant

        sim_plant = PerturbedPlant(plant, perturbation)
        if disturbance is None:
            disturbance = perturbation.disturbance(plant.m)
    return simulate(
        plant=sim_plant,
        controller=ctrl.law,
        arm_controller=ctrl,
        trajectory=ctrl.trajectory,
        t_final=float(t_final),
        q0=np.asarray(start, dtype=np.float64),
        qdot0=qdot0,
        mode="sampled",
        rate_hz=1.0 / ctrl.sample_time,
        substeps=substeps,
        seed=seed,
        actuators=actuators,
        disturbance=disturbance,
    )
