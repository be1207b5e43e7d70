"""Closed loop in a 3-D field space with the default (harmonic BEM) box fields.

A point mass on three prismatic joints (joint space = Cartesian space, ``D = I``, gravity
compensated) starts in front of a box that sits on the straight PD path to the target, a little
off the box's axis. With the harmonic fields the SPF (PPC only) comes to rest on the box's
near face (the PD pull balances the PPC there), and the VPF's N-D LAC slides it round the box
to the target, never entering the box (the paper's claim, MATH.md §6-§7, in 3-D).
"""

import dataclasses

import numpy as np
import pytest

from vpf_sym.control import _spatial, build_controller
from vpf_sym.sim import simulate

REACH_TOL = 0.05  # [m] the scenario's target tolerance (the PD converges exponentially)
STALL_ERROR = 0.5  # [m] the SPF rests on the near face, ~1.1 m from the target


@pytest.fixture(scope="module")
def scene(point_mass_box_scene):
    yield from point_mass_box_scene([0.0, 0.1, 0.08], [1.6, 0.0, 0.05], [0.6, -0.3, -0.25],
                                    [0.9, 0.25, 0.3])


def test_vpf_reaches_round_the_box_and_spf_stalls(scene):
    sc, robot, ctrl = scene
    assert sc.steering.fields == "harmonic"  # the default
    assert isinstance(ctrl.steering[0].field, _spatial.SpatialBandField)
    res = simulate(sc, robot=robot, controller=ctrl).metrics
    assert res.reached and not res.penetrated and res.min_clearance[0] > 0
    assert res.final_error < REACH_TOL
    spf = dataclasses.replace(sc, steering=dataclasses.replace(sc.steering, mode="spf"))
    m = simulate(spf, robot=robot, controller=build_controller(spf, robot)).metrics
    assert not m.penetrated and m.stalled and m.final_error > STALL_ERROR
    assert np.isfinite(m.peak_effort)
