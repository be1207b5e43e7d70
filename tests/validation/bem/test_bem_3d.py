"""3-D boundary elements (flat P0 triangles) against exact harmonic functions.

Shell 1 < r < 2 on icospheres with ``u = 1/|x - x0| + x1 x2``, ``x0 = (0.3, 0.2, 0.1)`` inside the
hole (issue 3); a box hole with ``x1^2 + x2^2 - 2 x3^2``; identities of [15].
"""

import numpy as np
import pytest

from vpf_sym import bem

SHELL_V_TOL = 1e-4  # issue 3 target with <= 5,000 elements (here 2,560)
SHELL_G_TOL = 1e-3  # issue 3 target for the gradient
RATE = 3.0  # observed order: O(h^2) P0 flux, known data at quadrature accuracy; pre-asymptotic
RATE_TOL = 0.4
BOX_TOL = 2e-3  # box hole, 12 cells per edge: corners/edges make the flux singular, O(h^2)
IDENTITY_TOL = 1e-5  # V = 1: closed forms within 2 h, 6-point degree-4 rule beyond: ~(1/2)^6 / 6!
MIXED_TOL = 2e-3  # Neumann hole: V is unknown there, P0 (O(h^2), h ~ 0.25 at f = 5)
X0 = np.array([0.3, 0.2, 0.1])


def _u(p):
    return 1 / np.linalg.norm(p - X0, axis=1) + p[:, 0] * p[:, 1]


def _grad_u(p):
    d = p - X0
    r = np.linalg.norm(d, axis=1)
    return -d / r[:, None] ** 3 + np.stack([p[:, 1], p[:, 0], 0 * p[:, 0]], axis=1)


def _shell(freq):
    return bem.Domain(
        outer=bem.sphere([0, 0, 0], 2.0, freq), holes=[bem.sphere([0, 0, 0], 1.0, freq)]
    )


def _shell_points(rng, m=400, lo=1.2, hi=1.8):
    u = rng.normal(size=(m, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u * rng.uniform(lo, hi, m)[:, None]


def _errors(freq, p):
    sol = bem.solve(_shell(freq), dirichlet=_u)
    v, g = sol.evaluate(p)
    return (np.abs(v - _u(p)).max() / np.abs(_u(p)).max(),
            np.abs(g - _grad_u(p)).max() / np.abs(_grad_u(p)).max(), sol)  # fmt: skip


def test_shell_accuracy_and_rate():
    p = _shell_points(np.random.default_rng(0))
    e4, _, _ = _errors(4, p)
    e8, g8, sol = _errors(8, p)
    assert sol.diagnostics.unknowns == 2560
    assert e8 <= SHELL_V_TOL, f"V error {e8:.2e}"
    assert g8 <= SHELL_G_TOL, f"grad error {g8:.2e}"
    slope = np.log(e4 / e8) / np.log(2)
    assert abs(slope - RATE) < RATE_TOL, f"rate {slope:.2f} ({e4:.2e} -> {e8:.2e})"


def test_box_hole_and_trimesh_outer():
    f = lambda p: p[:, 0] ** 2 + p[:, 1] ** 2 - 2 * p[:, 2] ** 2  # noqa: E731
    outer = bem.sphere([0, 0, 0], 2.0, 5)
    mesh = bem.trimesh(outer.vertices, outer.elements)
    dom = bem.Domain(outer=mesh, holes=[bem.box([-0.6, -0.4, -0.3], [0.6, 0.4, 0.3], 8)])
    sol = bem.solve(dom, dirichlet=f)
    p = np.random.default_rng(1).uniform(-1.3, 1.3, (3000, 3))
    p = p[(np.abs(p).max(axis=1) > 0.9) & (np.linalg.norm(p, axis=1) < 1.6)][:300]
    err = np.abs(sol.potential(p) - f(p)).max() / np.abs(f(p)).max()
    assert err < BOX_TOL, f"box error {err:.2e}"


def test_identities_on_a_mesh():
    """[15] with V = 1, dV/dnu = 0 gives 1 inside, 0 outside (Gauss's theorem, solid angles)."""
    dom = _shell(3)
    ones = bem.Solution(dom, np.ones(dom.size), np.zeros(dom.size), np.ones(dom.size, bool),
                        None, 1.0)  # type: ignore[arg-type]  # fmt: skip
    rng = np.random.default_rng(2)
    inside = _shell_points(rng, 50, 1.3, 1.7)
    np.testing.assert_allclose(ones.represent(inside)[0], 1.0, atol=IDENTITY_TOL)
    outside = np.concatenate([_shell_points(rng, 50, 0.1, 0.7), _shell_points(rng, 50, 2.5, 3.0)])
    np.testing.assert_allclose(ones.represent(outside)[0], 0.0, atol=IDENTITY_TOL)


def test_mixed_neumann_hole():
    sol = bem.solve(_shell(5), dirichlet={"outer": _u},
                    neumann={0: lambda p: -np.sum(_grad_u(p) * p, axis=1)})  # fmt: skip
    p = _shell_points(np.random.default_rng(3), 200)
    err = np.abs(sol.potential(p) - _u(p)).max() / np.abs(_u(p)).max()
    assert err < MIXED_TOL, f"mixed error {err:.2e}"


@pytest.mark.parametrize("method", ["lu", "gmres"])
def test_solver_methods_agree(method):
    sol = bem.solve(_shell(3), dirichlet=_u, method=method)
    ref = bem.solve(_shell(3), dirichlet=_u, method="lu")
    np.testing.assert_allclose(sol.boundary_flux, ref.boundary_flux, rtol=1e-8, atol=1e-8)
    assert sol.diagnostics.residual < 1e-9
