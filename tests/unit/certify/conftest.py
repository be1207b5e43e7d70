"""Fixtures of the certify tests.

A planar 3-link arm (uniform rods) built directly in CasADi: D(q), c(q, dq), g(q).

Test helper for the certify tests (independent of vpf_sym.robots): the mass matrix from the
link Jacobians, D = sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i, the Coriolis vector from
c = (dD/dt) dq - 1/2 d/dq (dq^T D dq), gravity from the potential energy (g along -y).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

LENGTHS = (1.0, 0.8, 0.6)  # [m]
MASSES = (2.0, 1.5, 1.0)  # [kg]
GRAVITY = 9.81  # [m/s^2]


def arm3():
    """Return (q, dq, D, c, g) as SX symbols/expressions, and the fully extended D11."""
    q = ca.SX.sym("q", 3)
    dq = ca.SX.sym("dq", 3)
    D = ca.SX.zeros(3, 3)
    V = 0
    base = ca.SX.zeros(2)
    angle = 0
    for i, (li, mi) in enumerate(zip(LENGTHS, MASSES, strict=True)):
        angle = angle + q[i]
        e = ca.vertcat(ca.cos(angle), ca.sin(angle))
        com = base + 0.5 * li * e
        Jv = ca.jacobian(com, q)
        Jw = ca.horzcat(*[1 if j <= i else 0 for j in range(3)])
        inertia = mi * li**2 / 12.0
        D = D + mi * (Jv.T @ Jv) + inertia * (Jw.T @ Jw)
        V = V + mi * GRAVITY * com[1]
        base = base + li * e
    c = ca.jtimes(D @ dq, q, dq) - 0.5 * ca.gradient(dq.T @ D @ dq, q)
    g = ca.gradient(V, q)
    return q, dq, D, c, g


def extended_d11() -> float:
    """D11 at q2 = q3 = 0 (the arm straight): the inertia of the whole arm about joint 1, the
    maximum of D11 over all configurations (every cross term cos(.) <= 1)."""
    total = 0.0
    r = 0.0
    for li, mi in zip(LENGTHS, MASSES, strict=True):
        total += mi * li**2 / 12.0 + mi * (r + 0.5 * li) ** 2
        r += li
    return total


def d11_numeric(q2: np.ndarray, q3: np.ndarray) -> np.ndarray:
    """Closed form of D11(q2, q3) (independent of the CasADi build)."""
    (l1, l2, l3), (m1, m2, m3) = LENGTHS, MASSES
    r1, r2, r3 = l1 / 2, l2 / 2, l3 / 2
    i1, i2, i3 = (m * li**2 / 12 for m, li in zip(MASSES, LENGTHS, strict=True))
    return (
        i1 + i2 + i3 + m1 * r1**2
        + m2 * (l1**2 + r2**2 + 2 * l1 * r2 * np.cos(q2))
        + m3 * (l1**2 + l2**2 + r3**2 + 2 * l1 * l2 * np.cos(q2) + 2 * l2 * r3 * np.cos(q3)
                + 2 * l1 * r3 * np.cos(q2 + q3))
    )


@pytest.fixture(scope="session")
def arm3_model():
    """The 3-link arm: (q, dq, D, c, g) SX symbols and expressions."""
    return arm3()


@pytest.fixture(scope="session")
def arm3_max_d11() -> float:
    """The largest D11 of the 3-link arm (arm straight), from the closed form."""
    return extended_d11()
