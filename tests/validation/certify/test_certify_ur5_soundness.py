"""ur5 joint-space band (scenario ur5-ball): the rigorous bound of ``inf m`` is finite and sound.

``m = e_n^T D(q)^-1 e_n`` over the inner band of the joint-space ball is bounded by
branch-and-bound with the interval inverse (solve_form.py; the symbolic 6x6 solve gave an
infinite bound). Independent check: 10,000 fresh states drawn uniformly on the inner band
(a random direction and a radius in ``[R, R + delta_d]``, not the certifier's cube-face
parametrisation), with ``D`` from Pinocchio (``robot.D``), not from the CasADi twin.
"""

from __future__ import annotations

import numpy as np

from vpf_sym.certify.bnb import maximize
from vpf_sym.certify.conditions import build_conditions
from vpf_sym.control.bands import band_params
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot

N_STATES = 10_000
MAX_TIME = 12.0  # s of branch-and-bound: finite after ~10 s (loose; the benchmark runs longer)
MODEL_RTOL = 1e-9  # CasADi twin vs Pinocchio: rounding only (~1e-15 over ~1e3 operations)
V_BAR = 0.5  # rad/s; m does not depend on the speed


def test_ur5_inf_m_rigorous_bound_is_finite_and_below_every_state():
    sc = load_scenario("ur5-ball")
    robot = load_robot(sc)
    o = sc.obstacles[0]
    oc = build_conditions(sc, robot, o, V_BAR)
    (cell,) = oc.cells
    lo, hi = cell.roots(oc.delta_d)
    neg_m = cell.m.negated()
    r = maximize(neg_m, lo, hi, rel_gap=0.05, max_time=MAX_TIME, progress=False)
    inf_m = -r.bound
    assert np.isfinite(inf_m)
    # the best value found is attained: the bound is below it
    assert inf_m <= -r.best_value
    rng = np.random.default_rng(7)
    _, delta_d = band_params(o)
    u = rng.normal(size=(N_STATES, 6))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    rad = o.radius + delta_d * rng.random(N_STATES)
    q = np.asarray(o.center, float) + rad[:, None] * u
    m = np.array([ui @ np.linalg.solve(robot.D(qi), ui) for qi, ui in zip(q, u, strict=True)])
    assert np.min(m) >= inf_m, (np.min(m), inf_m)
    # the CasADi twin agrees with Pinocchio at the certifier's worst point (same quantity)
    qb = np.asarray(cell.q(r.best_point)).ravel()
    eb = (qb - np.asarray(o.center, float)) / np.linalg.norm(qb - np.asarray(o.center, float))
    np.testing.assert_allclose(-r.best_value, eb @ np.linalg.solve(robot.D(qb), eb),
                               rtol=MODEL_RTOL)
