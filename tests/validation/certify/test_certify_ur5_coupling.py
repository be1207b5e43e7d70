"""ur5 joint-space band (scenario ur5-ball): the LAC coupling bound is sound and tight.

``sup |P_n D^-1 e_n|`` over the inner band is bounded by branch-and-bound over the spread bound
``|P_u D^-1 u| <= (lambda_max - lambda_min)(D^-1) / 2`` (quadform.NormForm, ``tangent``;
_vertex.spread_up). Independent check: 10,000 fresh states drawn uniformly on the inner band
(a random direction and a radius in ``[R, R + delta_d]``, not the certifier's cube-face
parametrisation), with ``D`` from Pinocchio (``robot.D``), not from the CasADi twin.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify.bnb import maximize

N_STATES = 10_000
# Boxes, not seconds (deterministic on a loaded machine): 20,468 boxes (the last batch
# completes), ~15 s at load 4; the bound is then 33.0 against a sup of 29.40 (12 %).
COUPLING_BOXES = 16_000
MODEL_RTOL = 1e-9  # CasADi twin vs Pinocchio: rounding only (~1e-15 over ~1e3 operations)
# The half spread of D^-1 is above the coupling everywhere, and on the ur5 band its sup is
# within 1 % of the coupling's (sampled 29.68 against 29.40): pick_mode's 5 % is met.
SPREAD_RATIO = 1.05


@pytest.fixture(scope="module")
def ur5(ur5_conditions, inner_band_states):
    sc, robot, o, oc, cell = ur5_conditions
    q, u = inner_band_states(o, np.random.default_rng(11), N_STATES)
    Minv = np.linalg.inv(np.array([robot.D(qq) for qq in q]))
    w = np.einsum("bij,bj->bi", Minv, u)
    coupling = np.linalg.norm(w - np.sum(u * w, axis=1, keepdims=True) * u, axis=1)
    ev = np.linalg.eigvalsh(0.5 * (Minv + np.swapaxes(Minv, 1, 2)))
    return oc, cell, q, coupling, 0.5 * (ev[:, -1] - ev[:, 0])


def test_ur5_coupling_below_half_spread_at_every_state(ur5):
    """The lemma behind the bound, with Pinocchio's D at the fresh states."""
    _, _, _, coupling, half = ur5
    assert np.all(coupling <= half * (1 + MODEL_RTOL))
    assert half.max() <= SPREAD_RATIO * coupling.max()


def test_ur5_coupling_bound_is_sound(ur5):
    oc, cell, q, coupling, _ = ur5
    f = cell.coupling
    lo, hi = cell.roots(oc.delta_d)
    assert f.pick_mode(lo, hi), "the spread bound alone is as tight on the ur5 band"
    r = maximize(f, lo, hi, rel_gap=0.0, max_boxes=COUPLING_BOXES, max_time=np.inf,
                 progress=False)
    bound = np.sqrt(r.bound)
    assert np.isfinite(bound)
    assert bound >= np.sqrt(max(r.best_value, 0.0))
    assert bound >= coupling.max() * (1 - MODEL_RTOL), (bound, coupling.max())
