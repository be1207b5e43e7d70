"""ur5-ball (6-D joint space) with ``gains = "default"``: the sampled gains are usable (the VPF
reaches without penetrating), the declared speed bound of MATH.md [8a] holds along the
simulated motion, and the N-D partition always samples the foot of the PD path's band entry,
which is where the SPF stalls (MATH.md §5)."""

import numpy as np
import pytest

from vpf_sym.control import build_controller, partition
from vpf_sym.control.gains import key_points
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import check_scenario
from vpf_sym.sim import simulate


@pytest.fixture(scope="module")
def scene():
    sc = load_scenario("ur5-ball")
    assert sc.steering.gains == "default"
    robot = check_scenario(sc)
    ctrl = build_controller(sc, robot)
    return sc, robot, ctrl


def test_default_gains_reach_and_respect_the_declared_speed(scene):
    sc, robot, ctrl = scene
    g = ctrl.gains["ball"]
    res = simulate(sc, robot=robot, controller=ctrl)
    m = res.metrics
    assert m.reached and not m.penetrated and m.min_clearance[0] > 0
    tr = res.trajectory
    fld = ctrl.steering[0].field
    q_n = tr.clearance[:, 0]  # Gamma = the ball's surface: clearance = band coordinate
    assert (q_n < fld.delta).any()
    # [8a]/[8b] are evaluated on A_delta_d x {|dq| <= v_bar}, entry speed <= v_bar_n: the
    # certificate is void unless the motion obeys them where it is inside A_delta_d
    inner = q_n < fld.delta_d
    if inner.any():
        assert np.linalg.norm(tr.dq[inner], axis=1).max() <= g["v_bar"]
        e_n = fld.Qn(tr.q[inner])
        assert (-np.sum(e_n * tr.dq[inner], axis=1)).max() <= g["v_bar_n"]
    assert g["alpha1"] >= g["alpha1_ppc"] > 0  # the LAC coupling only adds to the PPC's


def test_partition_includes_the_band_entry_of_the_pd_path(scene):
    sc, robot, ctrl = scene
    fld = ctrl.steering[0].field
    pd = ctrl.pd
    keys = key_points(fld, sc, robot, pd, "joint", 6, None)
    assert len(keys) == 2  # the start and the band entry of the PD-only path
    np.testing.assert_array_equal(keys[0], sc.start)
    assert fld.signed_distance(keys[1:])[0] < fld.delta
    c, R = np.asarray(fld.region.center), fld.region.radius
    pts, labels, _ = partition.classify(fld, dict(ctrl.gains["ball"]), sc, robot, pd, "joint",
                                        6, None)
    foot = c + R * (keys[1] - c) / np.linalg.norm(keys[1] - c)
    np.testing.assert_allclose(pts[1], foot, atol=1e-12)
    assert labels[1] == 0.0  # released there at rest, the SPF stalls: Gamma_0
