"""Interval inverse (preconditioned Krawczyk) and the D^-1 forms built on it (solve_form.py).

Truth: float ``numpy.linalg.inv``, CasADi evaluation and a closed form (2R arm, Cramer's rule)
at random points of random boxes; the enclosures must contain every value, up to the rounding
of the float value of the point itself (relative slack POINT_RTOL).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vpf_sym.certify.bnb import maximize
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.solve_form import SolveFormFunction, inverse_enclosure

# float evaluation of a point (LU of a 4x4 / 6x6, a few hundred operations): relative error
# below ~1e-12 for the condition numbers here (< 1e3)
POINT_RTOL = 1e-10
N_BOXES = 50
N_POINTS = 200
# first-order enclosure: halving the radius halves the width (ratio 0.5); allow 0.35..0.65
# for the second-order terms still present at these radii
RATIO_RANGE = (0.35, 0.65)


def _spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


def _contains(enc_lo, enc_hi, vals):
    slack = POINT_RTOL * np.maximum(np.abs(vals), 1.0)
    return np.all(vals >= enc_lo - slack) and np.all(vals <= enc_hi + slack)


def test_inverse_encloses_every_matrix_of_the_box():
    rng = np.random.default_rng(0)
    n = 4
    mids = np.array([_spd(rng, n) for _ in range(N_BOXES)])
    rad = 0.05 * np.abs(mids).max(axis=(1, 2), keepdims=True) * rng.random((N_BOXES, n, n))
    Y = inverse_enclosure(Interval(mids - rad, mids + rad))
    assert np.all(np.isfinite(Y.lo)) and np.all(np.isfinite(Y.hi))
    for b in range(N_BOXES):
        Ds = mids[b] + rad[b] * rng.uniform(-1, 1, (N_POINTS, n, n))
        Ds[:3] = mids[b] + rad[b] * rng.choice([-1.0, 1.0], (3, n, n))  # corners
        assert _contains(Y.lo[b], Y.hi[b], np.linalg.inv(Ds))


def test_inverse_width_is_first_order_and_wide_boxes_are_unbounded():
    rng = np.random.default_rng(1)
    D0 = _spd(rng, 5)[None]
    widths = []
    for r in (1e-2, 5e-3, 2.5e-3):
        Y = inverse_enclosure(Interval(D0 - r, D0 + r))
        widths.append(np.max(Y.hi - Y.lo))
    ratios = np.array(widths[1:]) / np.array(widths[:-1])
    assert np.all((ratios > RATIO_RANGE[0]) & (ratios < RATIO_RANGE[1])), ratios
    # a box containing a singular matrix cannot be enclosed: the whole line, never a wrong bound
    Y = inverse_enclosure(Interval(np.zeros((1, 2, 2)) - 1.0, np.zeros((1, 2, 2)) + 1.0))
    assert np.all(Y.lo == -np.inf) and np.all(Y.hi == np.inf)


def _two_link():
    """Planar 2R arm, unit links and masses at the link ends: closed-form inertia."""
    q = ca.SX.sym("q", 2)
    c2 = ca.cos(q[1])
    D = ca.vertcat(ca.horzcat(3 + 2 * c2, 1 + c2), ca.horzcat(1 + c2, 1 + 0 * c2))
    return q, D


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_solve_form_contains_true_values_and_is_tight(sign):
    rng = np.random.default_rng(2)
    q, D = _two_link()
    e = ca.SX.sym("e", 2)
    z = ca.vertcat(q, e)
    M = ca.SX.sym("M", 2, 2)
    f = SolveFormFunction(z, D, M, ca.bilin(M, e, e) + ca.sin(q[0]) * (M @ e)[1], "f", sign)
    c = np.hstack([rng.uniform(-2, 2, (N_BOXES, 2)), rng.uniform(-1, 1, (N_BOXES, 2))])
    c[:, 1] = rng.uniform(0.5, 2.5, N_BOXES)  # away from the singular elbow q2 = pi
    excess = []
    for r in (0.02, 0.01):
        box = Interval(c - r, c + r)
        enc = f.enclose(box)
        pts = box.lo[:, None, :] + rng.random((N_BOXES, N_POINTS, 4)) * (2 * r)
        vals = f.evaluate(pts.reshape(-1, 4)).reshape(N_BOXES, N_POINTS)
        # closed form: D^-1 of the 2R arm by Cramer's rule
        qq, ee = pts[..., :2], pts[..., 2:]
        c2 = np.cos(qq[..., 1])
        a, b, d = 3 + 2 * c2, 1 + c2, np.ones_like(c2)
        det = a * d - b * b
        Me = np.stack([(d * ee[..., 0] - b * ee[..., 1]) / det,
                       (-b * ee[..., 0] + a * ee[..., 1]) / det], axis=-1)
        exact = sign * (np.sum(ee * Me, axis=-1) + np.sin(qq[..., 0]) * Me[..., 1])
        np.testing.assert_allclose(vals, exact, rtol=1e-12, atol=1e-12)
        assert _contains(enc.lo, enc.hi, vals)
        excess.append(np.median((enc.hi - enc.lo)[:, 0] - (vals.max(1) - vals.min(1))))
    # centred form: the overestimation is second order (ratio ~0.25 when r halves; < 0.4)
    assert excess[1] < 0.4 * excess[0], excess


def test_solve_form_bound_by_branch_and_bound_is_sound():
    rng = np.random.default_rng(3)
    q, D = _two_link()
    e = ca.SX.sym("e", 2)
    M = ca.SX.sym("M", 2, 2)
    f = SolveFormFunction(ca.vertcat(q, e), D, M, ca.bilin(M, e, e), "m", -1.0)
    # e on the face e_1 = 1 of the cube (m > 0: a relative gap is meaningful)
    lo, hi = np.array([-1.0, 0.5, 1.0, -1.0]), np.array([1.0, 2.0, 1.0, 1.0])
    r = maximize(f, lo, hi, rel_gap=0.01, max_time=20.0, progress=False)
    assert r.converged and np.isfinite(r.bound)
    pts = lo + rng.random((10_000, 4)) * (hi - lo)
    assert np.max(f.evaluate(pts)) <= r.bound


def test_solve_form_nonsymmetric_matrix_contains_true_values():
    """The Jacobian ``-M dD M`` and the column-major layout, on a non-symmetric ``D``."""
    rng = np.random.default_rng(4)
    q = ca.SX.sym("q", 3)
    D = ca.vertcat(ca.horzcat(2 + ca.cos(q[1]), q[2], 0), ca.horzcat(0.1 * q[0], 3, 0),
                   ca.horzcat(0, 0.2 * q[1], 1 + q[2] ** 2))
    M = ca.SX.sym("M", 3, 3)
    f = SolveFormFunction(q, D, M, M[0, 0] + 2 * M[1, 2] - M[2, 1], "g")
    c = rng.uniform(-1, 1, (N_BOXES, 3))
    box = Interval(c - 0.05, c + 0.05)
    enc = f.enclose(box)
    pts = box.lo[:, None, :] + rng.random((N_BOXES, N_POINTS, 3)) * 0.1
    Dn = ca.Function("D", [q], [D])
    for b in range(N_BOXES):
        inv = np.array([np.linalg.inv(np.array(Dn(p))) for p in pts[b]])
        vals = inv[:, 0, 0] + 2 * inv[:, 1, 2] - inv[:, 2, 1]
        assert _contains(enc.lo[b], enc.hi[b], vals)
