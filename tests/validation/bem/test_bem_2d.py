"""2-D boundary elements against exact harmonic functions (MATH.md §8 exact tests).

Manufactured solutions: ``ln r``, ``x y``, ``Re z^3 = x^3 - 3 x y^2`` on the annulus 1 < r < 2
(Dirichlet data, spectral Nystrom); a fundamental solution centred in a rounded-rectangle hole
plus ``x^2 - y^2`` (the paper's slab); ``V = x`` and ``Re z^3`` on polygons with panels.
"""

import numpy as np
import pytest

from vpf_sym import bem

ANNULUS_V_TOL = 1e-8  # issue 3 target, with 2 x 250 = 500 unknowns (spectral: reaches ~1e-13)
ANNULUS_G_TOL = 1e-7  # issue 3 target for the gradient
NEAR_V_TOL = 1e-10  # close evaluation: graded Gauss panels, error ~ (1 + sqrt 2)^-32 ~ 1e-12
NEAR_G_TOL = 1e-8  # gradient: cancellation grows like eps |V| / d, 1e-16 / 1e-6 ~ 1e-10
SLAB_TOL = 1e-3  # issue 3 target (C^{1,1} curve: algebraic convergence)
IDENTITY_TOL = 1e-12  # [15] with exact data: trapezoidal rule, spectral on circles
SPECTRAL_DROP = 1e3  # error must fall 1,000x when nodes go 16 -> 32 (algebraic h^2 would give 4x)
PANEL_RATE = 2.0  # midpoint collocation of P0 panels: O(h^2) away from corners
RATE_TOL = 0.3  # allowance on fitted slopes (pre-asymptotic; scikit-fem style)


def _harmonics():
    return {
        "ln r": (
            lambda p: np.log(np.linalg.norm(p, axis=1)),
            lambda p: p / np.sum(p * p, axis=1)[:, None],
        ),
        "x y": (lambda p: p[:, 0] * p[:, 1], lambda p: p[:, ::-1].copy()),
        "Re z^3": (
            lambda p: p[:, 0] ** 3 - 3 * p[:, 0] * p[:, 1] ** 2,
            lambda p: np.stack([3 * p[:, 0] ** 2 - 3 * p[:, 1] ** 2, -6 * p[:, 0] * p[:, 1]], 1),
        ),
    }


def _annulus(n):
    return bem.Domain(outer=bem.sphere([0, 0], 2.0, n), holes=[bem.sphere([0, 0], 1.0, n)])


def _ring_points(rng, r_lo, r_hi, m):
    r = rng.uniform(r_lo, r_hi, m)
    a = rng.uniform(0, 2 * np.pi, m)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


@pytest.mark.parametrize("name", list(_harmonics()))
def test_annulus_dirichlet_spectral_accuracy(name):
    f, g = _harmonics()[name]
    dom = _annulus(250)
    assert dom.size <= 1000
    sol = bem.solve(dom, dirichlet=f)
    p = _ring_points(np.random.default_rng(0), 1.1, 1.9, 2000)
    v, grad = sol.evaluate(p)
    err_v = np.abs(v - f(p)).max() / np.abs(f(p)).max()
    err_g = np.abs(grad - g(p)).max() / np.abs(g(p)).max()
    assert err_v <= ANNULUS_V_TOL, f"{name}: V error {err_v:.2e}"
    assert err_g <= ANNULUS_G_TOL, f"{name}: grad error {err_g:.2e}"
    assert sol.diagnostics.unknowns == 500 and sol.diagnostics.residual < 1e-12


def test_annulus_mixed_and_neumann_data():
    """Neumann on the hole (nu into the hole), Dirichlet outside; then pure Neumann."""
    f, g = _harmonics()["Re z^3"]
    dom = _annulus(128)
    nu = np.concatenate([dom.domain_normals(0), dom.domain_normals(1)])
    nodes = np.concatenate([b.nodes for b in dom.boundaries])
    flux = np.sum(g(nodes) * nu, axis=1)
    hole_flux = lambda p: np.sum(g(p) * (-p / np.linalg.norm(p, axis=1)[:, None]), axis=1)  # noqa: E731
    sol = bem.solve(dom, dirichlet={"outer": f}, neumann={0: hole_flux})
    p = _ring_points(np.random.default_rng(1), 1.1, 1.9, 500)
    assert np.abs(sol.potential(p) - f(p)).max() < ANNULUS_V_TOL * 30
    np.testing.assert_allclose(sol.boundary_flux, flux, atol=1e-9)
    outer_flux = lambda p: np.sum(g(p) * p / np.linalg.norm(p, axis=1)[:, None], axis=1)  # noqa: E731
    pure = bem.solve(dom, neumann={"outer": outer_flux, 0: hole_flux})
    # Re z^3 has zero mean on both circles, matching the zero-mean normalisation
    assert np.abs(pure.potential(p) - f(p)).max() < ANNULUS_V_TOL * 30


def test_annulus_spectral_convergence():
    f, _ = _harmonics()["x y"]
    p = _ring_points(np.random.default_rng(2), 1.2, 1.8, 300)
    errs = [np.abs(bem.solve(_annulus(n), dirichlet=f).potential(p) - f(p)).max() for n in (16, 32)]
    assert errs[1] < errs[0] / SPECTRAL_DROP, f"errors {errs}"


@pytest.mark.parametrize("d", [1e-2, 1e-4, 1e-6])
def test_near_boundary_evaluation_accuracy(d):
    """Points at distance d from either circle, down to 1e-6 (node spacing ~0.05)."""
    f = lambda p: _harmonics()["Re z^3"][0](p) + np.log(np.linalg.norm(p, axis=1))  # noqa: E731
    g = lambda p: _harmonics()["Re z^3"][1](p) + p / np.sum(p * p, axis=1)[:, None]  # noqa: E731
    sol = bem.solve(_annulus(256), dirichlet=f)
    a = np.random.default_rng(3).uniform(0, 2 * np.pi, 50)
    u = np.stack([np.cos(a), np.sin(a)], axis=1)
    p = np.concatenate([(1 + d) * u, (2 - d) * u])
    v, grad = sol.evaluate(p)
    assert np.abs(v - f(p)).max() < NEAR_V_TOL * np.abs(f(p)).max()
    assert np.abs(grad - g(p)).max() < NEAR_G_TOL * np.abs(g(p)).max() * (1e-6 / d) ** 0.5 * 10


def test_rounded_rectangle_hole_in_circle():
    x0 = np.array([0.1, 0.05])
    f = lambda p: bem.fundamental(p - x0) + p[:, 0] ** 2 - p[:, 1] ** 2  # noqa: E731
    hole = bem.rounded_rectangle([-0.5, -0.2], [0.5, 0.2], 0.1, 96)
    dom = bem.Domain(outer=bem.sphere([0, 0], 1.5, 96), holes=[hole])
    sol = bem.solve(dom, dirichlet=f)
    p = np.random.default_rng(4).uniform(-1.4, 1.4, (4000, 2))
    p = p[dom.level(p) < -0.1]
    err = np.abs(sol.potential(p) - f(p)).max() / np.abs(f(p)).max()
    assert err <= SLAB_TOL, f"slab error {err:.2e}"


def test_representation_identities():
    """[15] with exact data: V inside, 0 outside (hole and beyond); V = 1 gives 1 inside."""
    f, g = _harmonics()["x y"]
    dom = _annulus(128)
    nu = np.concatenate([dom.domain_normals(0), dom.domain_normals(1)])
    nodes = np.concatenate([b.nodes for b in dom.boundaries])
    exact = bem.Solution(dom, f(nodes), np.sum(g(nodes) * nu, axis=1), np.ones(dom.size, bool),
                         None, 8.0)  # type: ignore[arg-type]  # fmt: skip
    inside = _ring_points(np.random.default_rng(5), 1.3, 1.7, 100)
    outside = np.concatenate([0.5 * inside / 1.5, 2.5 * inside / 1.5])
    np.testing.assert_allclose(exact.represent(inside)[0], f(inside), atol=IDENTITY_TOL)
    np.testing.assert_allclose(exact.represent(outside)[0], 0.0, atol=IDENTITY_TOL)
    ones = bem.Solution(dom, np.ones(dom.size), np.zeros(dom.size), np.ones(dom.size, bool),
                        None, 8.0)  # type: ignore[arg-type]  # fmt: skip
    np.testing.assert_allclose(ones.potential(inside), 1.0, atol=IDENTITY_TOL)


def test_polygon_mixed_problem_with_corners():
    """Unit square, V = 0 / 1 on x = 0 / 1 (element masks), dV/dnu = 0 on y = 0, 1: V = x."""
    sq = bem.polygon([[0, 0], [1, 0], [1, 1], [0, 1]], max_panel=0.025)
    sides = np.isclose(sq.nodes[:, 0], 0) | np.isclose(sq.nodes[:, 0], 1)
    sol = bem.solve(bem.Domain(outer=sq), dirichlet={"outer": (lambda p: p[:, 0], sides)},
                    neumann={"outer": (0.0, ~sides)})  # fmt: skip
    p = np.random.default_rng(6).uniform(0.1, 0.9, (300, 2))
    v, grad = sol.evaluate(p)
    assert np.abs(v - p[:, 0]).max() < 2e-4  # O(h^2) with corner singularities of the flux
    assert np.abs(grad - [1.0, 0.0]).max() < 2e-3
    # 1e-4 from the Neumann edge (h / 250): closed-form integrals of the P0 densities keep the
    # error at the density's own O(h) level (measured 5.5e-3 with h = 0.025)
    near = np.stack([np.linspace(0.1, 0.9, 50), np.full(50, 1e-4)], axis=1)
    assert np.abs(sol.potential(near) - near[:, 0]).max() < 1e-2


def test_polygon_panels_converge_at_second_order():
    f, _ = _harmonics()["Re z^3"]
    verts = [[-1, -1], [1, -1], [1.5, 0.5], [0, 1.2], [-1.3, 0.4]]
    p = np.random.default_rng(7).uniform(-0.4, 0.4, (200, 2))
    hs, errs = [0.1, 0.05, 0.025], []
    for h in hs:
        sol = bem.solve(bem.Domain(outer=bem.polygon(verts, max_panel=h)), dirichlet=f)
        errs.append(np.abs(sol.potential(p) - f(p)).max())
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert abs(slope - PANEL_RATE) < RATE_TOL, f"slope {slope:.2f}, errors {errs}"


def test_lac_like_sector_mixed_problem():
    """Band 1 < r < 2 cut by the rays theta = 0, pi/2 (flow lines of ln r; MATH.md §7 LAC):
    V = 0 / 1 on the rays, dV/dnu = 0 on both arcs (polylines). Exact: V = 2 theta / pi, so
    grad V is orthogonal to the radial direction (the PPC flow)."""
    k = 32
    th = np.linspace(0, np.pi / 2, k + 1)
    outer = np.stack([2 * np.cos(th), 2 * np.sin(th)], axis=1)
    inner = np.stack([np.cos(th[::-1]), np.sin(th[::-1])], axis=1)
    b = bem.polygon(np.concatenate([[[1.0, 0.0]], outer, inner[:-1]]), max_panel=1 / k)
    rays = (np.abs(b.nodes[:, 1]) < 1e-12) | (np.abs(b.nodes[:, 0]) < 1e-12)
    on_y = lambda p: np.where(np.abs(p[:, 0]) < 1e-9, 1.0, 0.0)  # noqa: E731
    sol = bem.solve(bem.Domain(outer=b), dirichlet={"outer": (on_y, rays)},
                    neumann={"outer": (0.0, ~rays)})  # fmt: skip
    rng = np.random.default_rng(8)
    r, a = rng.uniform(1.1, 1.9, 300), rng.uniform(0.1, np.pi / 2 - 0.1, 300)
    p = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    v, g = sol.evaluate(p)
    g_exact = 2 / np.pi * np.stack([-np.sin(a), np.cos(a)], axis=1) / r[:, None]
    assert np.abs(v - 2 * a / np.pi).max() < 2e-4  # measured 7e-5 (O(h^1.5), corners)
    assert np.abs(g - g_exact).max() < 2e-3 * np.abs(g_exact).max()  # measured 8e-4
