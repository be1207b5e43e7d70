"""N-D choice of ``xi_r`` (``partition.choose_cuts``): the LAC is off there (MATH.md §6).

Samples of an inflated 3-D box labelled Gamma_T on its far half (``x > 0.5``), a target above
the top face right over the border: the candidate nearest the target sits on the border, where
the ``chi_T`` kernel of the controller (``fields._kernel_chi``) is ~1/2. The chosen ``xi_r`` must
have ``chi_T >= 1 - CHI_OFF`` and be the candidate nearest the target among those; when no
candidate is that deep (labels in a checkerboard), the largest ``chi_T`` is taken.
"""

import numpy as np

from vpf_sym.control import partition
from vpf_sym.control.fields import NdLac, OffsetBandField, _kernel_chi
from vpf_sym.control.obstacles import Box

FLD = OffsetBandField(Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), 0.2, 0.08, rho=0.02)
X_START = np.array([-1.0, 0.5, 0.5])  # stall on the x = 0 face (normal -x)
X_TARGET = np.array([0.52, 0.5, 2.0])


def _chi(points, labels, x):
    lac = NdLac(x, None, "projected", points, labels, partition.lac_width(FLD), 0.05)
    return _kernel_chi(lac, np.atleast_2d(x))


def test_xi_r_is_where_the_lac_is_off_and_nearest_the_target_there():
    p, _, _ = partition.area_samples(FLD, 400, np.random.default_rng(0))
    labels = (p[:, 0] > 0.5).astype(float)
    xi_r, _ = partition.choose_cuts(FLD, p, labels, None, X_START, X_TARGET)
    chi_all = _chi(p, labels, p)
    assert _chi(p, labels, xi_r)[0] >= 1.0 - partition.CHI_OFF
    # nearest the target among the transverse Gamma_T samples with the LAC off
    T = labels > 0.5
    cand = partition._transverse(FLD, p, T, np.flatnonzero(T), X_START)
    naive = cand[np.argmin(np.linalg.norm(p[cand] - X_TARGET, axis=1))]
    assert chi_all[naive] < 0.9  # the former choice: on the border, LAC half on
    deep = cand[chi_all[cand] >= 1.0 - partition.CHI_OFF]
    best = deep[np.argmin(np.linalg.norm(p[deep] - X_TARGET, axis=1))]
    np.testing.assert_array_equal(xi_r, p[best])


def test_xi_r_falls_back_to_the_largest_chi():
    p, _, _ = partition.area_samples(FLD, 200, np.random.default_rng(1))
    labels = ((np.floor(p[:, 0] * 8) + np.floor(p[:, 1] * 8)) % 2).astype(float)
    T = labels > 0.5
    cand = partition._transverse(FLD, p, T, np.flatnonzero(T), X_START)
    chi = _chi(p, labels, p[cand])
    assert np.max(chi) < 1.0 - partition.CHI_OFF  # nobody is deep inside Gamma_T
    xi_r, _ = partition.choose_cuts(FLD, p, labels, None, X_START, X_TARGET)
    np.testing.assert_array_equal(xi_r, p[cand[np.argmax(chi)]])
