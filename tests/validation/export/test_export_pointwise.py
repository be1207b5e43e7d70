"""``vpf export`` of pointwise (certified-style) gains: the SX twin and the gcc-compiled C of
``u(q, dq)`` reproduce the Python controller with ``alpha1'(q, dq) = min(alpha1_bar,
(-phi_n)_+ / m_Q + eps)`` and the inward-only brake (MATH.md §4, ``_pointwise``).

Gains are fixed explicit numbers of the certified magnitude (paper-fig7: the values of a
``certify`` run), so no certification runs here. Each case also checks that the states
exercise the pointwise law: the uniform-law controller (same gains without ``alpha1_eps``)
differs from it on inward-moving states (the brake is the same there, so the difference is
``alpha1'``) and on outward-moving ones (the brake), so a twin that kept ``alpha1`` constant
or braked on ``|v_n|`` fails the comparison.
"""

import json
import shutil
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from vpf_sym.control import build_controller
from vpf_sym.control._ik import try_inverse_kinematics
from vpf_sym.control.fields import RadialBandField
from vpf_sym.control.obstacles import Ball, Ellipsoid, Polygon
from vpf_sym.control.symbolic import (
    SymbolicUnsupportedError,
    build_symbolic_controller,
    normal_hessian_sx,
    steering_force,
)
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import check_scenario

# Same formulas in the same order (the drift's Jdot dq is exact on both sides: Pinocchio's
# classical acceleration at ddq = 0 vs ca.jtimes of the SX Jacobian, equal to rounding), so the
# gap is op-order rounding (~1e-14 measured); 1e-12 is the bound, a 100x margin.
REL_TOL = 1e-12
# A pointwise-vs-uniform gap this large is far above rounding: the state exercises the law.
EXERCISED = 1e-6
N_STATES = 300
CC = shutil.which("gcc")

CASES = {
    # certified magnitude for paper-fig7 (alpha1 is the cap alpha1_bar)
    "paper-fig7": dict(alpha1=6.65, c_qdot=7.53, alpha2=0.763, alpha1_eps=0.0704, v_sat=0.545),
    # the ur5 default magnitude (scenario comments) with an eps of the same relative size
    "ur5-ball": dict(alpha1=3.3, c_qdot=2.3, alpha2=42.0, alpha1_eps=0.05, v_sat=0.6),
}


def _controllers(name):
    sc = load_scenario(name, check=False)
    robot = check_scenario(sc)
    gains = CASES[name]
    uniform = {k: v for k, v in gains.items() if k != "alpha1_eps"}
    pw = build_controller(replace(sc, steering=replace(sc.steering, gains=gains)), robot)
    un = build_controller(replace(sc, steering=replace(sc.steering, gains=uniform)), robot)
    return sc, pw, un


def _states(sc, ctrl, rng):
    """Configurations with field points at band coordinates -0.3 .. 1.2 delta (mostly in the
    band, some inside A and some just outside), and velocities of the declared magnitude."""
    s = ctrl.steering[0]
    fld = s.field
    m = int(1.3 * N_STATES)
    qn = fld.delta * rng.uniform(-0.3, 1.2, m)
    if isinstance(fld, RadialBandField):
        u = rng.normal(size=(m, fld.dim))
        u /= np.linalg.norm(u, axis=1)[:, None]
        xs = np.asarray(fld.region.center) + (fld.region.radius + qn)[:, None] * u
    else:
        xs = fld.curve.point(rng.uniform(0.0, fld.curve.period, m), qn)
    qs = [x if ctrl.space == "joint" else
          try_inverse_kinematics(ctrl.robot, x, sc.start, ctrl.dim, ctrl.frame) for x in xs]
    qs = np.array([q for q in qs if q is not None])
    return qs, rng.normal(scale=0.6, size=qs.shape)


def _normal_speed(ctrl, q, dq) -> float:
    s = ctrl.steering[0]
    x, J = s.point_and_jacobian(q)
    v = dq if J is None else J @ dq
    return float(s.field.sample(x[None]).Qn[0] @ v)


@pytest.mark.skipif(CC is None, reason="no system C compiler (gcc)")
@pytest.mark.parametrize("seed, name", [(23, "paper-fig7"), (29, "ur5-ball")])
def test_pointwise_export_matches_python(tmp_path, compiled, seed, name):
    sc, ctrl, uniform = _controllers(name)
    sx = build_symbolic_controller(ctrl)
    cfun = compiled(ctrl, tmp_path)
    meta = json.loads((tmp_path / "controller.json").read_text())
    obstacle = next(iter(ctrl.gains))
    assert meta["gains"][obstacle]["alpha1_eps"] == CASES[name]["alpha1_eps"]

    qs, dqs = _states(sc, ctrl, np.random.default_rng(seed))
    assert len(qs) >= N_STATES
    worst_sx = worst_c = 0.0
    law = brake = 0
    for q, dq in zip(qs, dqs, strict=True):
        u, ug, ul = ctrl(q, dq), ctrl.pd(q, dq), ctrl.local(q, dq)
        scale = np.max(np.abs(ug)) + np.max(np.abs(ul))
        worst_sx = max(worst_sx, np.max(np.abs(np.array(sx(q, dq)).ravel() - u)) / scale)
        worst_c = max(worst_c, np.max(np.abs(cfun(q, dq) - u)) / scale)
        if np.max(np.abs(uniform(q, dq) - u)) / scale > EXERCISED:
            if _normal_speed(ctrl, q, dq) < 0:
                law += 1
            else:
                brake += 1
    print(f"{name} pointwise: {len(qs)} states, alpha1' law {law}, brake {brake}; "
          f"SX vs Python {worst_sx:.1e}, C vs Python {worst_c:.1e}")
    assert worst_sx <= REL_TOL, f"{name}: SX vs Python relative error {worst_sx:.2e}"
    assert worst_c <= REL_TOL, f"{name}: C vs Python relative error {worst_c:.2e}"
    assert law >= 0.2 * len(qs), f"{name}: only {law} inward states exercise alpha1'(q, dq)"
    assert brake >= 0.2 * len(qs), f"{name}: only {brake} outward states exercise the brake"


@pytest.mark.parametrize("region", [
    Ellipsoid(center=(0.0, 0.0), semi_axes=(1.0, 0.5), name="egg"),
    Polygon(vertices=((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)), name="tri"),
])
def test_pointwise_on_unsupported_region_raises(region):
    with pytest.raises(SymbolicUnsupportedError, match=region.name):
        normal_hessian_sx(region, ca.SX.sym("x", 2))


def test_pointwise_without_drift_raises():
    """``steering_force`` alone has no drift: pointwise gains must not fall back to the cap."""
    _, ctrl, _ = _controllers("ur5-ball")
    s = ctrl.steering[0]
    x = ca.SX.sym("x", s.dim)
    with pytest.raises(SymbolicUnsupportedError, match="drift"):
        steering_force(s, x, ca.SX.sym("v", s.dim))


def test_normal_hessian_matches_numeric():
    """``normal_hessian_sx`` of a ball and a box against ``_pointwise.normal_hessian``, outside
    (closed forms), inside the box (nearest face, zero Hessian) and at the ball's centre."""
    from vpf_sym.control._pointwise import normal_hessian
    from vpf_sym.control.obstacles import Box

    rng = np.random.default_rng(37)
    x = ca.SX.sym("x", 3)
    for region in (Ball(center=(0.1, -0.2, 0.3), radius=0.5),
                   Box(lower=(-1.0, -0.5, 0.0), upper=(1.0, 0.5, 0.4))):
        e, h = normal_hessian_sx(region, x)
        f = ca.Function("nh", [x], [e, h])
        pts = list(rng.uniform(-1.5, 1.5, size=(200, 3)))
        pts.append(np.asarray(getattr(region, "center", (0.0, 0.0, 0.2)), dtype=float))
        for p in pts:
            e_num, h_num = normal_hessian(region, p)
            e_sx, h_sx = (np.array(a) for a in f(p))
            assert np.allclose(e_sx.ravel(), e_num, rtol=REL_TOL, atol=0)
            assert np.allclose(h_sx, h_num, rtol=REL_TOL, atol=REL_TOL * np.max(np.abs(h_num)))


def test_cli_exports_pointwise_gains_from_toml(tmp_path, capsys):
    """A scenario TOML whose gains table carries ``alpha1_eps`` exports the pointwise law."""
    from importlib.resources import files

    from vpf_sym.cli import main

    text = (files("vpf_sym.scenario") / "builtin" / "paper-fig7.toml").read_text()
    table = ", ".join(f"{k} = {v}" for k, v in CASES["paper-fig7"].items())
    assert 'mode = "vpf"\n' in text
    path = tmp_path / "fig7-pointwise.toml"
    path.write_text(text.replace('mode = "vpf"\n', f'mode = "vpf"\ngains = {{ {table} }}\n'))
    out = tmp_path / "out"
    assert main(["export", str(path), "--out", str(out)]) == 0
    assert "vpf_controller.c" in capsys.readouterr().out
    meta = json.loads((out / "controller.json").read_text())
    assert meta["gains"]["slab"]["alpha1_eps"] == CASES["paper-fig7"]["alpha1_eps"]
    assert meta["gains"]["slab"]["alpha1"] == CASES["paper-fig7"]["alpha1"]
    assert meta["alpha1_law"] == {"slab": "pointwise"}
    assert "Pointwise obstacles (slab)" in (out / "README.md").read_text()
