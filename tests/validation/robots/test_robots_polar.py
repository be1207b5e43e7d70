"""The polar manipulator (paper Sec. VI, eq. 30) against its closed form, MATH.md [4].

    D = diag(M r^2, M),  c = [2 M r r' theta', -M r theta'^2],  g = 0,
    x = r (cos theta, sin theta, 0),  J = [r e_theta, e_r],
    ddq = ((tau - 2 M r r' theta') / (M r^2), (F + M r theta'^2) / M),

checked for the numeric (Pinocchio) and the symbolic (CasADi) model and two masses.
"""

import numpy as np
import pytest

from vpf_sym.robots import load, random_states

# Closed form and model evaluate the same few products: rounding only, ~1e-16 relative;
# 1e-12 absolute-relative (entries are O(M r^2) <= 62.5) leaves a wide margin.
TOL = 1e-12
N_STATES = 100
MASSES = [1.0, 2.5]


def closed_form(M, q, dq, u):
    th, r = q
    dth, dr = dq
    e_r, e_th = np.array([np.cos(th), np.sin(th), 0.0]), np.array([-np.sin(th), np.cos(th), 0.0])
    return {
        "D": np.diag([M * r**2, M]),
        "c": np.array([2 * M * r * dr * dth, -M * r * dth**2]),
        "g": np.zeros(2),
        "fk": r * e_r,
        "jacobian": np.column_stack([r * e_th, e_r]),
        "forward_dynamics": np.array(
            [(u[0] - 2 * M * r * dr * dth) / (M * r**2), (u[1] + M * r * dth**2) / M]
        ),
    }


@pytest.fixture(scope="module", params=MASSES, ids=lambda m: f"M={m}")
def polar(request):
    M = request.param
    robot = load("polar") if M == 1.0 else load("polar", mass=M)  # default mass is 1 kg
    q, dq = random_states(robot, N_STATES, rng=5)
    u = np.random.default_rng(6).standard_normal(q.shape)
    return M, robot, q, dq, u


def _call(f, name, q, dq, u, shape):
    args = {"c": (q, dq), "forward_dynamics": (q, dq, u)}.get(name, (q,))
    return np.asarray(f(*args), dtype=float).reshape(shape)


@pytest.mark.parametrize("side", ["numeric", "symbolic"])
def test_polar_matches_closed_form(polar, side):
    M, robot, Q, dQ, U = polar
    impl = robot if side == "numeric" else robot.symbolic()
    for q, dq, u in zip(Q, dQ, U, strict=True):
        exact = closed_form(M, q, dq, u)
        for name, value in exact.items():
            got = _call(getattr(impl, name), name, q, dq, u, value.shape)
            scale = max(1.0, np.max(np.abs(value)))
            assert np.max(np.abs(got - value)) <= TOL * scale, (side, M, name, q, dq)


def test_polar_model_facts():
    robot = load("polar")
    assert robot.nq == 2 and robot.joint_names == ["theta", "r"]
    assert robot.joint_types == ["revolute", "prismatic"]
    assert robot.lower[1] > 0, "r = 0 is the polar singularity: D = diag(0, M)"
    assert robot.ee_frame == "gripper"
    # in the horizontal plane the Cartesian inertia is the point mass itself (MATH.md section 2)
    q = np.array([0.4, 1.7])
    J = robot.jacobian(q)[:2]
    Lam = np.linalg.inv(J).T @ robot.D(q) @ np.linalg.inv(J)
    np.testing.assert_allclose(Lam, np.eye(2), atol=1e-14)


def test_mass_scales_the_dynamics():
    q, dq = np.array([0.2, 2.0]), np.array([0.3, -0.5])
    light, heavy = load("polar"), load("polar", mass=3.0)
    np.testing.assert_allclose(heavy.D(q), 3.0 * light.D(q), rtol=1e-15)
    np.testing.assert_allclose(heavy.c(q, dq), 3.0 * light.c(q, dq), rtol=1e-15)
