"""BLAC conditions of the paper's polar scenario with the controller's own LAC (MATH.md §6).

- The rigorous [GT] bound (no rest point where the LAC is switched off, over the whole band on
  ``Gamma_T``) holds at fresh random points of that region, evaluated with independent formulas
  (MATH.md [5] for the drift, ``Box`` for the geometry, the built field's ``chi_T``, ``V2t``,
  ``Q_n`` and ``Q_t`` for the region, the LAC's pull, the PPC force a rest point would need
  and the sense toward ``xi_r``), and it is not vacuous.
- Meaning, by simulation: released at rest at the normal rest level anywhere on ``Gamma`` (off
  the fade of the repelling cut ``rho_n``), the certified closed loop slides toward ``xi_r``
  (``Xi`` decreases) or leaves the band: no rest point outside the ball, with the LAC off on
  ``Gamma_T``.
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

SCENARIO = "paper-fig7"
N_POINTS = 2000
N_RELEASES = 16
RELEASE_TIME = 4.0  # [s]: from rest the tangential acceleration toward xi_r is >= ~0.17 m/s^2
# ([11r]) or the drift is outward ([GT]); 4 s moves the arm by centimetres either way
SENSE_MIN = 0.1  # |Q_t . tau| below this: inside a cut's fade (the certifier's strip)
NOT_VACUOUS = 3.0  # the sampled minimum is within this factor of the rigorous bound
RTOL = 1e-6  # integration tolerance of the release runs (displacements ~1e-2 m)


@pytest.fixture(scope="module")
def setting():
    sc = load_scenario(SCENARIO)
    robot = load_robot(sc)
    cert = certify(sc, progress=False)  # cached across the certify validation modules
    certified = dc.replace(sc, steering=dc.replace(sc.steering, gains="certified"))
    ctrl = build_controller(certified, robot)
    o = sc.obstacles[0]
    box = Box(tuple(o.lower), tuple(o.upper), name=o.name)
    return certified, robot, cert, ctrl, box, ROUNDING * o.band


def _fx0(x, kp=0.5, M=1.0, theta_d=0.0, r_d=2.0):
    """MATH.md [5] at rest: the polar arm's Cartesian PD drift, rows of (k, 2)."""
    th, r = np.arctan2(x[:, 1], x[:, 0]), np.linalg.norm(x, axis=1)
    er = np.stack([np.cos(th), np.sin(th)], axis=1)
    et = np.stack([-np.sin(th), np.cos(th)], axis=1)
    return -kp / M * ((th - theta_d)[:, None] / r[:, None] * et + (r - r_d)[:, None] * er)


def test_blac_conditions_are_reported_and_pass(setting):
    _, _, cert, _, _, _ = setting
    by = {c.name.split()[0]: c for c in cert.conditions}
    for key in ("[12]", "[11]", "[12F]", "[11r]", "[GT]"):
        assert key in by and by[key].passed, (key, by.get(key))
    assert by["[GT]"].method == by["[12F]"].method == "interval branch-and-bound"
    assert by["[11r]"].method.startswith("sampled")
    assert cert.bounds["slab"]["gamma_t"].converged


def test_gamma_t_bound_holds_at_fresh_points_of_the_switch_off_region(setting):
    sc, _, cert, ctrl, box, rho = setting
    fld = ctrl.steering[0].field
    rng = np.random.default_rng(17)
    lo, hi = np.asarray(box.lower) - rho - fld.delta, np.asarray(box.upper) + rho + fld.delta
    x = rng.uniform(lo, hi, (40 * N_POINTS, 2))
    qn = box.signed_distance(x) - rho
    x = x[(qn >= 0) & (qn <= fld.delta)]
    smp = fld.sample(x)
    x = x[smp.chi_T > 0][:N_POINTS]
    assert len(x) == N_POINTS
    smp = fld.sample(x)
    e = box.normal(x)
    tau = np.stack([-e[:, 1], e[:, 0]], axis=1)
    f = _fx0(x)  # the polar point mass: Lambda^-1 = J D^-1 J^T = I / M, M = 1
    a2 = cert.gains["slab"]["alpha2"]
    w = smp.V2t * (1.0 - smp.chi_T)
    phi0 = np.sum(e * (f + a2 * w[:, None] * smp.Qt), axis=1)  # normal acc. at rest, no PPC
    f_n = np.maximum(-phi0, 0.0) / np.sum(e * smp.Qn, axis=1)  # the PPC force a rest needs
    acc_t = np.sum(tau * (f + f_n[:, None] * smp.Qn + a2 * w[:, None] * smp.Qt), axis=1)
    sense = np.sum(smp.Qt * tau, axis=1)
    toward = np.where(np.abs(sense) >= SENSE_MIN, np.sign(sense), 0.0) * acc_t
    nu = np.where(np.abs(sense) >= SENSE_MIN, np.maximum(phi0, toward), phi0)
    bound = cert.bounds["slab"]["gamma_t"].rigorous
    assert bound > 0
    assert np.min(nu) >= bound, (np.min(nu), bound, x[np.argmin(nu)])
    assert np.min(nu) <= NOT_VACUOUS * bound  # the bound is close to what the points show


def _chart_distance(fld, x):
    """``|xi - xi_r|`` along Gamma on the side of ``xi`` that avoids ``xi_n`` (the chart)."""
    crv = fld.curve
    P = crv.period
    s = crv.project(np.atleast_2d(x))[0]
    s_r = crv.project(np.asarray(fld.xi_r)[None])[0][0]
    s_n = crv.project(np.asarray(fld.xi_n)[None])[0][0]
    up = np.mod(s - s_r, P)  # going up from xi_r
    n_up = np.mod(s_n - s_r, P)
    return np.where(up < n_up, up, P - up)


def test_released_at_rest_the_arm_slides_toward_xi_r_or_leaves_the_band(setting):
    sc, robot, cert, ctrl, box, rho = setting
    fld = ctrl.steering[0].field
    crv = fld.curve
    P = crv.period
    width = fld.lac.width
    s_n = crv.project(np.asarray(fld.xi_n)[None])[0][0]
    s = (np.arange(N_RELEASES) + 0.5) * P / N_RELEASES
    s = s[np.abs(np.mod(s - s_n + 0.5 * P, P) - 0.5 * P) > 2 * width]  # off rho_n's fade
    base = dc.replace(sc, sim=dc.replace(sc.sim, duration=RELEASE_TIME, rtol=RTOL,
                                         atol=1e-2 * RTOL))
    outcome = []
    for si in s:
        x0 = crv.point(np.array([si]), np.array([0.5 * (fld.delta_d + fld.delta)]))[0]
        q0 = np.array([np.arctan2(x0[1], x0[0]), np.linalg.norm(x0)])
        case = dc.replace(base, start=tuple(q0), start_velocity=(0.0, 0.0))
        res = simulate(case, controller=ctrl, robot=robot, trajectory=True)
        assert not res.metrics.penetrated
        x1 = robot.fk(res.trajectory.q[-1])[:2]
        left = box.signed_distance(x1[None])[0] - rho >= fld.delta
        d0, d1 = _chart_distance(fld, x0)[0], _chart_distance(fld, x1)[0]
        outcome.append((si, d0, d1, bool(left)))
        assert left or d1 < d0, outcome[-1]
    assert len(outcome) >= N_RELEASES - 2
