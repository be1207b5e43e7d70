"""``vpf export`` of a 4-D joint-space box and ellipsoid with the default harmonic field (the
tabulated orthant field of ``_spatial_nd``): the SX twin (``_sx_spatial_nd``) and the
gcc-compiled C of ``u(q, dq)`` reproduce the Python controller (``NdSpatialBandField._sample1``)
on states in and near the band, including inside the obstacle, on the box's rounded edges and
corners and outside the band. Each case also checks that the states exercise the tabulated
field: the distance-field controller differs from it there, so a twin that fell back to the
distance field fails.

The robot is a unit point mass on x, y, z prismatic joints plus a revolute joint about z
with unit inertia on it (joint space = R^4, ``D = I``). The table is filled from a smooth even
stand-in for the BEM solution (``C`` on Gamma, 0 on Gamma_delta, not constant along chart
lines, so every term of ``grad V1n`` and every table entry of the stencil matters): the twin
does not depend on where the table data come from, and a 4-D BEM build costs ~1.5 min here.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.cli import main
from vpf_sym.control import _spatial_nd, bands, build_controller
from vpf_sym.control._lean_export import DATA_FILE
from vpf_sym.control._sx_spatial_nd import nd_spatial_sample
from vpf_sym.control.symbolic import SymbolicUnsupportedError, build_symbolic_controller
from vpf_sym.scenario.check import check_scenario
from vpf_sym.scenario.load import scenario_from_dict

# Same formulas in the same order with the same table entries (exact lookups): the gap is the
# summation order of the 4^4-term tensor contraction (numpy einsum vs level-first 4-term dot
# products) and of |grad|, ~2e-14 measured on Q_n; 1e-12 is the bound.
REL_TOL = 1e-12
# A harmonic-vs-distance-field gap this large is far above rounding: the state exercises the
# tabulated field (a twin that used the distance field's Q_n, V2n fails the comparison).
EXERCISED = 1e-6
N_STATES = 200
N_INSIDE = 10  # states with the field point inside the obstacle (the region's q_n, e_n)
# explicit gains (alpha2 > 0: the LAC terms Q_t, chi_T are in u; the default gains of this
# symmetric scene may size alpha2 to 0)
GAINS = {"alpha1": 1.6, "c_qdot": 8.0, "alpha2": 0.8, "v_sat": 1.8}
BOX = {"shape": "box", "lower": [0.6, -0.3, -0.25, -0.2], "upper": [0.9, 0.25, 0.3, 0.2],
       "band": 0.3, "name": "box4"}
ELLIPSOID = {"shape": "ellipsoid", "center": [0.75, 0.0, 0.0, 0.0],
             "semi_axes": [0.2, 0.3, 0.25, 0.22], "band": 0.3, "name": "egg4"}

LINK = ('<link name="{0}"><inertial><mass value="{1}"/><inertia ixx="{2}" ixy="0" ixz="0" '
        'iyy="{2}" iyz="0" izz="{2}"/></inertial></link>')
JOINT = ('<joint name="{0}" type="{4}"><parent link="{1}"/><child link="{2}"/>'
         '<axis xyz="{3}"/><limit lower="-5" upper="5" effort="100" velocity="10"/></joint>')


@pytest.fixture(scope="module")
def urdf4(tmp_path_factory) -> str:
    text = ('<robot name="point4"><link name="world"/>' + LINK.format("sx", 0, 0)
            + LINK.format("sy", 0, 0) + LINK.format("sz", 0, 0) + LINK.format("p", 1, 1)
            + JOINT.format("x", "world", "sx", "1 0 0", "prismatic")
            + JOINT.format("y", "sx", "sy", "0 1 0", "prismatic")
            + JOINT.format("z", "sy", "sz", "0 0 1", "prismatic")
            + JOINT.format("w", "sz", "p", "0 0 1", "revolute") + "</robot>")
    path = tmp_path_factory.mktemp("robot4") / "point4.urdf"
    path.write_text(text)
    return str(path)


def _scenario(urdf, obstacle, fields="harmonic"):
    return scenario_from_dict({
        "robot": urdf, "space": "joint", "start": [0.0, 0.1, 0.08, 0.05],
        "target": [1.6, 0.0, 0.05, 0.0], "pd": {"kp": 1.0, "kd": 2.0},
        "steering": {"mode": "vpf", "fields": fields, "gains": GAINS},
        "obstacles": [obstacle],
    })


@pytest.fixture(scope="module", params=["box", "ellipsoid"])
def scene(request, urdf4, standin_build):
    """(scenario, harmonic controller, distance-field controller) of one 4-D obstacle."""
    mp = pytest.MonkeyPatch()
    mp.setattr(bands, "build_nd_field", standin_build)
    bands.clear_cache()
    obstacle = BOX if request.param == "box" else ELLIPSOID
    sc = _scenario(urdf4, obstacle)
    robot = check_scenario(sc)
    ctrl = build_controller(sc, robot)
    dist = build_controller(_scenario(urdf4, obstacle, "distance"), robot)
    yield sc, ctrl, dist
    mp.undo()
    bands.clear_cache()


def _compare(ctrl, dist, fn, qs, dqs):
    worst = 0.0
    exercised = 0
    for q, dq in zip(qs, dqs, strict=True):
        u, ug, ul = ctrl(q, dq), ctrl.pd(q, dq), ctrl.local(q, dq)
        scale = np.max(np.abs(ug)) + np.max(np.abs(ul))
        worst = max(worst, np.max(np.abs(np.asarray(fn(q, dq)).ravel() - u)) / scale)
        exercised += np.max(np.abs(dist(q, dq) - u)) / scale > EXERCISED
    return worst, exercised


def test_export_cli_compiles_and_matches_python(tmp_path, compiled, scene, capsys, band_states):
    """``vpf export`` of the scenario file (exit 0, files written), then the SX twin and the
    compiled C of the same controller against ``ctrl(q, dq)``."""
    sc, ctrl, dist = scene
    steer = ctrl.steering[0]
    fld = steer.field
    assert isinstance(fld, _spatial_nd.NdSpatialBandField) and fld.dim == 4
    assert fld.lac is not None and steer.gains["alpha2"] > 0  # Q_t, chi_T are in u
    toml = tmp_path / "scene.toml"
    toml.write_text(_toml(sc))
    assert main(["export", str(toml), "--out", str(tmp_path / "cli")]) == 0
    out = capsys.readouterr()
    assert "vpf_controller.c" in out.out and out.err == ""
    assert (tmp_path / "cli" / "vpf_controller.c").stat().st_size > 0
    assert not (tmp_path / "cli" / DATA_FILE).exists()  # N = 4: tables embedded in the C
    sx = build_symbolic_controller(ctrl)
    cfun = compiled(ctrl, tmp_path / "c", fast=True)  # -O0: same IEEE arithmetic (conftest)
    qs, dqs = band_states(steer, np.random.default_rng(7), N_STATES, N_INSIDE)
    worst_sx, exercised = _compare(ctrl, dist, sx, qs, dqs)
    worst_c, _ = _compare(ctrl, dist, cfun, qs, dqs)
    name = fld.region.name
    print(f"4-D {name} tabulated: {len(qs)} states ({N_INSIDE} inside), {exercised} differ "
          f"from the distance field; SX vs Python {worst_sx:.1e}, C vs Python {worst_c:.1e}, "
          f"{sx.n_instructions()} SX instructions")
    assert worst_sx <= REL_TOL, f"{name}: SX vs Python relative error {worst_sx:.2e}"
    assert worst_c <= REL_TOL, f"{name}: C vs Python relative error {worst_c:.2e}"
    assert exercised >= 0.5 * len(qs), f"{name}: only {exercised} states exercise the field"


def _toml(sc) -> str:
    o = sc.obstacles[0]
    geo = (f"lower = {list(o.lower)}\nupper = {list(o.upper)}" if o.shape == "box" else
           f"center = {list(o.center)}\nsemi_axes = {list(o.semi_axes)}")
    gains = ", ".join(f"{k} = {v}" for k, v in GAINS.items())
    return (f'robot = "{sc.robot}"\nspace = "joint"\nstart = {list(sc.start)}\n'
            f"target = {list(sc.target)}\n[pd]\nkp = 1.0\nkd = 2.0\n"
            f'[steering]\nmode = "vpf"\ngains = {{ {gains} }}\n'
            f'[[obstacles]]\nshape = "{o.shape}"\nname = "{o.name}"\n{geo}\nband = {o.band}\n')


def test_sample_matches_field(scene, band_states, assert_sample_matches):
    """Every sampled quantity (q, Q_n, V2n, V2t, Q_t, chi_T) of the SX twin against
    ``NdSpatialBandField.sample`` (single-point path) in and near the band."""
    import casadi as ca

    fld = scene[1].steering[0].field
    x = ca.SX.sym("x", 4)
    smp = nd_spatial_sample(fld, x, "t")
    f = ca.Function("smp", [x], [smp.q, smp.Qn, smp.V2n, smp.V2t, smp.Qt, smp.chi_T])
    xs, _ = band_states(scene[1].steering[0], np.random.default_rng(9), N_STATES, N_INSIDE)
    assert_sample_matches(f, fld, xs, REL_TOL)


def test_table_of_unknown_layout_raises_with_hint(scene):
    from dataclasses import replace

    import casadi as ca

    fld = scene[1].steering[0].field
    bad = replace(fld, F1=fld.F1.reshape(fld.F1.shape[0], -1))
    with pytest.raises(SymbolicUnsupportedError, match=r'(box4|egg4).*fields = "distance"'):
        nd_spatial_sample(bad, ca.SX.sym("x", 4), "t")
