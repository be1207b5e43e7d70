"""Pieces of the LAC: N-D constructions are exactly orthogonal to Q_n; partition helpers."""

import numpy as np

from vpf_sym.control.fields import NdLac, RadialBandField, blind_direction, projected_goal
from vpf_sym.control.obstacles import Ball
from vpf_sym.control.partition import choose_cuts, smooth_labels_periodic

EXACT = 1e-12


def _unit_rows(rng, m, d):
    u = rng.normal(size=(m, d))
    return u / np.linalg.norm(u, axis=1)[:, None]


def test_nd_constructions_orthogonal():
    rng = np.random.default_rng(0)
    Qn = _unit_rows(rng, 500, 5)
    g = _unit_rows(rng, 1, 5)[0]
    assert np.max(np.abs(np.sum(projected_goal(Qn, g, 0.05) * Qn, axis=1))) < EXACT
    a, b = np.eye(5)[0], np.eye(5)[1]
    qt = blind_direction(Qn, 1.0, np.stack([a, b]))
    assert np.max(np.abs(np.sum(qt * Qn, axis=1))) < EXACT
    # the sense: at Qn = a the blind LAC points along +b
    np.testing.assert_allclose(blind_direction(a[None], 1.0, np.stack([a, b]))[0], b, atol=1e-4)
    # 2-D blind is R90 Qn
    q2 = _unit_rows(rng, 10, 2)
    np.testing.assert_allclose(blind_direction(q2, -1.0, None), np.c_[q2[:, 1], -q2[:, 0]])


def test_skew_lac_on_radial_field():
    rng = np.random.default_rng(1)
    ball = Ball((0.0, 0.0, 0.0), 1.0)
    a, b = np.eye(3)[0], np.eye(3)[2]
    W = np.outer(b, a) - np.outer(a, b)
    pts = _unit_rows(rng, 40, 3)
    lac = NdLac(a, -a, "skew", pts, (pts[:, 0] > 0).astype(float), 0.5, 0.05, g=a, skew=W)
    f = RadialBandField(ball, 0.4, 0.15, lac=lac)
    x = _unit_rows(rng, 300, 3) * rng.uniform(1.0, 1.4, 300)[:, None]
    smp = f.sample(x)
    assert np.max(np.abs(np.sum(smp.Qt * smp.Qn, axis=1))) < EXACT
    assert np.all((smp.chi_T >= 0) & (smp.chi_T <= 1))
    np.testing.assert_allclose(smp.eta, 1 - smp.chi_T)


def test_chi_eroded_and_smooth():
    P = 10.0
    params = np.arange(40) * P / 40
    labels = ((params > 2.0) & (params < 7.0)).astype(float)  # T samples 2.25 .. 6.75
    grid, chi = smooth_labels_periodic(params, labels, P, width=0.5, erode=1.0)
    # nearest-sample T region [2.125, 6.875], eroded by 1, smoothed over +-0.5
    assert np.all(chi[(grid < 2.6) | (grid > 6.4)] == 0.0)  # LAC fully on into Gamma_T
    assert np.allclose(chi[(grid > 3.65) & (grid < 5.35)], 1.0, atol=1e-12)  # off inside T
    assert np.max(np.abs(np.diff(chi))) < 0.1  # smooth transition


def test_choose_cuts_defaults_and_overrides():
    th = np.arange(36) * 2 * np.pi / 36
    pts = np.c_[np.cos(th), np.sin(th)]
    labels = (pts[:, 1] < 0.2).astype(float)  # lower part swept to the target: Gamma_T
    x_start, x_target = np.array([0.3, 3.0]), np.array([0.0, -3.0])
    xi_r, xi_n = choose_cuts(None, pts, labels, th, x_start, x_target)
    np.testing.assert_allclose(xi_r, [0.0, -1.0], atol=1e-12)
    assert xi_n[1] >= 0.2 and xi_n[0] < 0  # in Gamma_0, on the far (long-arc) side
    xr, xn = choose_cuts(None, pts, labels, th, x_start, x_target, xi_r=(1.0, 0.0),
                         xi_n=(-1.0, 0.0))
    np.testing.assert_array_equal(xr, [1.0, 0.0])
    np.testing.assert_array_equal(xn, [-1.0, 0.0])
