"""Closed-form element integrals and Kress weights of vpf_sym.bem against brute force."""

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _nystrom2d, _panels2d
from vpf_sym.bem._triangle import triangle_terms

BRUTE_TOL = 2e-3  # midpoint rule on a 600^2 grid of the triangle: O(1/600^2 / d^2) relative
FD_STEP = 1e-6
FD_TOL = 1e-6  # central differences of a smooth closed form: h^2 + eps/h ~ 1e-10, margin
PANEL_TOL = 1e-9  # 400-point Gauss-Legendre, segment at distance >= 0.05: error << 1e-12
KRESS_TOL = 1e-12  # R_j integrate ln(4 sin^2) x trigonometric polynomials exactly


def _brute_triangle(x, tri, normal, n=600):
    u, v = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n, indexing="ij")
    keep = u + v < 1
    y = tri[0] + u[keep, None] * (tri[1] - tri[0]) + v[keep, None] * (tri[2] - tri[0])
    area = np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0])) / 2
    w = area / keep.sum()
    d = x - y
    r = np.linalg.norm(d, axis=1)
    return np.sum(w / r), np.sum(w * (d @ normal) / r**3)


@pytest.mark.parametrize(
    "x", [[0.3, 0.3, 0.8], [2.0, -1.0, -0.5], [0.4, 0.2, -0.15], [1.5, 1.5, 0.0]]
)
def test_triangle_closed_forms_match_brute_force(x):
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.1, 0.0], [0.2, 0.9, 0.3]])
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    n /= np.linalg.norm(n)
    x = np.asarray(x)
    i_s, om, g_s, g_om = triangle_terms(x[None], tri[None], n[None], True)
    want_i, want_om = _brute_triangle(x, tri, n)
    assert i_s[0] == pytest.approx(want_i, rel=BRUTE_TOL)
    assert om[0] == pytest.approx(want_om, rel=BRUTE_TOL, abs=1e-4)
    for k, e in enumerate(np.eye(3) * FD_STEP):
        plus = triangle_terms((x + e)[None], tri[None], n[None], False)
        minus = triangle_terms((x - e)[None], tri[None], n[None], False)
        assert g_s[0, k] == pytest.approx((plus[0] - minus[0])[0] / (2 * FD_STEP), abs=FD_TOL)
        assert g_om[0, k] == pytest.approx((plus[1] - minus[1])[0] / (2 * FD_STEP), abs=FD_TOL)


def test_segment_closed_forms_match_gauss_legendre():
    b = bem.polygon([[0.0, 0.0], [1.0, 0.2], [0.3, 1.0]])
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.5, 1.5, size=(40, 2))
    a = b.vertices[b.elements[:, 0]]
    e = b.vertices[b.elements[:, 1]] - a
    keep = []
    gx, gw = np.polynomial.legendre.leggauss(400)
    s, w = (gx + 1) / 2, gw / 2
    for p in x:
        y = a[:, None, :] + s[None, :, None] * e[:, None, :]
        dist = np.linalg.norm(p - y, axis=2).min()
        keep.append(dist > 0.05)
    x = x[np.array(keep)]
    i_log, theta, g_log, g_theta = _panels2d.segment_terms(x, b, True)
    y = a[None, :, None, :] + s[None, None, :, None] * e[None, :, None, :]
    d = x[:, None, None, :] - y
    r2 = np.sum(d * d, axis=3)
    h = b.weights[None, :, None]
    nd = np.einsum("mnqi,ni->mnq", d, b.normals)
    np.testing.assert_allclose(i_log, np.sum(0.5 * np.log(r2) * w * h, axis=2), atol=PANEL_TOL)
    np.testing.assert_allclose(theta, np.sum(nd / r2 * w * h, axis=2), atol=PANEL_TOL)
    np.testing.assert_allclose(
        g_log, np.sum(d / r2[..., None] * (w * h)[..., None], axis=2), atol=PANEL_TOL
    )
    grad_th = (b.normals[None, :, None, :] - 2 * (nd / r2)[..., None] * d) / r2[..., None]
    np.testing.assert_allclose(g_theta, np.sum(grad_th * (w * h)[..., None], axis=2), atol=1e-7)


@pytest.mark.parametrize("mode", [0, 1, 5, 31])
def test_kress_weights_integrate_log_sine_exactly(mode):
    """int_0^{2pi} ln(4 sin^2(s/2)) cos(m s) ds = -2 pi / m (m >= 1), 0 for m = 0."""
    n = 64
    s = 2 * np.pi * np.arange(n) / n
    got = np.sum(_nystrom2d.kress_weights(n) * np.cos(mode * s))
    want = 0.0 if mode == 0 else -2 * np.pi / mode
    assert got == pytest.approx(want, abs=KRESS_TOL)
