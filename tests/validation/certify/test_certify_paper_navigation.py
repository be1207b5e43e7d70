"""Certified gains also navigate (MATH.md §4 pointwise alternative, §6 numerical certificate).

paper-fig7 with ``gains = "certified"``: the certificate passes rigorously, its gains select the
pointwise ``alpha1'`` (so the normal rest level sits next to ``Gamma_delta_d``, where
``V2t ~ 1`` and the LAC has authority), ``alpha2`` is sized at those rest levels with no floor
on ``V2t``, and the closed loop reaches the target within the scenario's duration without
entering ``Gamma``. (Session 1: the uniform [8a] ``alpha1'`` put the rest level near
``Gamma_delta``, ``V2t ~ 6e-4``, and the arm stalled there.)
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from vpf_sym.certify import certify
from vpf_sym.control._pointwise import EPS_KEY
from vpf_sym.control.bands import ROUNDING
from vpf_sym.scenario import load_scenario
from vpf_sym.sim import simulate

SCENARIO = "paper-fig7"
TARGET_ERROR = 0.05  # [m]: the scenario's target tolerance (issue 5: final error < 0.05)
MAX_ALPHA2 = 10.0  # a non-stiff LAC: session 1's no-floor uniform policy needed ~1.2e3
# The speed check simulates with the controller's compiled SX twin (same law to ~1e-15); the two
# paths then agree to the integrator's tolerance (DOP853, rtol 1e-8 relative steps) amplified
# over 100 s; measured 1.1e-7 relative on the peak band speed: 1e-4 leaves room, and a twin
# that dropped a steering term would move the peak by far more.
SPEED_RTOL = 1e-4


def test_certified_gains_reach_the_target_without_penetration():
    sc = load_scenario(SCENARIO)
    cert = certify(sc, progress=False)  # cached across the certify validation modules
    assert cert.passed and not cert.void
    g = cert.gains["slab"]
    assert g[EPS_KEY] > 0  # the pointwise law
    assert 0 < g["alpha2"] < MAX_ALPHA2
    detail = next(c.detail for c in cert.conditions if c.name.startswith("[12]"))
    assert "no floor" in detail
    certified = dc.replace(sc, steering=dc.replace(sc.steering, gains="certified"))
    # bounded: the scenario's own horizon (100 s), moderate gains (no stiff LAC)
    assert certified.sim.duration <= 100.0
    res = simulate(certified, seed=0, trajectory=True)
    m = res.metrics
    rho = ROUNDING * sc.obstacles[0].band
    assert m.reached and m.final_error < TARGET_ERROR and not m.penetrated, m
    assert np.min(m.min_clearance) > rho, m.min_clearance
    # the certificate's speed check (SX twin) saw the peak band speed of this (Python) run
    from vpf_sym.scenario.check import load_robot

    robot, tr = load_robot(sc), res.trajectory
    band = tr.clearance[:, 0] < rho + sc.obstacles[0].band
    peak = max(float(np.linalg.norm(robot.jacobian(q)[:2] @ dq))
               for q, dq in zip(tr.q[band], tr.dq[band], strict=True))
    assert cert.speed_check["controller"] == "CasADi SX twin"
    seen = cert.speed_check["max_speed_seen"]["slab"]
    assert abs(seen - peak) <= SPEED_RTOL * peak, (seen, peak)


def test_the_speed_check_falls_back_when_the_twin_differs():
    import casadi as ca

    from vpf_sym.certify._speed_check import TWIN_RTOL, _fast_controller, _twin_agrees
    from vpf_sym.scenario.check import load_robot

    sc = load_scenario(SCENARIO)
    certify(sc, progress=False)  # cached: what gains = "certified" asks for
    certified = dc.replace(sc, steering=dc.replace(sc.steering, gains="certified"))
    fast = _fast_controller(certified, load_robot(sc))
    rng = np.random.default_rng(3)
    x = np.stack([rng.uniform(1.0, 2.5, 40), rng.uniform(1.25, 1.45, 40)], axis=1)  # in the band
    q = np.stack([np.arctan2(x[:, 1], x[:, 0]), np.linalg.norm(x, axis=1)], axis=1)
    dq = 0.3 * rng.normal(size=q.shape)
    assert _twin_agrees(fast, q, dq)
    qs, dqs = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    off = ca.Function("u", [qs, dqs], [fast._fn(qs, dqs) + 100 * TWIN_RTOL * (1 + ca.norm_2(
        fast._fn(qs, dqs)))])
    assert not _twin_agrees(type(fast)(fast._ctrl, off), q, dq)
