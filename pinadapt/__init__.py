"""pinadapt: robust adaptive control of robot arms with unknown dynamics.

Implements the controller of Xu & Ioannou, "Robust adaptive control for a
class of MIMO nonlinear systems with guaranteed error bounds": the law (51),
the adaptive laws (54a-b) and the switching function (56), on arms loaded
from URDF with Pinocchio (the plant, which the controller never sees).

Data flows one way: robot → bounds → design constants → controller →
simulation (or your own loop) → results → figures and summaries.
"""

from pinadapt.approximation import ApproximationFit, OperatingRegion, estimate_psi, load_weights, save_weights
from pinadapt.bounds import BBounds, estimate_b_bounds, robot_b_bounds, symmetric_part_eigenvalues
from pinadapt.constants import DesignConstants
from pinadapt.controller import ControlTerms, RobustAdaptiveController
from pinadapt.design import DesignReport, Inequality, check_design, deltas, design_constants
from pinadapt.digital import DigitalController
from pinadapt.errors import (
    AssumptionError,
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
from pinadapt.layout import OutputLayout, manipulator_desired, manipulator_state
from pinadapt.networks import DirectMu, Networks, RBFLayer, StructuredMu
from pinadapt.placement import default_networks
from pinadapt.plant import CallablePlant
from pinadapt.result import SimulationResult
from pinadapt.robot_setup import RobotSetup, default_setup, home_sinusoid
from pinadapt.scenarios import paper_constants
from pinadapt.trajectory import Sinusoid, paper_trajectory
from pinadapt.trajectory_limits import JointLimits, TrajectoryCheck, check_trajectory
from pinadapt.trajectory_moves import CallableTrajectory, QuinticMoves, quintic_move
from pinadapt.workspace import Workspace, box_workspace, per_sample

__version__ = "0.1.0"

__all__ = [
    "ApproximationFit",
    "AssumptionError",
    "AutoDesign",
    "BBounds",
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
    "PinadaptError",
    "PinadaptTypeError",
    "QuinticMoves",
    "RBFLayer",
    "RobotModelError",
    "RobotSetup",
    "RobustAdaptiveController",
    "ShapeError",
    "SimulationResult",
    "Sinusoid",
    "StructuredMu",
    "TrajectoryCheck",
    "TrajectoryError",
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
    "load_weights",
    "manipulator_desired",
    "manipulator_state",
    "paper_constants",
    "paper_trajectory",
    "per_sample",
    "quintic_move",
    "robot_b_bounds",
    "save_weights",
    "symmetric_part_eigenvalues",
]


def __getattr__(name: str):  # these import pinocchio: load them only when asked for
    if name == "RobotModel":
        from pinadapt.robot import RobotModel

        return RobotModel
    if name in ("AutoDesign", "auto_design"):
        from pinadapt import autodesign

        return getattr(autodesign, name)
    raise AttributeError(f"module 'pinadapt' has no attribute {name!r}")
