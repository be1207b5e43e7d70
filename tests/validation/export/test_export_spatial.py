"""``vpf export`` of a 3-D box and a 3-D ellipsoid with the default harmonic (tabulated BEM)
field: the SX twin (``_sx_spatial.spatial_sample``) and the gcc-compiled C of ``u(q, dq)``
reproduce the Python controller (``SpatialBandField._sample1``) on states in and near the band,
including inside the obstacle, on the box's rounded edges and corners and outside the band.
Each case also checks that the states exercise the tabulated field: the distance-field
controller differs from it there, so a twin that fell back to the distance field fails.

The robot is a point mass on three prismatic joints (joint space = Cartesian space), the cheap
3-D setup of ``tests/validation/control/test_control_spatial_loop.py``.
"""

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from vpf_sym.control import _spatial, build_controller
from vpf_sym.control._band_chart import BoxChart, RayChart
from vpf_sym.control._sx_spatial import spatial_sample
from vpf_sym.control.symbolic import SymbolicUnsupportedError, build_symbolic_controller
from vpf_sym.scenario.check import check_scenario
from vpf_sym.scenario.load import scenario_from_dict

# Same formulas in the same order with the same table entries (exact lookups): the gap is the
# rounding of BLAS-ordered 4-term dot products in the numeric _interp1 (~1e-15 measured);
# 1e-12 is the bound.
REL_TOL = 1e-12
# A harmonic-vs-distance-field gap this large is far above rounding: the state exercises the
# tabulated field (a twin that used the distance field's Q_n, V2n fails the comparison).
EXERCISED = 1e-6
N_STATES = 300
BOX = {"shape": "box", "lower": [0.6, -0.3, -0.25], "upper": [0.9, 0.25, 0.3], "band": 0.2,
       "name": "box"}


def _scene(urdf, obstacle, fields="harmonic"):
    sc = scenario_from_dict({
        "robot": urdf, "space": "joint", "start": [0.0, 0.1, 0.08],
        "target": [1.6, 0.0, 0.05], "pd": {"kp": 1.0, "kd": 2.0, "gravity_compensation": True},
        "steering": {"mode": "vpf", "fields": fields}, "obstacles": [obstacle],
    })
    robot = check_scenario(sc)
    return build_controller(sc, robot)


ELLIPSOID = {"shape": "ellipsoid", "center": [0.75, 0.0, 0.0], "semi_axes": [0.2, 0.3, 0.25],
             "band": 0.2, "name": "egg"}
N_INSIDE = 15  # states with the field point inside the obstacle (the region's q_n, e_n)


@pytest.fixture(scope="module", params=["box", "ellipsoid"])
def ctrls(request, point_mass_urdf):
    """Harmonic-field and distance-field controllers of one obstacle."""
    mp = pytest.MonkeyPatch()  # a coarser BEM mesh than shipped (boxes): the twin is the point
    mp.setattr(_spatial, "MESH_H", 1.0)
    obstacle = BOX if request.param == "box" else ELLIPSOID
    yield _scene(point_mass_urdf, obstacle), _scene(point_mass_urdf, obstacle, fields="distance")
    mp.undo()


def test_export_matches_python(tmp_path, compiled, ctrls, band_states):
    ctrl, dist = ctrls
    steer = ctrl.steering[0]
    fld = steer.field
    assert isinstance(fld, _spatial.SpatialBandField)
    assert isinstance(fld.chart, BoxChart if fld.region.name == "box" else RayChart)
    assert fld.lac is not None  # vpf: the N-D LAC terms (Q_t, chi_T) are twinned too
    sx = build_symbolic_controller(ctrl)
    cfun = compiled(ctrl, tmp_path)
    qs, dqs = band_states(steer, np.random.default_rng(41), N_STATES, N_INSIDE)
    worst_sx = worst_c = 0.0
    exercised = inside = 0
    for q, dq in zip(qs, dqs, strict=True):
        u, ug, ul = ctrl(q, dq), ctrl.pd(q, dq), ctrl.local(q, dq)
        scale = np.max(np.abs(ug)) + np.max(np.abs(ul))
        worst_sx = max(worst_sx, np.max(np.abs(np.array(sx(q, dq)).ravel() - u)) / scale)
        worst_c = max(worst_c, np.max(np.abs(cfun(q, dq) - u)) / scale)
        exercised += np.max(np.abs(dist(q, dq) - u)) / scale > EXERCISED
        inside += bool(fld.region.contains(q[None])[0])
    name = fld.region.name
    print(f"3-D {name} harmonic: {len(qs)} states ({inside} inside), {exercised} differ from "
          f"the distance field; SX vs Python {worst_sx:.1e}, C vs Python {worst_c:.1e}")
    assert worst_sx <= REL_TOL, f"{name}: SX vs Python relative error {worst_sx:.2e}"
    assert worst_c <= REL_TOL, f"{name}: C vs Python relative error {worst_c:.2e}"
    assert exercised >= 0.5 * len(qs), f"{name}: only {exercised} states exercise the field"
    assert inside == N_INSIDE


def test_sample_matches_field(ctrls, band_states, assert_sample_matches):
    """Every sampled quantity (q, Q_n, V2n, V2t, Q_t, chi_T) of the SX twin against
    ``SpatialBandField.sample`` at points in and near the band."""
    steer = ctrls[0].steering[0]
    fld = steer.field
    x = ca.SX.sym("x", 3)
    smp = spatial_sample(fld, x, "t")
    f = ca.Function("smp", [x], [smp.q, smp.Qn, smp.V2n, smp.V2t, smp.Qt, smp.chi_T])
    xs, _ = band_states(steer, np.random.default_rng(43), N_STATES, N_INSIDE)
    assert_sample_matches(f, fld, xs, REL_TOL)


def test_unknown_chart_raises_with_hint(ctrls):
    fld = replace(ctrls[0].steering[0].field, chart=None)
    with pytest.raises(SymbolicUnsupportedError, match=r'(box|egg).*fields = "distance"'):
        spatial_sample(fld, ca.SX.sym("x", 3), "t")
