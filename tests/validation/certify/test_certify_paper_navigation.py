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
    res = simulate(certified, seed=0, trajectory=False)
    m = res.metrics
    rho = ROUNDING * sc.obstacles[0].band
    assert m.reached and m.final_error < TARGET_ERROR and not m.penetrated, m
    assert np.min(m.min_clearance) > rho, m.min_clearance
