"""Meaning of the BPPC gains for the ur5 joint-space ball, by simulation (MATH.md [8a], [8b]).

Entries into the inner band at the declared speed ``[certify] max_speed`` from 50 positions on
``Gamma_delta_d`` all round the 6-D ball and 50 directions (up to 75 deg off the inward normal;
the first at the band's worst point for ``-phi_n``, the light last wrist): with the gains of
[8a], [8b] the arm never reaches ``Gamma`` (clearance > 0). The gains are computed as the
certificate computes them, ``(1 + margin)`` times the bounds, but from the **best values found**
(sampling and IPOPT) of ``sup (-phi_n)`` and ``inf m`` instead of the rigorous bounds: those
are attained values, so these gains are at most the certified ones (by the certificate's gap):
a stricter test than the certified gains, and cheap (no branch-and-bound here).

With ``alpha1'`` cut far below its bound, released at rest on ``Gamma_delta_d`` where the PD
pulls straight into the ball, the PD creeps the arm in: the bound is not vacuous (entries at
speed with that cut bounce off the brake ``alpha1'' = C_qdot |v_n|`` instead). How far below:
the rest pull ``-phi_n(q, 0) / m`` peaks at ~1.1 over the band (sampled; 0.65-0.71 on the
``+q1`` side used here), while [8a] asks ~5e2 (the sup of ``-phi_n`` over the velocity ball,
~1e2 at the light last wrist, over the inf of ``m``, ~0.24): creep needs a cut below ~1.5e-3.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from vpf_sym.certify.conditions import build_conditions
from vpf_sym.certify.estimate import optimize_sup, sample_sup
from vpf_sym.control import build_controller
from vpf_sym.control.bands import band_params
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot
from vpf_sym.sim import simulate

N_ENTRIES = 50
# [s]: the brake stops an entry within ~0.1 s (k = C_qdot m_min ~ 7 1/s at worst; measured:
# every entry has turned back by 0.05 s), after which alpha1' (~5e2 vs a rest pull <~ 1 per unit
# inverse inertia) pushes the arm out of the inner band
ENTRY_DURATION = 0.3
CREEP_DURATION = 25.0  # [s]: with alpha1' ~ 0 the PD pull creeps in against the brake
CUTS = (1e-3, 0.0)  # alpha1' multipliers tried (the rest-pull ratio is ~2e-3 of the bound)
N_SAMPLES = 512  # Sobol points per root box for the best values found (then one IPOPT run)
MAX_BETA = np.radians(75.0)
SIM_RTOL, SIM_ATOL = 1e-6, 1e-8  # cheaper than the scenario's 1e-8/1e-10; clearances ~1e-2


@pytest.fixture(scope="module")
def setting():
    sc = load_scenario("ur5-ball")
    robot = load_robot(sc)
    o = sc.obstacles[0]
    v_bar = sc.certify.max_speed
    oc = build_conditions(sc, robot, o, v_bar)
    (cell,) = oc.cells
    lo, hi = cell.roots(oc.delta_d)
    phi, m_min = cell.neg_phi.velocity_sup, cell.m.negated()
    found = {}
    for name, f in (("s", phi), ("m", m_min)):
        best, k_best, pt = -np.inf, 0, None
        for k in range(lo.shape[0]):
            s = sample_sup(f.function, lo[k], hi[k], n=N_SAMPLES, seed=k)
            if s.value > best:
                best, k_best, pt = s.value, k, s.point
        o_ = optimize_sup(f.function, lo[k_best], hi[k_best], n_starts=1, starts=pt[None, :])
        found[name] = (max(best, o_.value), o_.point if o_.value > best else pt)
    s_best, m_best = found["s"][0], -found["m"][0]
    margin = sc.certify.margin
    gains = {"alpha1": (1 + margin) * s_best / m_best,
             "c_qdot": (1 + margin) * v_bar / (oc.delta_d * m_best),
             "alpha2": 0.0, "v_sat": 2.0 * v_bar}
    gains["d_c"] = gains["c_qdot"]
    worst_q = np.asarray(phi.state(found["s"][1])["q"])
    return sc, robot, o, gains, v_bar, worst_q, s_best / m_best


def _controller(sc, robot, gains):
    steer = dc.replace(sc.steering, mode="spf", gains=tuple(sorted(gains.items())))
    return build_controller(dc.replace(sc, steering=steer), robot)


def _entries(o, v_bar, rng, n, first=None):
    """Points of Gamma_delta_d (|q - c| = R + delta_d) and velocities of speed v_bar entering."""
    _, delta_d = band_params(o)
    c = np.asarray(o.center, float)
    u = rng.normal(size=(n, 6))
    if first is not None:
        u[0] = first - c
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    t = rng.normal(size=(n, 6))
    t -= np.sum(t * u, axis=1, keepdims=True) * u
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    beta = rng.uniform(0.0, MAX_BETA, (n, 1))
    return c + (o.radius + delta_d) * u, v_bar * (-np.cos(beta) * u + np.sin(beta) * t)


def _min_clearance(sc, robot, ctrl, q0s, v0s, duration):
    """Minimum clearance to Gamma and whether Gamma was crossed, per entry."""
    base = dc.replace(sc, sim=dc.replace(sc.sim, duration=duration, dt_output=0.01,
                                         rtol=SIM_RTOL, atol=SIM_ATOL, stop_on_penetration=True))
    clear, hit = [], []
    for q0, v0 in zip(q0s, v0s, strict=True):
        case = dc.replace(base, start=tuple(q0), start_velocity=tuple(v0))
        met = simulate(case, controller=ctrl, robot=robot, trajectory=False).metrics
        clear.append(met.min_clearance[0])
        hit.append(met.penetrated)  # the run stops where the clearance crosses 0
    return np.array(clear), np.array(hit)


@pytest.mark.slow
def test_bppc_gains_never_let_the_arm_reach_gamma(setting):
    sc, robot, o, gains, v_bar, worst_q, _ = setting
    q0, v0 = _entries(o, v_bar, np.random.default_rng(41), N_ENTRIES, first=worst_q)
    clear, hit = _min_clearance(sc, robot, _controller(sc, robot, gains), q0, v0,
                                ENTRY_DURATION)
    assert len(clear) == N_ENTRIES
    assert not np.any(hit) and np.all(clear > 0.0), f"min clearance {clear.min():.4g}"


@pytest.mark.slow
def test_alpha1_far_below_its_bound_lets_the_arm_creep_into_the_ball(setting):
    sc, robot, o, gains, v_bar, _, _ = setting
    # released at rest on Gamma_delta_d on the side the arm comes from (+q1: the PD pulls
    # straight through the ball towards q_d, along -e_n; the SPF stall point), where the rest
    # pull per unit inverse inertia is e_n^T D^-1 K_p (q - q_d) / m = kp_1 |q - q_d| ~ 0.65-0.71
    # (an entry at speed bounces off the brake alpha1'' = C_qdot |v_n| instead)
    c = np.asarray(o.center, float)
    _, delta_d = band_params(o)
    q0 = (c + (o.radius + delta_d) * np.eye(6)[0])[None, :]
    v0 = np.zeros_like(q0)
    crossed = {}
    for cut in CUTS:
        gains_cut = dict(gains, alpha1=cut * gains["alpha1"])
        _, hit = _min_clearance(sc, robot, _controller(sc, robot, gains_cut), q0, v0,
                                CREEP_DURATION)
        crossed[cut] = bool(hit[0])
    assert any(crossed.values()), f"no penetration with alpha1' cut to {CUTS}: {crossed}"
    print(f"alpha1' bound {gains['alpha1']:.4g}: Gamma crossed at multipliers "
          f"{[c for c, hit in crossed.items() if hit]}")
