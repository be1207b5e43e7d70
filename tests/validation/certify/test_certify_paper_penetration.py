"""Meaning of the certified gains, by simulation (polar arm, slab; MATH.md [8a], [8b]).

Entries into the inner band at the declared speed ``v_bar``, from 200 positions on
``Gamma_delta_d`` all round the slab and 200 directions (up to 75 deg off the inward normal):
with the certified ``alpha1'`` and ``C_qdot`` the gripper never reaches ``Gamma`` (clearance to
the slab stays above ``rho``). With ``alpha1'`` cut well below its bound, the PD's pull through
the slab wins on the top face and the gripper crosses ``Gamma``: the bound is not vacuous.
Mode "spf" (PPC only): the certificate's ``alpha1'`` includes the LAC coupling, so it also
covers the PPC alone. The certified gains select the pointwise ``alpha1'(q, dq) = min(alpha1,
(-phi_n)_+ / m + eps)`` (MATH.md §4 alternative); the cuts scale its cap ``alpha1``.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from vpf_sym.certify import certify
from vpf_sym.control import build_controller
from vpf_sym.control.bands import ROUNDING
from vpf_sym.control.obstacles import Box
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot
from vpf_sym.sim import simulate

N_ENTRIES = 200
# [s]: in A_delta_d the inward speed decays at least like exp(-k t), k = C_qdot inf m_Q ~ 13 1/s,
# so after 1 s the depth still reachable is < v_bar e^-13 / k ~ 1e-7, far below the margin
# (min clearance - rho ~ 0.02); 2 s gave the same minima to 1e-5 on 20 entries.
ENTRY_DURATION = 1.0
RTOL = 1e-6  # integration error ~1e-6 relative: clearances agree with rtol 1e-8 to 1e-5
# [s]: with alpha1' too small the pull creeps in against the brake (C_qdot ~ 14.6 since the
# brake is sized on the level-set depth of V1n, issue #5: the creep is slow; 15 s did not cross)
CREEP_DURATION = 30.0
# cap multipliers tried: the pointwise law crosses once its cap (x the [8a] bound 6.92, with
# inf m_Q) falls well below the static pull on the top face (~0.3); 0.25, 0.1, 0.05 and 0.04
# (30 s: min clearance 0.097) were measured not to cross, 0.02 crosses (3 of 10 entries)
CUTS = (0.02,)
SCENARIO = "paper-fig7"


@pytest.fixture(scope="module")
def setting():
    sc = load_scenario(SCENARIO)
    robot = load_robot(sc)
    cert = certify(sc, progress=False)
    o = sc.obstacles[0]
    box = Box(tuple(o.lower), tuple(o.upper), name=o.name)
    rho = ROUNDING * o.band
    return sc, robot, cert, box, rho, 0.4 * o.band


def _entries(box, rho, delta_d, v_bar, rng, n, top_only=False):
    """Points of Gamma_delta_d and inward velocities of speed v_bar."""
    lo, hi = np.asarray(box.lower), np.asarray(box.upper)
    x = rng.uniform(lo - 1.0, hi + 1.0, (20 * n, 2))
    x = x[box.signed_distance(x) > 0]
    if top_only:
        x = x[(x[:, 1] > hi[1]) & (x[:, 0] > lo[0]) & (x[:, 0] < hi[0])]
    x = x[:n]
    e = box.normal(x)
    p = box.nearest(x) + (rho + delta_d) * e
    tau = np.stack([-e[:, 1], e[:, 0]], axis=1)
    beta = rng.uniform(-np.radians(75), np.radians(75), len(p))
    v = v_bar * (-np.cos(beta)[:, None] * e + np.sin(beta)[:, None] * tau)
    return p, v


def _run(sc, robot, ctrl, p, v, duration):
    """Minimum clearance to the slab of each entry (p, v) (field point and velocity)."""
    base = dc.replace(sc, sim=dc.replace(sc.sim, duration=duration, dt_output=0.01, rtol=RTOL,
                                         atol=1e-2 * RTOL))
    out = []
    for x0, v0 in zip(p, v, strict=True):
        q0 = np.array([np.arctan2(x0[1], x0[0]), np.linalg.norm(x0)])
        dq0 = np.linalg.solve(robot.jacobian(q0)[:2], v0)
        case = dc.replace(base, start=tuple(q0), start_velocity=tuple(dq0))
        out.append(simulate(case, controller=ctrl, robot=robot, trajectory=False)
                   .metrics.min_clearance[0])
    return np.array(out)


def _controller(sc, robot, gains):
    steer = dc.replace(sc.steering, mode="spf", gains=tuple(sorted(gains.items())))
    return build_controller(dc.replace(sc, steering=steer), robot)


@pytest.mark.slow
def test_certified_gains_never_let_the_gripper_reach_gamma(setting):
    sc, robot, cert, box, rho, delta_d = setting
    v_bar = cert.declared_speed["slab"]["v_bar"]
    p, v = _entries(box, rho, delta_d, v_bar, np.random.default_rng(31), N_ENTRIES)
    assert len(p) == N_ENTRIES
    clear = _run(sc, robot, _controller(sc, robot, cert.gains["slab"]), p, v, ENTRY_DURATION)
    assert np.all(clear > rho), f"min clearance {clear.min():.4g} <= rho = {rho}"


@pytest.mark.slow
def test_alpha1_well_below_its_bound_lets_the_gripper_cross_gamma(setting):
    sc, robot, cert, box, rho, delta_d = setting
    v_bar = cert.declared_speed["slab"]["v_bar"]
    p, v = _entries(box, rho, delta_d, v_bar, np.random.default_rng(32), 10, top_only=True)
    required = next(c.required for c in cert.conditions if c.name.startswith("[8a]"))
    crossed = {}
    for cut in CUTS:
        gains = dict(cert.gains["slab"], alpha1=cut * required)
        clear = _run(sc, robot, _controller(sc, robot, gains), p, v, CREEP_DURATION)
        crossed[cut] = bool(np.any(clear < rho))
    # the largest cut that penetrates says how far below the bound is needed
    assert any(crossed.values()), f"no penetration with alpha1' cut to {CUTS}: {crossed}"
    print(f"alpha1' bound {required:.4g}: Gamma crossed at multipliers "
          f"{[c for c, hit in crossed.items() if hit]}")
