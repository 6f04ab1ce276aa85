"""pinadapt: robust adaptive control of robot arms with unknown dynamics.

Implements the controller of Xu & Ioannou, "Robust adaptive control for a
class of MIMO nonlinear systems with guaranteed error bounds": the law (51),
the adaptive laws (54a-b) and the switching function (56), on arms loaded
from URDF with Pinocchio (the plant, which the controller never sees).

Data flows one way: robot → bounds → design constants → controller →
simulation (or your own loop) → results → figures and summaries.
"""

from pinadapt.constants import DesignConstants
from pinadapt.controller import ControlTerms, RobustAdaptiveController
from pinadapt.digital import DigitalController
from pinadapt.errors import (
    AssumptionError,
    DesignConstantError,
    InfeasibleDesignError,
    NonFiniteError,
    PinadaptError,
    PinadaptTypeError,
    RobotModelError,
    ShapeError,
    TrajectoryError,
)
from pinadapt.layout import OutputLayout, manipulator_desired, manipulator_state
from pinadapt.networks import DirectMu, Networks, RBFLayer, StructuredMu
from pinadapt.placement import default_networks
from pinadapt.plant import CallablePlant
from pinadapt.result import SimulationResult
from pinadapt.scenarios import paper_constants
from pinadapt.trajectory import Sinusoid, paper_trajectory

__version__ = "0.1.0"

__all__ = [
    "AssumptionError",
    "CallablePlant",
    "ControlTerms",
    "DesignConstantError",
    "DesignConstants",
    "DigitalController",
    "DirectMu",
    "InfeasibleDesignError",
    "Networks",
    "NonFiniteError",
    "OutputLayout",
    "PinadaptError",
    "PinadaptTypeError",
    "RBFLayer",
    "RobotModelError",
    "RobustAdaptiveController",
    "ShapeError",
    "SimulationResult",
    "Sinusoid",
    "StructuredMu",
    "TrajectoryError",
    "__version__",
    "default_networks",
    "manipulator_desired",
    "manipulator_state",
    "paper_constants",
    "paper_trajectory",
]


def __getattr__(name: str):  # RobotModel imports pinocchio: load it only when asked for
    if name == "RobotModel":
        from pinadapt.robot import RobotModel

        return RobotModel
    raise AttributeError(f"module 'pinadapt' has no attribute {name!r}")
