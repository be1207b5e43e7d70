"""Private spatial-algebra kernels against Pinocchio's own SE3/Inertia algebra and numpy."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from vpf_sym.robots import _spatial

# Same float64 products in a different order: a few eps.
TOL = 1e-14


def _num(x) -> np.ndarray:
    return np.asarray(ca.DM(x), dtype=float)


@pytest.mark.parametrize(
    "axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1), (0, -1, 0), (0.3, -0.5, 0.81)]
)
def test_axis_rotation_is_the_exponential_map(axis):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    for angle in np.random.default_rng(0).uniform(-4, 4, 5):
        R = _num(_spatial._axis_rotation(axis, angle))
        np.testing.assert_allclose(R, pin.exp3(angle * axis), atol=TOL, err_msg=str(axis))


def test_inertia_to_parent_matches_pinocchio():
    rng = np.random.default_rng(1)
    inertia = pin.Inertia.Random()
    M = pin.SE3(pin.exp3(rng.standard_normal(3)), rng.standard_normal(3))
    m, c = inertia.mass, inertia.lever
    Io = inertia.inertia + m * (c @ c * np.eye(3) - np.outer(c, c))
    h, Io_p = _spatial._inertia_to_parent(
        m, ca.DM(m * c), ca.DM(Io), ca.DM(M.rotation), ca.DM(M.translation)
    )
    ref = M.act(inertia)
    c_p = ref.lever
    np.testing.assert_allclose(_num(h).ravel(), m * c_p, atol=TOL)
    Io_ref = ref.inertia + m * (c_p @ c_p * np.eye(3) - np.outer(c_p, c_p))
    np.testing.assert_allclose(_num(Io_p), Io_ref, atol=10 * TOL)


def test_motion_and_force_transforms_match_se3_actions():
    rng = np.random.default_rng(2)
    M = pin.SE3(pin.exp3(rng.standard_normal(3)), rng.standard_normal(3))
    R, p = ca.DM(M.rotation), ca.DM(M.translation)
    v, w, f, n = (rng.standard_normal(3) for _ in range(4))
    child = M.actInv(pin.Motion(v, w))
    vc, wc = _spatial._motion_to_child(R, p, ca.DM(v), ca.DM(w))
    np.testing.assert_allclose(_num(vc).ravel(), child.linear, atol=TOL)
    np.testing.assert_allclose(_num(wc).ravel(), child.angular, atol=TOL)
    parent = M.act(pin.Force(f, n))
    fp, np_ = _spatial._force_to_parent(R, p, ca.DM(f), ca.DM(n))
    np.testing.assert_allclose(_num(fp).ravel(), parent.linear, atol=TOL)
    np.testing.assert_allclose(_num(np_).ravel(), parent.angular, atol=TOL)


def test_ldl_solve_matches_numpy():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((6, 6))
    D = A @ A.T + 6 * np.eye(6)
    b = rng.standard_normal(6)
    x = _num(_spatial.ldl_solve(ca.SX(ca.DM(D)), ca.SX(ca.DM(b)))).ravel()
    np.testing.assert_allclose(x, np.linalg.solve(D, b), rtol=1e-12)
