"""pinadapt: robust adaptive control of robot arms with unknown dynamics.

Implements the controller of Xu & Ioannou, "Robust adaptive control for a
class of MIMO nonlinear systems with guaranteed error bounds": the law (51),
the adaptive laws (54a-b) and the switching function (56), on arms loaded
from URDF with Pinocchio (the plant, which the controller never sees).

Data flows one way: robot → bounds → design constants → controller →
simulation (or your own loop) → results → figures and summaries.
"""

from pinadapt.control.constants import DesignConstants
from pinadapt.control.controller import ControlTerms, RobustAdaptiveController
from pinadapt.control.digital import DigitalController
from pinadapt.control.layout import OutputLayout, manipulator_desired, manipulator_state
from pinadapt.control.networks import DirectMu, Networks, RBFLayer, StructuredMu
from pinadapt.design.approximation import ApproximationFit, OperatingRegion, estimate_psi, load_weights, save_weights
from pinadapt.design.paper import paper_constants
from pinadapt.design.placement import default_networks
from pinadapt.design.procedure import DesignReport, Inequality, check_design, deltas, design_constants
from pinadapt.errors import (
    AssumptionError,
    BoundNotHeldError,
    ConfigError,
    DesignConstantError,
    InfeasibleDesignError,
    NonFiniteError,
    PinadaptError,
    PinadaptTypeError,
    RobotModelError,
    ShapeError,
    TrajectoryError,
    ViewerError,
)
from pinadapt.plant.base import CallablePlant
from pinadapt.plant.bounds import BBounds, estimate_b_bounds, robot_b_bounds, symmetric_part_eigenvalues
from pinadapt.plant.workspace import Workspace, box_workspace, per_sample
from pinadapt.sim.result import SimulationResult
from pinadapt.trajectories.base import Sinusoid, paper_trajectory
from pinadapt.trajectories.limits import JointLimits, TrajectoryCheck, check_trajectory
from pinadapt.trajectories.moves import CallableTrajectory, QuinticMoves, quintic_move
from pinadapt.trajectories.robot_defaults import RobotSetup, default_setup, home_sinusoid

__version__ = "0.1.0"

__all__ = [
    "ApproximationFit",
    "ArmController",
    "AssumptionError",
    "AutoDesign",
    "BBounds",
    "BoundNotHeldError",
    "CallablePlant",
    "CallableTrajectory",
    "ConfigError",
    "ControlTerms",
    "DesignConstantError",
    "DesignConstants",
    "DesignReport",
    "DigitalController",
    "DirectMu",
    "Inequality",
    "InfeasibleDesignError",
    "JointLimits",
    "Networks",
    "NonFiniteError",
    "OperatingRegion",
    "OutputLayout",
    "OverrunPolicy",
    "PinadaptError",
    "PinadaptTypeError",
    "QuinticMoves",
    "RBFLayer",
    "RealtimeSetup",
    "RobotInterface",
    "RobotModelError",
    "RobotSetup",
    "RobustAdaptiveController",
    "Sensing",
    "SensorModel",
    "Setup",
    "ShapeError",
    "SimulationResult",
    "Sinusoid",
    "StructuredMu",
    "TrajectoryCheck",
    "TrajectoryError",
    "UdpRobot",
    "ViewerError",
    "Workspace",
    "__version__",
    "auto_design",
    "box_workspace",
    "check_design",
    "check_trajectory",
    "default_networks",
    "default_setup",
    "deltas",
    "design_constants",
    "estimate_b_bounds",
    "estimate_psi",
    "home_sinusoid",
    "load_controller",
    "load_weights",
    "manipulator_desired",
    "manipulator_state",
    "paper_constants",
    "paper_trajectory",
    "per_sample",
    "quintic_move",
    "rk4_hold",
    "robot_b_bounds",
    "run_loop",
    "save_controller",
    "save_weights",
    "setup",
    "simulate",
    "symmetric_part_eigenvalues",
]


_REALTIME = ("OverrunPolicy", "RealtimeSetup", "RobotInterface", "UdpRobot", "run_loop")


def __getattr__(name: str):  # these import pinocchio: load them only when asked for
    if name == "RobotModel":
        from pinadapt.plant.robot import RobotModel

        return RobotModel
    if name in _REALTIME:  # the wall-clock loop: sockets and scheduling, loaded when asked for
        from pinadapt.realtime import interface, loop

        return getattr(loop if hasattr(loop, name) else interface, name)
    if name in ("AutoDesign", "auto_design"):
        from pinadapt.design import auto as autodesign

        return getattr(autodesign, name)
    if name == "simulate":  # the public closed loop (scipy, the plant's integrator)
        from pinadapt.sim.closed_loop import simulate_controller

        return simulate_controller
    if name in ("ArmController", "load_controller", "save_controller"):  # the deploy side: no model library
        from pinadapt import deploy

        return getattr(deploy, name)
    if name == "rk4_hold":  # the plant's integrator over one sample, torque held (what `run` integrates with)
        from pinadapt.sim.zoh import rk4_hold

        return rk4_hold
    if name in ("Sensing", "SensorModel"):
        if name == "Sensing":
            from pinadapt.control.sensing import Sensing

            return Sensing
        from pinadapt.sim.sensors import SensorModel

        return SensorModel
    if name in ("setup", "Setup"):  # the one-call set-up (imports pinocchio through the robot model)
        from pinadapt.design import setup as setup_module

        return getattr(setup_module, name)
    raise AttributeError(f"module 'pinadapt' has no attribute {name!r}")
