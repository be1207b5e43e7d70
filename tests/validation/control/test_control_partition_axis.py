"""VPF from a start on a 3-D box's symmetry axis (MATH.md §5-§7, the case SPF cannot do).

The point mass on three prismatic joints of ``test_control_spatial_loop`` (joint space =
Cartesian space, ``D = I``) starts exactly on the axis of a box (the line through its centre to
the target). The PD-only motion meets the near face at its centre and the SPF rests there. The
partition must see the near face as Gamma_0 (released at rest on it, the PPC motion slides to
the centre and rests) and switch the LAC on over it; then the VPF slides round the box.

Failures this guards against (all seen before the fix): the N-D samples of Gamma were far points
projected onto the box, i.e. corners and edges only, so the only face samples were the key points
and the LAC gain sized on them was 0; ``xi_r`` at the back-face centre gives ``g = e_n(xi_r)``
antiparallel to the near face's normal, so the projected goal direction ``P_n g`` vanishes over
the whole near face; and a LAC faded out on the Gamma_0 side of the border leaves an
equilibrium on the face (the motion rested at ``chi_T ~ 0.85``).
"""

import dataclasses

import numpy as np
import pytest

from vpf_sym.control import build_controller, partition
from vpf_sym.sim import simulate

REACH_TOL = 0.05  # [m] the scenario's target tolerance (the PD converges exponentially)
STALL_ERROR = 0.5  # [m] the SPF rests on the near face, ~1.15 m from the target
FACE_X = 0.6  # [m] the near face of the box (Gamma lies rho in front of it)
LAC_ON = 0.5  # |Q_t| (1 - chi_T) at the stall point: at least half strength (MIN_SINE = 0.5)
CHI_OFF = 1e-6  # chi_T at xi_r: 1 up to the Gaussian tails of the kernel (MATH.md §6: LAC off)
FACE_SHARE = 0.5  # area-uniform samples: the faces' interiors are ~70 % of this Gamma's area


@pytest.fixture(scope="module")
def scene(point_mass_box_scene):
    yield from point_mass_box_scene([0.0, 0.0, 0.0], [1.6, 0.0, 0.0], [FACE_X, -0.3, -0.3],
                                    [0.9, 0.3, 0.3])


def test_vpf_gets_round_the_box_from_the_axis_and_spf_stalls(scene):
    sc, robot, ctrl = scene
    res = simulate(sc, robot=robot, controller=ctrl).metrics
    assert res.reached and not res.penetrated and res.min_clearance[0] > 0
    assert res.final_error < REACH_TOL
    spf = dataclasses.replace(sc, steering=dataclasses.replace(sc.steering, mode="spf"))
    m = simulate(spf, robot=robot, controller=build_controller(spf, robot)).metrics
    assert not m.penetrated and m.stalled and m.final_error > STALL_ERROR


def test_lac_is_on_where_the_spf_rests(scene):
    sc, robot, ctrl = scene
    st = ctrl.steering[0]
    lac = st.field.lac
    assert st.gains["alpha2"] > 0
    stall = lac.samples[0]  # the foot of the start (key point): the near face's centre
    np.testing.assert_allclose(stall[1:], 0.0, atol=1e-12)
    assert lac.labels[0] == 0.0
    # the near face (interior) is Gamma_0: released on it, the PPC motion rests at its centre
    face = (lac.samples[:, 0] < FACE_X) & (np.abs(lac.samples[:, 1:]) < 0.3).all(axis=1)
    assert face.sum() >= 3 and np.all(lac.labels[face] == 0.0)
    smp = st.field.sample(stall[None] - [[0.5 * st.field.delta, 0, 0]])
    assert float(np.linalg.norm(smp.Qt[0]) * (1.0 - smp.chi_T[0])) >= LAC_ON
    assert smp.chi_T[0] == 0.0
    # xi_r in Gamma_T, the LAC off there
    assert float(st.field.sample(lac.xi_r[None]).chi_T[0]) > 1.0 - CHI_OFF


def test_nd_samples_cover_the_faces(scene):
    _, _, ctrl = scene
    fld = ctrl.steering[0].field
    p, n, s = partition.area_samples(fld, 400, np.random.default_rng(1))
    assert s is None and p.shape == (400, 3)
    np.testing.assert_allclose(fld.signed_distance(p), 0.0, atol=1e-9)
    lo, hi = np.asarray(fld.region.lower), np.asarray(fld.region.upper)
    on_face = np.sum((p >= lo) & (p <= hi), axis=1) == 2  # inside the box in two coordinates
    assert on_face.mean() > FACE_SHARE
