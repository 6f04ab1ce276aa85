"""Exception hierarchy of pinadapt.

Every error pinadapt raises on purpose derives from :class:`PinadaptError`.
The subclasses also derive from the built-in exception a Python user would
expect (``ValueError`` for bad values and shapes, ``TypeError`` for wrong
types), so ``except ValueError`` keeps working in user code. Messages give
the actual and the expected value.
"""

from __future__ import annotations

from typing import Any


class PinadaptError(Exception):
    """Root of every error raised on purpose by pinadapt."""


class ShapeError(PinadaptError, ValueError):
    """An array argument has the wrong shape.

    Attributes:
        name: the argument's name.
        actual: the shape received.
        expected: the shape expected.
    """

    def __init__(self, name: str, actual: tuple[int, ...], expected: tuple[int, ...]) -> None:
        self.name = name
        self.actual = actual
        self.expected = expected
        super().__init__(f"{name}: expected shape {expected}, got {actual}")


class NonFiniteError(PinadaptError, ValueError):
    """An array argument holds NaN or inf where a finite value is required."""


class DesignConstantError(PinadaptError, ValueError):
    """A design constant is outside its admissible range.

    Attributes:
        name: the constant's name as in the paper (``delta_mu``, ``Phi``, ...).
        value: the value received.
        requirement: what it must satisfy, e.g. ``"> 0"``.
    """

    def __init__(self, name: str, value: object, requirement: str) -> None:
        self.name = name
        self.value = value
        self.requirement = requirement
        super().__init__(f"design constant {name} = {value!r} must be {requirement}")


class InfeasibleDesignError(PinadaptError, ValueError):
    """A condition of the design procedure cannot be met.

    Attributes:
        inequality: the condition, with its equation number.
        lhs: its left-hand side.
        rhs: its right-hand side.
        advice: what to change.
    """

    def __init__(self, inequality: str, lhs: float, rhs: float, advice: str = "") -> None:
        self.inequality = inequality
        self.lhs = lhs
        self.rhs = rhs
        self.advice = advice
        text = f"design condition {inequality} fails: {lhs:.6g} vs {rhs:.6g}"
        super().__init__(text + (f"; {advice}" if advice else ""))

    def __reduce__(self) -> tuple[Any, ...]:  # pickled by its own arguments (a worker process raises it)
        return (type(self), (self.inequality, self.lhs, self.rhs, self.advice))


class BoundNotHeldError(InfeasibleDesignError):
    """The design cannot hold the bound asked; ``smallest_bound_deg`` [deg] is the one it predicts it can hold."""

    def __init__(self, inequality: str, lhs: float, rhs: float, advice: str, smallest_bound_deg: float) -> None:
        self.smallest_bound_deg = float(smallest_bound_deg)
        super().__init__(inequality, lhs, rhs, advice)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.inequality, self.lhs, self.rhs, self.advice, self.smallest_bound_deg))


class RobotModelError(PinadaptError, ValueError):
    """A robot cannot be loaded or does not fit the controller's class (3)."""


class TrajectoryError(PinadaptError, ValueError):
    """A desired trajectory is malformed or leaves the robot's limits."""


class ConfigError(PinadaptError, ValueError):
    """A configuration file (e.g. of ``pinadapt sweep``) is malformed or holds a bad value."""


class CampaignError(PinadaptError, RuntimeError):
    """A sweep cannot reach its workers (a Dask scheduler) or lost them; finished rows are kept."""


class AssumptionError(PinadaptError, ValueError):
    """An assumption of the paper does not hold (for example Assumption 1)."""


class ViewerError(PinadaptError, RuntimeError):
    """The 3D viewer (meshcat) cannot be started or a recording cannot be made."""


class PinadaptTypeError(PinadaptError, TypeError):
    """An argument has the wrong type."""


class OutputPathError(PinadaptError, ValueError):
    """An output path (``--out``, ``--record``, ...) cannot be written; checked before any work."""


class OutputLockedError(PinadaptError, RuntimeError):
    """Another process is writing the same output (a sweep file); pinadapt refuses a second writer."""
