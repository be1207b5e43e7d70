"""Lean ``vpf export`` of a 5-D harmonic table field: the tables as a data file.

A 5-D joint-space box (a point mass on x, y, z prismatic joints, then revolute joints about z
and x with unit inertias: joint space ``R^5``, ``D`` constant) with the tabulated orthant field
of ``_spatial_nd`` (N >= ``LEAN_DIM``): ``vpf export`` writes C code without the 144k table
values plus ``vpf_controller_tables.bin``; the gcc-compiled C, after ``vpf_init(path)``,
reproduces the Python controller (``ctrl(q, dq)``, the compiled one-point sample) on states in
and near the band, including inside the obstacle, on rounded edges and corners and outside the
band; the states exercise the tabulated field (the distance-field controller differs there).
``vpf_init`` refuses a missing, foreign, truncated or altered file, and ``vpf_u`` refuses to
run without tables. The lean MX core evaluated in Python equals the embedded SX twin.

The tables are filled (sparse grid of ``SPARSE[5]``, as the real build) from a smooth even
stand-in for the BEM solution (``C`` on Gamma, 0 on Gamma_delta, varying along chart lines):
the export does not depend on where the table data come from, and a 5-D BEM build costs
1-4 min here.
"""

from __future__ import annotations

import ctypes
import json
import shutil
import subprocess
import time

import casadi as ca
import numpy as np
import pytest

from vpf_sym.cli import main
from vpf_sym.control import _spatial_nd, bands, build_controller
from vpf_sym.control._lean_export import DATA_FILE, MAGIC
from vpf_sym.control.symbolic import _controller_expr, build_symbolic_controller
from vpf_sym.scenario.check import check_scenario
from vpf_sym.scenario.load import scenario_from_dict

# The C code runs the embedded twin's arithmetic on the same entries (gathered instead of
# interpolated at integers, both exact): the gap to Python is the summation order of the
# 4^5-term contraction, ~3e-16 measured; 1e-12 is the bound.
REL_TOL = 1e-12
EXERCISED = 1e-6  # harmonic vs distance-field gap far above rounding (see the 4-D test)
LEAN_VS_EMBEDDED = 1e-15  # same SX operations on the same entries: rounding of the MX calls
N_STATES = 150
N_INSIDE = 8
GAINS = {"alpha1": 1.6, "c_qdot": 8.0, "alpha2": 0.8, "v_sat": 1.8}
BOX = {"shape": "box", "lower": [-0.15] * 5, "upper": [0.15, 0.2, 0.1, 0.15, 0.25],
       "band": 0.3, "name": "box5"}
CC = shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="no system C compiler (gcc)")

LINK = ('<link name="{0}"><inertial><mass value="{1}"/><inertia ixx="{2}" ixy="0" ixz="0" '
        'iyy="{2}" iyz="0" izz="{2}"/></inertial></link>')
JOINT = ('<joint name="j{0}" type="{4}"><parent link="{1}"/><child link="{2}"/>'
         '<axis xyz="{3}"/><limit lower="-5" upper="5" effort="100" velocity="10"/></joint>')


def _urdf5(folder) -> str:
    names = ["s0", "s1", "s2", "s3", "p"]
    axes = ["1 0 0", "0 1 0", "0 0 1", "0 0 1", "1 0 0"]
    kinds = ["prismatic"] * 3 + ["revolute"] * 2
    text = ('<robot name="point5"><link name="world"/>'
            + "".join(LINK.format(nm, 1 if nm == "p" else 0, 1 if k >= 3 else 0)
                      for k, nm in enumerate(names))
            + "".join(JOINT.format(k, "world" if k == 0 else names[k - 1], names[k], axes[k],
                                   kinds[k]) for k in range(5)) + "</robot>")
    path = folder / "point5.urdf"
    path.write_text(text)
    return str(path)


def _scenario(urdf, fields="harmonic"):
    return scenario_from_dict({
        "robot": urdf, "space": "joint", "start": [-0.8, 0.05, 0.0, 0.02, 0.0],
        "target": [0.8, 0.0, 0.0, 0.0, 0.0],
        "pd": {"kp": 1.0, "kd": 2.0, "gravity_compensation": True},
        "steering": {"mode": "vpf", "fields": fields, "gains": GAINS}, "obstacles": [BOX]})


def _toml(sc) -> str:
    gains = ", ".join(f"{k} = {v}" for k, v in GAINS.items())
    return (f'robot = "{sc.robot}"\nspace = "joint"\nstart = {list(sc.start)}\n'
            f"target = {list(sc.target)}\n[pd]\nkp = 1.0\nkd = 2.0\n"
            "gravity_compensation = true\n"
            f'[steering]\nmode = "vpf"\ngains = {{ {gains} }}\n'
            f'[[obstacles]]\nshape = "box"\nname = "box5"\nlower = {BOX["lower"]}\n'
            f'upper = {BOX["upper"]}\nband = {BOX["band"]}\n')


@pytest.fixture(scope="module")
def exported(tmp_path_factory, standin_build):
    """``vpf export`` of the 5-D scene (CLI), compiled once: (ctrl, distance ctrl, out, so,
    CLI output, gcc seconds)."""
    folder = tmp_path_factory.mktemp("export5")
    mp = pytest.MonkeyPatch()
    mp.setattr(bands, "build_nd_field", standin_build)
    bands.clear_cache()
    try:
        sc = _scenario(_urdf5(folder))
        robot = check_scenario(sc)
        ctrl = build_controller(sc, robot)
        dist = build_controller(_scenario(sc.robot, "distance"), robot)
        toml = folder / "scene.toml"
        toml.write_text(_toml(sc))
        out = folder / "c"
        import contextlib
        import io

        buf, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
            code = main(["export", str(toml), "--out", str(out)])
        assert code == 0 and err.getvalue() == ""
        so = out / "libvpf_controller.so"
        t = time.perf_counter()
        # -O0: the same IEEE arithmetic as the README's -O2, 5x faster to compile (see
        # FAST_OPT in conftest.py)
        subprocess.run([CC, "-O0", "-shared", "-fPIC", str(out / "vpf_controller.c"), "-o",
                        str(so), "-lm"], check=True, capture_output=True)
        yield ctrl, dist, out, so, buf.getvalue(), time.perf_counter() - t
    finally:
        mp.undo()
        bands.clear_cache()


def test_lean_files_compile_and_match_python(exported, band_states, c_controller):
    ctrl, dist, out, so, printed, gcc_s = exported
    fld = ctrl.steering[0].field
    assert isinstance(fld, _spatial_nd.NdSpatialBandField) and fld.dim == 5
    assert fld.lac is not None and ctrl.steering[0].gains["alpha2"] > 0
    meta = json.loads((out / "controller.json").read_text())
    entries = fld.F1.size + fld.F2.size
    assert DATA_FILE in printed and "vpf_init" in printed
    assert meta["files"] == ["vpf_controller.c", "vpf_controller.h", DATA_FILE]
    assert meta["tables"]["entries"] == [fld.F1.size, fld.F2.size]
    data = (out / DATA_FILE).read_bytes()
    assert data[:8] == MAGIC and len(data) == 8 + 8 * (2 + 2) + 8 * entries
    body = np.frombuffer(data[8 + 8 * 4:], dtype="<f8")
    assert np.array_equal(body, np.concatenate([fld.F1.ravel(), fld.F2.ravel()]))
    c_bytes = (out / "vpf_controller.c").stat().st_size
    # the 144k values are not in the C code (~9.1 MB of C: per face one lookup for the face
    # blend of Q_n and one per tangent axis for the piece blend, 26 lookups of 1024 entries;
    # embedded as text the 144k values alone would add ~24 bytes each, 3.5 MB)
    assert c_bytes < 8 * 8 * entries
    assert "vpf_init" in (out / "README.md").read_text()
    assert "int vpf_init(const char* path);" in (out / "vpf_controller.h").read_text()
    cfun = c_controller(so, 5, out / DATA_FILE)
    qs, dqs = band_states(ctrl.steering[0], np.random.default_rng(21), N_STATES, N_INSIDE)
    worst, exercised = 0.0, 0
    for q, dq in zip(qs, dqs, strict=True):
        u, ug, ul = ctrl(q, dq), ctrl.pd(q, dq), ctrl.local(q, dq)
        scale = np.max(np.abs(ug)) + np.max(np.abs(ul))
        worst = max(worst, np.max(np.abs(cfun(q, dq) - u)) / scale)
        exercised += np.max(np.abs(dist(q, dq) - u)) / scale > EXERCISED
    print(f"5-D box lean export: C {c_bytes / 1e6:.2f} MB, tables {len(data) / 1e6:.2f} MB, "
          f"gcc -O0 {gcc_s:.1f} s; {len(qs)} states, {exercised} exercise the table; "
          f"C vs Python {worst:.1e}")
    assert worst <= REL_TOL, f"C vs Python relative error {worst:.2e}"
    assert exercised >= 0.5 * len(qs), f"only {exercised} states exercise the field"


def test_vpf_init_refuses_bad_files_and_vpf_u_needs_tables(exported, tmp_path, c_controller):
    ctrl, _, out, so, _, _ = exported
    lib_copy = tmp_path / "libcopy.so"  # a fresh handle: no tables loaded yet
    shutil.copy(so, lib_copy)
    cfun = c_controller(lib_copy, 5)
    dbl = ctypes.c_double * 5
    q, dq, u = dbl(*([0.3] * 5)), dbl(*([0.0] * 5)), dbl()
    cfun.arg[0] = ctypes.cast(q, ctypes.POINTER(ctypes.c_double))
    cfun.arg[1] = ctypes.cast(dq, ctypes.POINTER(ctypes.c_double))
    cfun.res[0] = ctypes.cast(u, ctypes.POINTER(ctypes.c_double))
    lib = cfun.lib
    assert lib.vpf_u(cfun.arg, cfun.res, cfun.iw, cfun.w, 0) == 1  # not initialised
    good = (out / DATA_FILE).read_bytes()
    bad = {"missing": None, "not a table file": b"PK\x03\x04" + good[4:],
           "truncated": good[:-8], "one value changed": bytearray(good),
           "longer": good + b"\0" * 8}
    bad["one value changed"][-3] ^= 0x10
    want = {"missing": 1, "not a table file": 2, "truncated": 3, "one value changed": 4,
            "longer": 3}
    for what, content in bad.items():
        path = tmp_path / f"{what.replace(' ', '_')}.bin"
        if content is not None:
            path.write_bytes(bytes(content))
        assert lib.vpf_init(str(path).encode()) == want[what], what
        assert lib.vpf_u(cfun.arg, cfun.res, cfun.iw, cfun.w, 0) == 1, what
    assert lib.vpf_init(str(out / DATA_FILE).encode()) == 0
    assert lib.vpf_u(cfun.arg, cfun.res, cfun.iw, cfun.w, 0) == 0
    np.testing.assert_allclose(np.array(u[:]), ctrl(np.full(5, 0.3), np.zeros(5)),
                               rtol=REL_TOL, atol=REL_TOL)
    lib.vpf_free()
    assert lib.vpf_u(cfun.arg, cfun.res, cfun.iw, cfun.w, 0) == 1


def test_lean_core_equals_the_embedded_twin(exported):
    """The MX core (gathered entries) evaluated in Python with the tables as inputs against
    ``build_symbolic_controller`` (interpolants with the embedded tables)."""
    from vpf_sym.control._lean_export import lean_core
    from vpf_sym.control._sx_nd_tables import gather_tables

    ctrl = exported[0]
    with gather_tables() as sink:
        q, dq, u = _controller_expr(ctrl)
    core, data, names = lean_core(q, dq, u, sink)
    assert names == ["obs0_v1n", "obs0_v2n"] and core.n_in() == 4
    sx = build_symbolic_controller(ctrl)
    rng = np.random.default_rng(4)
    c = ctrl.steering[0].field.chart.c
    for _ in range(40):
        d = rng.normal(size=5)
        x = c + rng.uniform(0.0, 0.7) * d / np.linalg.norm(d)
        v = rng.normal(scale=0.5, size=5)
        a = np.array(core(x, v, *[ca.DM(t) for t in data])).ravel()
        b = np.array(sx(x, v)).ravel()
        assert np.max(np.abs(a - b)) <= LEAN_VS_EMBEDDED * max(1.0, np.max(np.abs(b)))
