"""``vpf export``: the generated C, compiled by the system compiler, reproduces ``ctrl(q, dq)``.

The C library is loaded with ``ctypes`` and called through the signature the export's
README states (``vpf_u(arg, res, iw, w, mem)`` with work sizes from ``vpf_u_work``), so the
test checks the C API a user sees, not CasADi's own loader.
"""

import json
import shutil
import sys

import numpy as np
import pytest

from vpf_sym.cli import main
from vpf_sym.control import build_controller
from vpf_sym.control._ik import try_inverse_kinematics
from vpf_sym.control.fields import RadialBandField
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import check_scenario

# The C code evaluates the same SX graph as the twin (itself within ~4e-15 of the numpy
# controller, tests/unit/control/test_control_symbolic.py); gcc -O2 keeps IEEE semantics (no
# -ffast-math) and libm's sin/cos/atan2/exp/log are correctly rounded to ~1 ulp, so the same
# 1e-12 relative bound applies with a wide margin.
REL_TOL = 1e-12
N_STATES = 300
CC = shutil.which("gcc")

pytestmark = pytest.mark.skipif(CC is None, reason="no system C compiler (gcc)")


def _field_points(steer, rng, m):
    """Points in and around one band (band coordinates -0.3 delta .. 1.5 delta)."""
    fld = steer.field
    q = fld.delta * np.concatenate([rng.uniform(-0.3, 1.0, m - m // 4),
                                    1.0 + 1e-3 * rng.uniform(-1, 1, m // 8),
                                    rng.uniform(1.0, 1.5, m // 4 - m // 8)])
    if isinstance(fld, RadialBandField):
        u = rng.normal(size=(m, fld.dim))
        u /= np.linalg.norm(u, axis=1)[:, None]
        return np.asarray(fld.region.center) + (fld.region.radius + q)[:, None] * u
    return fld.curve.point(rng.uniform(0.0, fld.curve.period, m), q)


def _states(sc, ctrl, rng):
    qs = []
    per = int(np.ceil(1.2 * N_STATES / len(ctrl.steering)))
    for s in ctrl.steering:
        for x in _field_points(s, rng, per):
            q = x if ctrl.space == "joint" else try_inverse_kinematics(
                ctrl.robot, x, sc.start, ctrl.dim, ctrl.frame)
            if q is not None:
                qs.append(q)
    qs = np.array(qs)
    return qs, rng.normal(scale=0.6, size=qs.shape)


@pytest.mark.parametrize("seed, name", [(17, "paper-fig7"), (18, "paper-fig8"), (19, "ur5-ball")])
def test_compiled_c_matches_python(tmp_path, compiled, seed, name):
    sc = load_scenario(name, check=False)
    ctrl = build_controller(sc, check_scenario(sc))
    cfun = compiled(ctrl, tmp_path)
    rng = np.random.default_rng(seed)
    qs, dqs = _states(sc, ctrl, rng)
    assert len(qs) >= N_STATES
    worst, active = 0.0, 0
    for q, dq in zip(qs, dqs, strict=True):
        u, ug, ul = ctrl(q, dq), ctrl.pd(q, dq), ctrl.local(q, dq)
        err = np.max(np.abs(cfun(q, dq) - u)) / (np.max(np.abs(ug)) + np.max(np.abs(ul)))
        worst = max(worst, err)
        active += bool(np.any(ul != 0))
    print(f"{name}: {len(qs)} states, {active} steered, C vs Python {worst:.1e}")
    assert worst <= REL_TOL, f"{name}: C vs Python relative error {worst:.2e}"
    assert active >= 0.3 * len(qs), f"{name}: only {active} states in a band"


def test_cli_writes_files_and_metadata(tmp_path, capsys):
    out = tmp_path / "fig8"
    assert main(["export", "paper-fig8", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for f in ("vpf_controller.c", "vpf_controller.h", "controller.json", "README.md"):
        assert (out / f).is_file() and f in printed
    c_text = (out / "vpf_controller.c").read_text()
    assert "int vpf_u(" in c_text and "main(" not in c_text
    meta = json.loads((out / "controller.json").read_text())
    assert meta["scenario"] == "paper-fig8" and meta["mode"] == "blind" and meta["nq"] == 2
    assert set(meta["gains"]) == {"ball1", "ball2", "ball3"}
    sc = load_scenario("paper-fig8", check=False)
    ctrl = build_controller(sc, check_scenario(sc))
    assert meta["gains"]["ball2"]["alpha2"] == pytest.approx(ctrl.gains["ball2"]["alpha2"])
    assert meta["function"]["inputs"] == {"q": 2, "dq": 2}


@pytest.mark.parametrize("argv, needle", [
    (["export", "no-such-scenario", "--out", "X"], "no-such-scenario"),
    (["export", "paper-fig8", "--out", "X", "--gains", "best"], "invalid choice"),
])
def test_cli_bad_input_exits_2(tmp_path, capsys, argv, needle):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_cli_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("")
    assert main(["export", "paper-fig8", "--out", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert "is a file" in err and len(err.splitlines()) == 1


def test_cli_certified_gains_are_exported(tmp_path, monkeypatch):
    """``--gains certified`` builds the controller from ``certify(scenario).gains`` (a stand-in
    certifier here: the real one takes minutes) and records those gains."""
    import vpf_sym.certify

    sc = load_scenario("paper-fig8", check=False)
    base = build_controller(sc, check_scenario(sc)).gains
    fake = {name: {k: 2.0 * v for k, v in g.items() if isinstance(v, float)}
            for name, g in base.items()}
    seen = []

    class Cert:
        gains = fake

    def certify(scenario, *args, **kwargs):
        seen.append(scenario.steering.gains)
        return Cert()

    monkeypatch.setattr(vpf_sym.certify, "certify", certify)
    out = tmp_path / "cert"
    assert main(["export", "paper-fig8", "--out", str(out), "--gains", "certified"]) == 0
    meta = json.loads((out / "controller.json").read_text())
    assert seen and all(g == "certified" for g in seen)
    assert meta["gains_policy"] == "certified"
    for name in fake:
        assert meta["gains"][name]["alpha2"] == fake[name]["alpha2"]


def test_cli_certified_without_certifier_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "vpf_sym.certify", None)  # import now fails
    assert main(["export", "paper-fig8", "--out", str(tmp_path), "--gains", "certified"]) == 2
    err = capsys.readouterr().err.strip()
    assert "certif" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "vpf_controller.c").exists()
