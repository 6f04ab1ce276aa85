"""State layout of the plant class (3): outputs, relative degrees, the vector x.

The paper orders the state output by output (Section 2):

    x = [y_1, y_1', ..., y_1^(r_1-1), ..., y_m, ..., y_m^(r_m-1)],  r = r_1 + ... + r_m.

pinadapt keeps that order everywhere the controller sees a state. For a
manipulator (every r_i = 2) this is ``x = [q_1, q̇_1, q_2, q̇_2, ...]``, i.e.
``np.column_stack([q, qdot]).ravel()``; :func:`manipulator_state` builds it.

The desired trajectory at one instant is an array ``desired`` of shape
(m, r̄ + 1), r̄ = max r_i, output-major like x: ``desired[i, k]`` is
y_{d,i}^(k) for k = 0..r_i (entries beyond r_i are ignored). For a manipulator
``desired = np.column_stack([q_d, qdot_d, qddot_d])``, see
:func:`manipulator_desired`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pinadapt._validate import as_array, numeric_array
from pinadapt.errors import DesignConstantError, ShapeError

IntArray = NDArray[np.intp]
_FLOAT64 = np.dtype(np.float64)


@dataclass(frozen=True)
class OutputLayout:
    """Relative degrees r_i of the m outputs and the index maps they imply.

    Args:
        relative_degrees: r_i >= 1 for each output, shape (m,).
    """

    relative_degrees: tuple[int, ...]
    state_index: IntArray = field(init=False, repr=False, compare=False)
    top_index: IntArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            rd = tuple(int(r) for r in self.relative_degrees)
        except (TypeError, ValueError):
            need = "a sequence of whole numbers"
            raise DesignConstantError("relative_degrees", self.relative_degrees, need) from None
        if len(rd) == 0:
            raise DesignConstantError("relative_degrees", self.relative_degrees, "a non-empty sequence")
        for i, r in enumerate(rd):
            if r < 1:
                raise DesignConstantError(f"relative_degrees[{i}]", r, ">= 1")
        object.__setattr__(self, "relative_degrees", rd)
        width = max(rd) + 1
        # flat indices into desired.ravel() (shape (m, width)) that give y_d in x order
        state = [i * width + k for i, r in enumerate(rd) for k in range(r)]
        top = [i * width + r for i, r in enumerate(rd)]
        object.__setattr__(self, "state_index", np.asarray(state, dtype=np.intp))
        object.__setattr__(self, "top_index", np.asarray(top, dtype=np.intp))

    @classmethod
    def manipulator(cls, m: int) -> OutputLayout:
        """Layout of an m-joint manipulator: every r_i = 2."""
        if int(m) < 1:
            raise DesignConstantError("m", m, ">= 1")
        return cls((2,) * int(m))

    @property
    def m(self) -> int:
        """Number of outputs (joints)."""
        return len(self.relative_degrees)

    @property
    def r(self) -> int:
        """State dimension r = r_1 + ... + r_m."""
        return int(sum(self.relative_degrees))

    @property
    def desired_shape(self) -> tuple[int, int]:
        """Shape (m, max r_i + 1) of one desired sample."""
        return (self.m, max(self.relative_degrees) + 1)

    def split_desired(self, desired: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return (y_d in x order, shape (r,); y_d^(r) per output, shape (m,)). No checks."""
        flat = desired.ravel()
        return flat[self.state_index], flat[self.top_index]

    def check_state(self, x: ArrayLike) -> NDArray[np.float64]:
        """Validate a measured state x of shape (r,)."""
        return as_array(x, (self.r,), "x")

    def check_desired(self, desired: ArrayLike) -> NDArray[np.float64]:
        """Validate a desired sample of shape (m, max r_i + 1)."""
        return as_array(desired, self.desired_shape, "desired")


def manipulator_state(q: ArrayLike, qdot: ArrayLike) -> NDArray[np.float64]:
    """Pack joint positions and velocities into the paper's x.

    Args:
        q: joint positions, shape (m,), rad (m for prismatic joints).
        qdot: joint velocities, shape (m,), rad/s.

    Returns:
        x = [q_1, q̇_1, ..., q_m, q̇_m], shape (2m,).
    """
    if (  # the simulators' call: float64 vectors of one shape, a few attribute tests
        type(q) is np.ndarray
        and type(qdot) is np.ndarray
        and q.dtype is _FLOAT64
        and qdot.dtype is _FLOAT64
        and q.ndim == 1
        and qdot.shape == q.shape
    ):
        q_arr, v_arr = q, qdot
    else:
        q_arr = numeric_array(q, "q")
        if q_arr.ndim != 1:
            raise ShapeError("q", tuple(q_arr.shape), (q_arr.size,))
        v_arr = as_array(qdot, q_arr.shape, "qdot", finite=False)
    x = np.empty(2 * q_arr.size)
    x[0::2] = q_arr
    x[1::2] = v_arr
    return x


def manipulator_desired(q_d: ArrayLike, qdot_d: ArrayLike, qddot_d: ArrayLike) -> NDArray[np.float64]:
    """Stack a desired joint trajectory sample into shape (m, 3): [q_d, q̇_d, q̈_d] per joint."""
    q_arr = numeric_array(q_d, "q_d")
    if q_arr.ndim != 1:
        raise ShapeError("q_d", tuple(q_arr.shape), (q_arr.size,))
    shape = q_arr.shape
    return np.column_stack(
        [q_arr, as_array(qdot_d, shape, "qdot_d", finite=False), as_array(qddot_d, shape, "qddot_d", finite=False)]
    )


def unpack_manipulator_state(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Inverse of :func:`manipulator_state`: x of shape (2m,) or (N, 2m) to (q, qdot)."""
    arr = np.asarray(x, dtype=np.float64)
    pairs = arr.reshape((*arr.shape[:-1], arr.shape[-1] // 2, 2))
    return pairs[..., 0], pairs[..., 1]
