"""ur5 band (ur5-ball): the affine-arithmetic enclosures hold against Pinocchio on small boxes,
where they are tight (a wrong remainder shows there first, not on the wide boxes that the
branch-and-bound soundness test ends with).

Boxes of ``y`` (the certifier's band parameters) of relative half-widths 0.003-0.1 around
random points; states inside each box are mapped to ``q(y)`` by the CasADi chart and every
value compared is computed by Pinocchio (``robot.D``, ``robot.c``), not by the CasADi twin:
``D``, ``m = e_n^T D^-1 e_n``, ``|P_n D^-1 e_n|^2`` and ``-phi_n(q, v)`` at velocities of the
declared ball (random ones and the certifier's ``v*``).
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify.interval import Interval

N_BOXES = 48
N_POINTS = 6  # states per box (each with 4 velocities)
# CasADi twin vs Pinocchio: rounding only (~1e-15 relative over ~1e3 operations); values of
# D^-1 forms are amplified by cond(D) <= ~1e3 on the band: 1e-10 relative covers both.
MODEL_RTOL = 1e-10


@pytest.fixture(scope="module")
def ur5_boxes(ur5_conditions):
    sc, robot, o, oc, cell = ur5_conditions
    lo, hi = cell.roots(oc.delta_d)
    rng = np.random.default_rng(11)
    k = rng.integers(0, lo.shape[0], N_BOXES)
    span = hi[k] - lo[k]
    c = lo[k] + span * rng.random((N_BOXES, lo.shape[1]))
    h = span * np.exp(rng.uniform(np.log(0.003), np.log(0.1), (N_BOXES, 1)))
    box = Interval(np.maximum(c - h, lo[k]), np.minimum(c + h, hi[k]))
    pts = box.lo[:, None, :] + (box.hi - box.lo)[:, None, :] * rng.random(
        (N_BOXES, N_POINTS, lo.shape[1]))
    return sc, robot, o, cell, box, pts, rng


def _state(cell, o, y):
    q = np.asarray(cell.q(y)).ravel()
    d = q - np.asarray(o.center, float)
    return q, d / np.linalg.norm(d)


def _tol(x):
    return MODEL_RTOL * (1.0 + np.abs(x))


def test_ur5_affine_inertia_enclosure_contains_pinocchio(ur5_boxes):
    _, robot, o, cell, box, pts, _ = ur5_boxes
    f = cell.neg_phi.velocity_sup
    d = f._data(box)
    assert d.D is not None
    for b in range(N_BOXES):
        for y in pts[b]:
            D = robot.D(_state(cell, o, y)[0])
            assert np.all(D >= d.D.lo[b] - _tol(D)) and np.all(D <= d.D.hi[b] + _tol(D)), b


def test_ur5_affine_forms_contain_pinocchio_values(ur5_boxes):
    _, robot, o, cell, box, pts, _ = ur5_boxes
    m_lo = -cell.m.negated().enclose(box).hi[:, 0]
    k_hi = cell.coupling.enclose(box).hi[:, 0]
    assert np.all(np.isfinite(m_lo)) and np.all(np.isfinite(k_hi))
    for b in range(N_BOXES):
        for y in pts[b]:
            q, e = _state(cell, o, y)
            w = np.linalg.solve(robot.D(q), e)
            m = e @ w
            k2 = np.sum((w - (e @ w) * e) ** 2)
            assert m >= m_lo[b] - _tol(m), (b, m, m_lo[b])
            assert k2 <= k_hi[b] + _tol(k2), (b, k2, k_hi[b])


def test_ur5_affine_velocity_sup_contains_pinocchio_values(ur5_boxes):
    sc, robot, o, cell, box, pts, rng = ur5_boxes
    f = cell.neg_phi.velocity_sup
    up = f.enclose(box).hi[:, 0]
    assert np.all(np.isfinite(up))
    V = sc.certify.max_speed
    kp, kd = np.asarray(sc.pd.kp, float), np.asarray(sc.pd.kd, float)
    qd = np.asarray(sc.target, float)
    excess = []
    for b in range(N_BOXES):
        best = -np.inf
        for y in pts[b]:
            q, e = _state(cell, o, y)
            H = (np.eye(6) - np.outer(e, e)) / np.linalg.norm(q - np.asarray(o.center, float))
            vs = rng.normal(size=(3, 6))
            vs = V * vs / np.linalg.norm(vs, axis=1, keepdims=True)
            vs = np.vstack([vs, np.array(f.state(y)["v"])])
            for v in vs:
                F = -kp * (q - qd) - kd * v - robot.c(q, v)
                val = -(e @ np.linalg.solve(robot.D(q), F)) - v @ H @ v
                assert val <= up[b] + _tol(val), (b, val, up[b])
                best = max(best, val)
        excess.append((up[b] - best) / abs(best))
    # informative, not only sound: on the smallest boxes the bound is close to the values
    small = np.argsort((box.hi - box.lo).max(axis=1))[: N_BOXES // 4]
    assert np.median(np.array(excess)[small]) < 0.05, np.array(excess)[small]
