"""Residual (Rayleigh) enclosures of inverse-inertia forms (quadform.py, velocity_sup.py).

Model: the planar 3-link arm of ``conftest.py`` (D, c, g built in CasADi from the link
Jacobians, independent of vpf_sym.robots). Exact values: ``numpy.linalg.solve`` with ``D`` at
sampled points. Every enclosure must contain every sampled value; the lower end of the Rayleigh
form (the bound ``inf m`` uses) must converge quadratically as the box shrinks.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vpf_sym.certify.interval import Interval
from vpf_sym.certify.normform import NormForm
from vpf_sym.certify.quadform import BilinearForm, RayleighForm
from vpf_sym.certify.velocity_sup import VelocityBallSup
from vpf_sym.exceptions import InputError

N_BOXES = 24
N_POINTS = 120  # sampled points per box (corners included)
HALF_WIDTHS = (0.3, 0.005)
# Quadratic convergence of the centred form and of the residual term: slope 2 of
# log(excess) vs log(h); +-0.35 covers the h^3 terms at the widest of the four widths.
CONV_SLOPE, CONV_TOL = 2.0, 0.35
# Values are compared after outward rounding: containment is exact, only float evaluation of
# the sampled values (numpy solve of a 3x3, cond < 1e3) differs from the exact: 1e-12 relative.
EVAL_RTOL = 1e-12
KP, KD = np.array([2.0, 3.0, 4.0]), np.array([1.0, 2.0, 0.5])  # [N m/rad], [N m s/rad]
QD = np.array([0.3, -0.2, 0.5])  # [rad]
V_BALL = 0.7  # [rad/s]
# Tightness at a box of half-width TIGHT_H: the function's own range over it (|grad| ~ 1e2, so
# ~1e-7) plus the first-order excess of the natural-form terms (~1e3 h): 1e-5 covers both.
TIGHT_H, TIGHT_ABS = 1e-9, 1e-5
CURV = 0.5  # H = (I - e e^T) / CURV (a ball of radius 0.5 in joint space)


@pytest.fixture(scope="module")
def forms(arm3_model):
    q, dq, D, c, g = arm3_model
    e = ca.vertcat(ca.cos(q[0]), ca.sin(q[0]) * ca.cos(q[1]), ca.sin(q[0]) * ca.sin(q[1]))
    F0 = -KP * (q - QD) - g
    P = ca.SX.eye(3) - e @ e.T
    Df = ca.Function("D", [q], [D])
    return {
        "q": q, "dq": dq, "D": D, "c": c, "e": e, "F0": F0, "P": P, "Df": Df,
        "ef": ca.Function("e", [q], [e]), "F0f": ca.Function("F0", [q], [F0]),
        "cf": ca.Function("c", [q, dq], [c]),
    }


def _boxes(rng, h):
    mid = rng.uniform(-2.5, 2.5, (N_BOXES, 3))
    return Interval(mid - h, mid + h)


def _points(rng, box, k):
    lo, hi = box.lo[k], box.hi[k]
    corners = np.array(np.meshgrid(*zip(lo, hi, strict=True))).reshape(3, -1).T
    return np.vstack([corners, lo + rng.random((N_POINTS - 8, 3)) * (hi - lo)])


def _exact(fm, name, q):
    """Exact values at points q (k, 3) (numpy solves of the 3x3 inertia)."""
    q = np.atleast_2d(q)
    D = np.array(fm["Df"](q.T)).reshape(3, len(q), 3).transpose(1, 0, 2)
    e = np.array(fm["ef"](q.T)).T
    w = np.linalg.solve(D, e[:, :, None])[:, :, 0]
    m = np.sum(e * w, axis=1)
    if name == "m":
        return m
    if name == "bilinear":
        F0 = np.array(fm["F0f"](q.T)).T
        return np.sum(e * np.linalg.solve(D, F0[:, :, None])[:, :, 0], axis=1)
    return np.sum((w - m[:, None] * e) ** 2, axis=1)


def _build(fm, name, sign=1.0):
    if name == "m":
        return RayleighForm(fm["q"], fm["D"], fm["e"], "m", sign)
    if name == "bilinear":
        return BilinearForm(fm["q"], fm["D"], fm["e"], fm["F0"], "b", sign)
    return NormForm(fm["q"], fm["D"], fm["e"], fm["P"], "n", sign)


@pytest.mark.parametrize("name", ["m", "bilinear", "coupling"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("h", HALF_WIDTHS)
def test_form_enclosures_contain_exact_values(forms, name, sign, h):
    f = _build(forms, name, sign)
    rng = np.random.default_rng(11)
    box = _boxes(rng, h)
    enc = f.enclose(box)
    for k in range(N_BOXES):
        pts = _points(rng, box, k)
        vals = sign * _exact(forms, name, pts)
        tol = EVAL_RTOL * np.abs(vals).max()
        assert enc.lo[k, 0] <= vals.min() + tol, (name, sign, h, k, enc.lo[k, 0], vals.min())
        assert enc.hi[k, 0] >= vals.max() - tol, (name, sign, h, k, enc.hi[k, 0], vals.max())
        np.testing.assert_allclose(f.evaluate(pts[:3])[:, 0], vals[:3], rtol=1e-9,
                                   err_msg=f"{name} float value")


def test_rayleigh_lower_bound_converges_quadratically(forms):
    """excess(h) = min over the box of m - lower end ~ C h^2 (the box at a generic point)."""
    f = _build(forms, "m")
    c = np.array([0.7, 1.1, -0.4])
    hs = np.array([0.08, 0.04, 0.02, 0.01])
    rng = np.random.default_rng(3)
    excess = []
    for h in hs:
        box = Interval(c[None] - h, c[None] + h)
        pts = _points(rng, box, 0)
        true_min = _exact(forms, "m", pts).min()  # monotone on small boxes: at a corner
        excess.append(true_min - f.enclose(box).lo[0, 0])
    slope = np.polyfit(np.log(hs), np.log(excess), 1)[0]
    assert abs(slope - CONV_SLOPE) < CONV_TOL, (slope, excess)


def test_upper_end_is_infinite_where_the_box_is_too_wide(forms):
    """beta >= 1: no remainder bound, the enclosure says so instead of guessing."""
    f = _build(forms, "bilinear")
    enc = f.enclose(Interval(np.array([[-3.0, -3.0, -3.0]]), np.array([[3.0, 3.0, 3.0]])))
    assert enc.hi[0, 0] == np.inf and enc.lo[0, 0] == -np.inf


def _neg_phi(fm, q, v):
    """-phi_n(q, v) from the arm's model with numpy (MATH.md [7], joint space)."""
    D = np.array(fm["Df"](q))
    e = np.array(fm["ef"](q)).ravel()
    F = np.array(fm["F0f"](q)).ravel() - KD * v - np.array(fm["cf"](q, v)).ravel()
    H = (np.eye(3) - np.outer(e, e)) / CURV
    return -(e @ np.linalg.solve(D, F)) - v @ H @ v


@pytest.fixture(scope="module")
def vsup(forms):
    fm = forms
    H = (ca.SX.eye(3) - fm["e"] @ fm["e"].T) / CURV
    q = fm["q"]
    return VelocityBallSup(q, q, fm["e"], fm["D"], fm["F0"], KD, lambda qq, vv: ca.substitute(
        ca.substitute(fm["c"], fm["dq"], vv), q, qq), H, V_BALL)


@pytest.mark.parametrize("h", (0.05, 0.005))
def test_velocity_sup_bounds_every_state_of_the_ball(forms, vsup, h):
    rng = np.random.default_rng(5)
    box = _boxes(rng, h)
    up = vsup.enclose(box).hi[:, 0]
    for k in range(N_BOXES):
        pts = _points(rng, box, k)[:40]
        u = rng.normal(size=(len(pts), 3))
        v = V_BALL * rng.random((len(pts), 1)) ** (1 / 3) * u / np.linalg.norm(u, axis=1,
                                                                             keepdims=True)
        vals = [_neg_phi(forms, p, vv) for p, vv in zip(pts, v, strict=True)]
        # and the state the form reports for each point (the near-worst velocity)
        for p in pts[:5]:
            st = vsup.state(p)
            np.testing.assert_allclose(np.linalg.norm(st["v"]), V_BALL, rtol=1e-12)
            val = _neg_phi(forms, np.array(st["q"]), np.array(st["v"]))
            np.testing.assert_allclose(vsup.evaluate(p[None])[0, 0], val, rtol=1e-9,
                                       atol=1e-12)
            vals.append(val)
        assert up[k] >= max(vals), (h, k, up[k], max(vals))


def test_velocity_sup_is_tight_on_small_boxes(forms, vsup):
    """Near a point the bound exceeds the value attained at ``v = V u`` (``u = b / |b|``,
    ``b = K_d D^-1 e_n``) by the trust-region relaxation only,
    ``V^2 |Q u|^2 / (|b| / (2V) - lambda_+)`` with ``Q = sum_k w_k Gamma_k - H``
    (module docstring of velocity_sup; ``lambda_+ <= |sigma| + ||Q - sigma I||_F``), plus
    O(h^2); and the reported value (fixed-point velocity) is at least that attained value."""
    c = np.array([0.7, 1.1, -0.4])
    val = vsup.evaluate(c[None])[0, 0]
    up = vsup.enclose(Interval(c[None] - TIGHT_H, c[None] + TIGHT_H)).hi[0, 0]
    D = np.array(forms["Df"](c))
    e = np.array(forms["ef"](c)).ravel()
    w = np.linalg.solve(D, e)
    cf = forms["cf"]
    eye = np.eye(3)
    Cw = np.array([[0.25 * (w @ np.array(cf(c, eye[i] + eye[j])).ravel()
                            - w @ np.array(cf(c, eye[i] - eye[j])).ravel())
                    for j in range(3)] for i in range(3)])  # polarisation: c is quadratic
    Q = Cw - (eye - np.outer(e, e)) / CURV
    b = KD * w
    u = b / np.linalg.norm(b)
    attained = _neg_phi(forms, c, V_BALL * u)
    ev = np.linalg.eigvalsh(Q)
    sigma = 0.5 * (ev[0] + ev[-1])
    lam = max(abs(sigma) + np.linalg.norm(Q - sigma * eye), 0.0)
    denom = np.linalg.norm(b) / (2 * V_BALL) - lam
    assert denom > 0
    relax = V_BALL**2 * np.sum((Q @ u) ** 2) / denom
    assert attained - TIGHT_ABS <= val <= up <= attained + relax + TIGHT_ABS, (
        attained, val, up, relax)


def test_velocity_sup_rejects_bad_input(forms):
    fm = forms
    H = ca.SX.zeros(3, 3)
    with pytest.raises(InputError, match="radius"):
        VelocityBallSup(fm["q"], fm["q"], fm["e"], fm["D"], fm["F0"], KD, None, H, np.inf)
    with pytest.raises(InputError, match="kd"):
        VelocityBallSup(fm["q"], fm["q"], fm["e"], fm["D"], fm["F0"], np.ones(4), None, H, 1.0)
