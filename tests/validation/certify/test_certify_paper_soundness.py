"""Certificate of the paper's polar scenario: the rigorous bounds hold at fresh random states.

The states are drawn independently of the certifier's parametrisation (uniform points of the
inner band around the slab, uniform velocities in the declared ball) and the conditions are
evaluated with independent formulas: the Cartesian dynamics of the polar arm (MATH.md [5]),
``Lambda^-1 = I / M``, and the control layer's numeric signed distance, normal and Hessian of the
box (``vpf_sym.control.obstacles.Box``, Gamma = box inflated by rho).
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify import Certificate, certify
from vpf_sym.control.bands import ROUNDING
from vpf_sym.control.obstacles import Box
from vpf_sym.scenario import load_scenario

N_STATES = 10_000
# The symbolic (CasADi) model and the independent formulas differ by rounding only: ~1e-15
# relative per operation over ~100 operations.
MODEL_RTOL = 1e-9
SCENARIO = "paper-fig7"


@pytest.fixture(scope="module")
def cert() -> Certificate:
    return certify(SCENARIO, progress=False)


@pytest.fixture(scope="module")
def setup():
    sc = load_scenario(SCENARIO)
    o = sc.obstacles[0]
    box = Box(tuple(o.lower), tuple(o.upper), name=o.name)
    rho = ROUNDING * o.band
    return sc, box, rho


def _fx(q, v, kp=0.5, kd=5.0, M=1.0, theta_d=0.0, r_d=2.0):
    """MATH.md [5]: Cartesian drift of the polar arm under the PD, rows of (k, 2)."""
    th, r = q[:, 0], q[:, 1]
    er = np.stack([np.cos(th), np.sin(th)], axis=1)
    et = np.stack([-np.sin(th), np.cos(th)], axis=1)
    pos = (th - theta_d)[:, None] / r[:, None] * et + (r - r_d)[:, None] * er
    damp = (np.sum(et * v, axis=1) / r**2)[:, None] * et + np.sum(er * v, axis=1)[:, None] * er
    return -kp / M * pos - kd / M * damp


def _random_band_states(box, rho, delta_d, v_bar, rng, n):
    lo = np.asarray(box.lower) - rho - delta_d
    hi = np.asarray(box.upper) + rho + delta_d
    pts = []
    while sum(len(p) for p in pts) < n:
        x = rng.uniform(lo, hi, (4 * n, 2))
        qn = box.signed_distance(x) - rho
        pts.append(x[(qn >= 0) & (qn <= delta_d)])
    x = np.concatenate(pts)[:n]
    u = rng.normal(size=(n, 2))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = v_bar * np.sqrt(rng.uniform(0, 1, n))[:, None] * u  # uniform in the disc
    return x, v


def _neg_phi(box, x, v):
    q = np.stack([np.arctan2(x[:, 1], x[:, 0]), np.linalg.norm(x, axis=1)], axis=1)
    e = box.normal(x)
    H = box.hessian(x)
    return -(np.sum(e * _fx(q, v), axis=1) + np.einsum("ki,kij,kj->k", v, H, v))


def test_bounds_bracket_the_estimates(cert):
    for name, bounds in cert.bounds.items():
        for key, b in bounds.items():
            assert b.converged, (name, key)
            if b.sense == "max":
                assert b.rigorous >= b.optimized - 1e-12 and b.rigorous >= b.sampled, (name, key)
            else:
                assert b.rigorous <= b.optimized + 1e-12 and b.rigorous <= b.sampled, (name, key)
    phi = cert.bounds["slab"]["phi"]
    assert phi.gap <= 0.1  # the target gap between IPOPT/B&B best and the bound


def test_rigorous_sup_holds_at_10000_fresh_random_states(cert, setup):
    sc, box, rho = setup
    v_bar = cert.declared_speed["slab"]["v_bar"]
    x, v = _random_band_states(box, rho, 0.4 * sc.obstacles[0].band, v_bar,
                               np.random.default_rng(2026), N_STATES)
    vals = _neg_phi(box, x, v)
    assert np.max(vals) <= cert.bounds["slab"]["phi"].rigorous
    assert np.max(vals) >= 0.5 * cert.bounds["slab"]["phi"].optimized  # the states are not trivial
    # m = e_n^T Lambda^-1 e_n = 1/M everywhere for the point mass
    assert cert.bounds["slab"]["m"].rigorous <= 1.0 <= cert.bounds["slab"]["m"].optimized + 1e-12


def test_symbolic_conditions_match_independent_formulas(setup):
    """The CasADi condition functions equal MATH.md [5] + the numeric box geometry."""
    from vpf_sym.certify.certify import declared_speed
    from vpf_sym.certify.conditions import build_conditions
    from vpf_sym.scenario.check import load_robot

    sc, box, rho = setup
    robot = load_robot(sc)
    v_bar, _ = declared_speed(sc, robot)
    oc = build_conditions(sc, robot, sc.obstacles[0], v_bar)
    rng = np.random.default_rng(5)
    for cell in oc.cells:
        lo, hi = oc.z_roots(cell)
        k = rng.integers(0, lo.shape[0], 200)
        z = lo[k] + rng.random((200, lo.shape[1])) * (hi[k] - lo[k])
        ny = cell.y_lower.shape[1]
        x = np.asarray(cell.x(z[:, :ny].T)).T
        v = oc.ball.point(z[:, ny:])
        ours = np.asarray(cell.neg_phi(z.T)).ravel()
        np.testing.assert_allclose(ours, _neg_phi(box, x, v), rtol=MODEL_RTOL, atol=1e-12,
                                   err_msg=cell.name)
        qn = box.signed_distance(x) - rho
        assert np.all((qn >= -1e-12) & (qn <= oc.delta_d + 1e-12)), cell.name


def test_blac_sign_condition_at_random_points_of_gamma(cert, setup):
    """mu = alpha2 B - |f_t| >= its rigorous inf at 1000 random points of Gamma; B = 1/M and
    f_t = tau . f_x(q, 0) (tau = R90 e_n) from the independent formulas."""
    sc, box, rho = setup
    rng = np.random.default_rng(9)
    lo = np.asarray(box.lower) - 2 * rho
    hi = np.asarray(box.upper) + 2 * rho
    x = rng.uniform(lo, hi, (20000, 2))
    d = box.signed_distance(x)
    x = x[d > 0][:1000]
    e = box.normal(x)
    x = box.nearest(x) + rho * e  # project onto Gamma
    q = np.stack([np.arctan2(x[:, 1], x[:, 0]), np.linalg.norm(x, axis=1)], axis=1)
    tau = np.stack([-e[:, 1], e[:, 0]], axis=1)
    ft = np.sum(tau * _fx(q, np.zeros_like(x)), axis=1)
    mu = cert.gains["slab"]["alpha2"] * 1.0 - np.abs(ft)
    assert np.min(mu) >= cert.bounds["slab"]["mu"].rigorous > 0


def test_certificate_passes_round_trips_and_speed_check_holds(cert):
    assert cert.passed and not cert.void
    assert all(c.passed for c in cert.conditions)
    assert Certificate.from_json(cert.to_json()) == cert
    seen = cert.speed_check["max_speed_seen"]["slab"]
    assert 0 < seen <= cert.declared_speed["slab"]["v_bar"]
    g = cert.gains["slab"]
    assert set(g) == {"alpha1", "c_qdot", "alpha2", "v_sat", "d_c", "alpha1_eps"}
