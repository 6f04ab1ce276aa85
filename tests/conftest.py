"""Shared fixtures: the closed-form two-link arm of (86) as plain numpy."""

from __future__ import annotations

import numpy as np
import pytest

I1, M1, LC1, IE, ME, LCE, L1, DE = 0.12, 1.0, 0.5, 0.25, 2.0, 0.6, 1.0, np.radians(30.0)
A1 = I1 + M1 * LC1**2 + IE + ME * LCE**2 + ME * L1**2
A2 = IE + ME * LCE**2
A3 = ME * L1 * LCE * np.cos(DE)
A4 = ME * L1 * LCE * np.sin(DE)


def closed_form_H(q: np.ndarray) -> np.ndarray:
    """H(q) of (86)."""
    c, s = np.cos(q[1]), np.sin(q[1])
    h12 = A2 + A3 * c + A4 * s
    return np.array([[A1 + 2 * A3 * c + 2 * A4 * s, h12], [h12, A2]])


def closed_form_Cqdot(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, q̇) q̇ of (86)."""
    h = A3 * np.sin(q[1]) - A4 * np.cos(q[1])
    C = np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])
    return C @ qd


@pytest.fixture(scope="session")
def closed_form_plant():
    """The two-link arm (89) as a CallablePlant: q̈ = -H⁻¹Cq̇ + H⁻¹τ."""
    from pinadapt.plant import CallablePlant

    def f(q, qd):
        return -np.linalg.solve(closed_form_H(q), closed_form_Cqdot(q, qd))

    def B(q, qd):
        return np.linalg.inv(closed_form_H(q))

    return CallablePlant(f, B, 2)


@pytest.fixture(scope="session")
def two_link():
    from pinadapt.robot import RobotModel

    return RobotModel.load("two_link")
