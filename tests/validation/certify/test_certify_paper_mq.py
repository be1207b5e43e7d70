"""The paper certificate's ``inf m_Q`` and LAC coupling bounds hold for the controller's ``Q_n``.

At 10,000 fresh inner-band states round the slab (uniform points, distances from the control
layer's ``Box``, not the certifier's parametrisation), with ``Lambda^-1 = J D^-1 J^T`` from
Pinocchio (``robot.D``, ``robot.jacobian``) and ``Q_n`` from the controller's field
(``field.Qn``): ``e_n^T Lambda^-1 Q_n >= inf m_Q`` (the row [8a]/[8b] use) and
``|e_n^T Lambda^-1 Q_t| <= k_Q`` for the LAC direction ``Q_t = R90 Q_n`` (``|sigma| <= 1``);
the certified gains satisfy [8b] with the level-set depth; the bounds are not vacuous.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify import certify
from vpf_sym.control.bands import band_field
from vpf_sym.control.obstacles import Box
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot

N_STATES = 10_000
SCENARIO = "paper-fig7"
# Pinocchio and the bound differ by rounding only (~1e-15 relative)
ROUND = 1e-12
# not vacuous: the bound is within this fraction of the smallest m_Q seen (the angle bound is
# within 6 % of its sampled peak, inf m within 1.8 % of 1)
MQ_GAP = 0.1


@pytest.fixture(scope="module")
def setup():
    sc = load_scenario(SCENARIO)
    robot = load_robot(sc)
    cert = certify(sc, progress=False)
    o = sc.obstacles[0]
    fld = band_field(o, 2)
    box = Box(tuple(o.lower), tuple(o.upper), name=o.name)
    rng = np.random.default_rng(11)
    lo, hi = np.asarray(box.lower), np.asarray(box.upper)
    pad = fld.rho + fld.delta_d
    x = np.empty((0, 2))
    while len(x) < N_STATES:
        p = rng.uniform(lo - pad, hi + pad, (4 * N_STATES, 2))
        d = box.signed_distance(p) - fld.rho
        x = np.vstack([x, p[(d > 0) & (d < fld.delta_d)]])
    x = x[:N_STATES]
    q = np.stack([np.arctan2(x[:, 1], x[:, 0]), np.linalg.norm(x, axis=1)], axis=1)
    li = np.empty((N_STATES, 2, 2))
    for i, qi in enumerate(q):
        J = robot.jacobian(qi)[:2]
        li[i] = J @ np.linalg.solve(robot.D(qi), J.T)
    e = box.normal(x)
    Qn = fld.Qn(x)
    return cert, x, li, e, Qn


def test_mq_bound_holds_at_fresh_states(setup):
    cert, x, li, e, Qn = setup
    bound = cert.bounds["slab"]["m_Q"].rigorous
    mq = np.einsum("mi,mij,mj->m", e, li, Qn)
    worst = int(np.argmin(mq))
    assert mq[worst] >= bound - ROUND, f"m_Q {mq[worst]:.6g} at {x[worst]} below {bound:.6g}"
    assert bound >= (1 - MQ_GAP) * mq[worst], (bound, mq[worst])
    # the certificate's own best-found value is a real m_Q: not below the bound either
    assert cert.bounds["slab"]["m_Q"].optimized >= bound


def test_lac_coupling_bound_holds_at_fresh_states(setup):
    cert, _, li, e, Qn = setup
    kq = cert.bounds["slab"]["coupling_Q"].rigorous
    Qt = np.stack([-Qn[:, 1], Qn[:, 0]], axis=1)
    c = np.abs(np.einsum("mi,mij,mj->m", e, li, Qt))
    assert c.max() <= kq + ROUND, (c.max(), kq)
    assert c.max() >= 0.8 * kq, "k_Q vacuous: far above the coupling seen"


def test_gains_use_mq_and_level_depth(setup):
    cert = setup[0]
    b, g = cert.bounds["slab"], cert.gains["slab"]
    c8b = next(c for c in cert.conditions if c.name.startswith("[8b]"))
    assert c8b.passed and "level-set depth" in c8b.detail
    c8a = next(c for c in cert.conditions if c.name.startswith("[8a]"))
    assert c8a.passed
    s, m_q, k_q = b["phi"].rigorous, b["m_Q"].rigorous, b["coupling_Q"].rigorous
    assert c8a.required == pytest.approx((s + g["alpha2"] * k_q) / m_q, rel=1e-12)
    assert m_q < b["m"].rigorous  # the tilt of Q_n costs something on the slab
