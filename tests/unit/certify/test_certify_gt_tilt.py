"""The [GT] condition with the tilted ``Q_n`` (``vpf_sym.certify._gt_pull``, issue #5).

- Per piece of the switch-off region, the angle and sense bounds of ``Q_n`` (from the Bernstein
  enclosure restricted to the piece's ``(s, q)`` range) hold at 10,000 fresh points of that
  range, evaluated with the controller's own ``field.Qn`` against the ``Box`` normal, and so
  does the bound of ``V2t``; the bound of the tilted piece is not vacuous.
- The parameter-box-to-``(s, q)`` map encloses the curve coordinates of random points of
  random boxes of every cell, and is not wider than their spread plus the pads.
- The [GT] function: with no tilt, ``W = 1`` and a constant ``k`` it is the pre-tilt
  ``phi0 - alpha2 k`` (and with ``k = 0`` the whole pre-tilt ``max(phi0, sigma f_t)``); any
  tilt only lowers it, pointwise and in branch-and-bound.
- The derivation's three inequalities (the LAC's normal pull, the PPC's and the LAC's
  tangential parts) hold at random points of every piece of a synthetic switch-off region,
  with the field's own ``Q_n``, ``Q_t``, ``V2t``, ``chi_T`` and the robot's ``Lambda^-1``.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify import _gt_pull as gp
from vpf_sym.certify import _planar_enclosure as pe
from vpf_sym.certify.blac import gamma_t_regions
from vpf_sym.certify.bnb import minimize
from vpf_sym.certify.conditions import build_conditions
from vpf_sym.control.bands import band_field
from vpf_sym.control.obstacles import Box
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot

N_POINTS = 10_000  # fresh points per piece of the angle test
N_MAP = 1000  # random parameter points per box of the map test
N_PULL = 150  # random points per piece of the inequality test
N_ANGLE_PIECES = 8  # pieces of the angle test: the most tilted half, and others at random
# The enclosures hold for the exact interpolant; the controller evaluates it in floats
# (~20 operations on values <= 30): 1e-12 absolute covers that rounding.
FLOAT_SLACK = 1e-12
# Bernstein boxes of a third of a grid cell over-state the angle by O((h/3)^2) of the second
# derivative (22.3 deg against 21.1 deg at 2e5 points over the band): the tilted piece's bound
# must be within this factor of the largest angle seen.
VACUITY_FACTOR = 1.35
# Float noise of products of O(1) terms (Lambda^-1 = J D^-1 J^T from the robot, unit vectors).
INEQ_SLACK = 1e-9
ALPHA2 = 0.75  # [field force units]: the paper certificate's alpha2 (0.763), rounded


@pytest.fixture(scope="module")
def slab():
    """``(scenario, robot, conditions, field with a synthetic LAC, box, regions)``.

    The LAC: ``xi_r`` under the slab, ``xi_n`` above it, ``chi_T = 1`` over the middle of the
    lower face, fading linearly to 0 across both lower corners (so the fade meets the tilt)."""
    sc = load_scenario("paper-fig7")
    robot = load_robot(sc)
    o = sc.obstacles[0]
    oc = build_conditions(sc, robot, o, 1.0)
    fld = band_field(o, 2)
    crv = fld.curve
    P = float(crv.period)
    s_r = float(crv.project(np.array([[1.8, 0.7]]))[0][0])
    s_c = crv.project(np.array([[0.55, 0.75], [3.05, 0.75]]))[0]  # the lower corners
    grid = np.arange(1024) * P / 1024
    ramp = 0.25  # [parameter units] of the fade on each side of each corner
    d_in = np.minimum(np.mod(grid - s_c[0], P), np.mod(s_c[1] - grid, P))  # inside [c0, c1]
    inside = np.mod(grid - s_c[0], P) <= np.mod(s_c[1] - s_c[0], P)
    chi = np.where(inside, np.clip(0.5 + d_in / (2 * ramp), 0, 1),
                   np.clip(0.5 - np.minimum(np.mod(s_c[0] - grid, P),
                                            np.mod(grid - s_c[1], P)) / (2 * ramp), 0, 1))
    lac_fld = fld.with_lac(crv.point([s_r], [0.0])[0], np.array([1.8, 1.25]), grid, chi)
    regions = gamma_t_regions(oc, lac_fld)
    box = Box(tuple(o.lower), tuple(o.upper), name=o.name)
    return sc, robot, oc, lac_fld, box, regions


def _pieces(regions):
    """Every region quartered (halves along Gamma and in q_n), as (cell, lo, hi, sigma)."""
    return [(c, lo, hi, sg) for c, l0, h0, sg in regions
            for half in gp.split_region(l0, h0, 2) for lo, hi in gp.split_region(*half, 2, axis=0)]


def _constants(fld, pieces):
    P = float(fld.curve.period)
    rngs = [gp.piece_range(c, lo, hi, fld.curve) for c, lo, hi, _ in pieces]
    enc = pe.planar_tan_enclosure(fld, fld.delta, s_ranges=[r[:2] for r in rngs])
    return rngs, [gp.piece_constants(enc, fld.lac, P, r) for r in rngs]


def _lam_inv(robot, x):
    """``Lambda^-1 = J D^-1 J^T`` (m, 2, 2) of the polar arm at field points ``x`` (m, 2)."""
    out = np.empty((len(x), 2, 2))
    for i, xi in enumerate(x):
        q = np.array([np.arctan2(xi[1], xi[0]), np.hypot(*xi)])
        J = np.asarray(robot.jacobian(q))[:2]
        out[i] = J @ np.linalg.solve(robot.D(q), J.T)
    return out


def test_piece_angle_bounds_hold_at_fresh_points(slab):
    _, _, _, fld, box, regions = slab
    pieces = _pieces(regions)
    rngs, consts = _constants(fld, pieces)
    rng = np.random.default_rng(3)
    order = np.argsort([-pc["sin"] for pc in consts])
    half = N_ANGLE_PIECES // 2
    pick = np.concatenate([order[:half], rng.choice(order[half:], half, replace=False)])
    rngs, consts = [rngs[i] for i in pick], [consts[i] for i in pick]
    P = float(fld.curve.period)
    worst = (0.0, None)
    for (s_lo, s_hi, q_lo, q_hi), pc in zip(rngs, consts, strict=True):
        s = rng.uniform(s_lo, s_hi, N_POINTS)
        q = rng.uniform(max(q_lo, 0.0), min(q_hi, fld.delta), N_POINTS)
        x = fld.curve.point(np.mod(s, P), q)
        e = box.normal(x)
        sin = np.sum(fld.Qn(x) * np.stack([-e[:, 1], e[:, 0]], axis=1), axis=1)
        assert np.all(np.abs(sin) <= pc["sin"] + FLOAT_SLACK), (np.max(np.abs(sin)), pc)
        assert np.all(sin >= pc["sin_lo"] - FLOAT_SLACK), (np.min(sin), pc)
        assert np.all(sin <= pc["sin_hi"] + FLOAT_SLACK), (np.max(sin), pc)
        assert np.all(fld.sample(x).V2t <= pc["v2t"]), pc
        assert np.isfinite(pc["tan"])  # sup V_q < 0 on every box up to q = delta
        if pc["sin"] > worst[0]:
            worst = (pc["sin"], float(np.max(np.abs(sin))))
    assert worst[0] > 0.2  # the synthetic region reaches the corners' tilt (~22 deg)
    assert worst[0] <= VACUITY_FACTOR * worst[1], worst


def test_range_map_encloses_random_points_of_random_boxes(slab):
    _, _, oc, fld, _, _ = slab
    rng = np.random.default_rng(4)
    P = float(fld.curve.period)
    for cell in oc.cells:
        for lo0, hi0 in zip(*cell.roots(oc.delta), strict=True):
            for _ in range(3):  # random sub-boxes of the root box (t and the free parameter)
                a, b = np.sort(rng.uniform(lo0, hi0, (2, lo0.size)), axis=0)
                lo, hi = np.where(hi0 > lo0, a, lo0), np.where(hi0 > lo0, b, hi0)
                s_lo, s_hi, q_lo, q_hi = gp.piece_range(cell, lo, hi, fld.curve)
                y = lo + rng.random((N_MAP, lo.size)) * (hi - lo)
                s, q = fld.curve.project(np.asarray(cell.x(y.T)).T)
                su = s_lo + np.mod(s - s_lo, P)  # into [s_lo, s_lo + P)
                assert np.all((su <= s_hi) & (q >= q_lo) & (q <= q_hi)), (cell.name, lo, hi)
                # and not wider than the points' spread (1000 points miss ~1e-3 of it per end)
                assert s_hi - s_lo <= 1.01 * np.ptp(su) + 2 * gp.PAD + 1e-6 * P


def test_gt_function_reduces_to_the_pre_tilt_form_and_tilt_lowers_it(slab):
    _, _, oc, _, _, regions = slab
    rng = np.random.default_rng(5)
    cell, lo, hi, sigma = next(r for r in regions if r[3] != 0.0)
    y = lo + rng.random((200, lo.size)) * (hi - lo)
    phi0 = np.asarray(cell.rest_phi(y.T)).ravel()
    ft = np.asarray(cell.blac_ft(y.T)).ravel()
    k = 0.02  # the paper's rigorous k over A_delta_d (0.0199)
    old = gp.gt_function(cell, 0.0, ALPHA2, 1.0, 0.0, 0.0, 0.0, 1.0, k_const=k)
    assert np.allclose(np.asarray(old(y.T)).ravel(), phi0 - ALPHA2 * k, rtol=0, atol=1e-15)
    old0 = gp.gt_function(cell, sigma, ALPHA2, 1.0, 0.0, 0.0, 0.0, 1.0, k_const=0.0)
    assert np.array_equal(np.asarray(old0(y.T)).ravel(), np.maximum(phi0, sigma * ft))
    flat = gp.gt_function(cell, sigma, ALPHA2, 1.0, 0.0, 0.0, 0.0, 1.0)
    tilted = gp.gt_function(cell, sigma, ALPHA2, 1.0, 0.3, 0.2, 0.35, 0.93)
    v0, v1 = np.asarray(flat(y.T)).ravel(), np.asarray(tilted(y.T)).ravel()
    assert np.all(v1 <= v0) and np.any(v1 < v0 - 1e-3)
    r0 = minimize(flat, lo, hi, rel_gap=0.05, progress=False)
    r1 = minimize(tilted, lo, hi, rel_gap=0.05, progress=False)
    assert r1.bound <= r0.bound and r1.bound <= np.min(v1) and r0.bound <= np.min(v0)


def test_derivation_inequalities_hold_with_the_controllers_fields(slab):
    _, robot, _, fld, box, regions = slab
    pieces = _pieces(regions)
    rngs, consts = _constants(fld, pieces)
    rng = np.random.default_rng(6)
    seen_in = seen_out = 0.0
    for (cell, lo, hi, sigma), pc in zip(pieces, consts, strict=True):
        y = lo + rng.random((N_PULL, lo.size)) * (hi - lo)
        x = np.asarray(cell.x(y.T)).T
        smp = fld.sample(x)
        e = box.normal(x)
        tau = np.stack([-e[:, 1], e[:, 0]], axis=1)
        li = _lam_inv(robot, x)
        le, lt = np.einsum("kij,kj->ki", li, e), np.einsum("kij,kj->ki", li, tau)
        m, c, B = np.sum(e * le, axis=1), np.sum(tau * le, axis=1), np.sum(tau * lt, axis=1)
        k = np.abs(c)
        w = smp.V2t * (1.0 - smp.chi_T)
        assert np.all(w <= pc["weight"])
        u_in, u_out = gp.tilt_factors(sigma, pc)
        a_l = w * np.sum(le * smp.Qt, axis=1)  # e_n^T Lambda^-1 (w Q_t), Lambda^-1 symmetric
        # 1. the LAC's normal acceleration per unit alpha2 is >= -W (k + m u_in)
        assert np.all(a_l >= -pc["weight"] * (k + m * u_in) - INEQ_SLACK), (cell.name, pc)
        if sigma == 0.0:
            continue
        # 2. the PPC's tangential part per unit force, toward xi_r, is >= -(k + B u_out)
        ppc_t = sigma * np.sum(lt * smp.Qn, axis=1)
        assert np.all(ppc_t >= -(k + B * u_out) - INEQ_SLACK), (cell.name, pc)
        # 3. the LAC's tangential part toward xi_r is >= -W k sin(Theta)
        lac_t = sigma * w * np.sum(lt * smp.Qt, axis=1)
        assert np.all(lac_t >= -pc["weight"] * k * pc["sin"] - INEQ_SLACK), (cell.name, pc)
        # and m_Q >= m cos(Theta) - k sin(Theta) (the divisor of F_n)
        assert np.all(np.sum(le * smp.Qn, axis=1) >= pc["cos"] * m - pc["sin"] * k - INEQ_SLACK)
        seen_in = max(seen_in, u_in)
        seen_out = max(seen_out, u_out)
    assert max(seen_in, seen_out) > 0.2  # pieces with a corner's tilt were checked
