"""PPC normal dynamics (MATH.md [8b]) and the paper's polar-arm scene (MATH.md §2, §11)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vpf_sym.control import build_controller
from vpf_sym.control.fields import RadialBandField
from vpf_sym.control.obstacles import Ball
from vpf_sym.control.steering import ObstacleSteering
from vpf_sym.exceptions import GeometryError
from vpf_sym.scenario import Obstacle, Scenario, Steering

DELTA, DELTA_D = 0.3, 0.12
V_IN = 0.5  # inward normal speed at Gamma_delta_d
DEPTH_TOL = 1e-3  # integration tolerance of the stopping depth (rtol 1e-10)
SLAB = Obstacle(shape="box", lower=(0.6, 0.8), upper=(3.0, 1.2), band=0.3, name="slab")
START, TARGET = (np.pi / 4, np.sqrt(8.0)), (0.0, 2.0)


def _entry(c_qdot):
    """Point mass (M = 1, no PD) shot radially at a ball; returns min q_n and the bound."""
    ball = Ball((0.0, 0.0), 1.0)
    st = ObstacleSteering(None, RadialBandField(ball, DELTA, DELTA_D), "spf",
                          {"alpha1": 0.0, "c_qdot": c_qdot, "alpha2": 0.0, "v_sat": 10.0},
                          None, "joint", 2)
    x0 = np.array([1.0 + DELTA_D, 0.0])

    def rhs(t, y):
        return np.r_[y[2:], st.force(y[:2], y[2:])[0]]

    ev = lambda t, y: y[2]  # noqa: E731  (radial velocity changes sign: turning point)
    ev.terminal = True
    sol = solve_ivp(rhs, (0, 50), np.r_[x0, -V_IN, 0.0], rtol=1e-10, atol=1e-12, events=ev)
    return float(np.min(np.linalg.norm(sol.y[:2], axis=0)) - 1.0)


def test_ppc_stops_within_declared_depth():
    c = 1.1 * V_IN / DELTA_D  # [8b] with a = 1, m = 1, margin 10 %
    q_min = _entry(c)
    k = c  # C_qdot a_min m_min
    assert q_min > 0
    # exact cancellation of alpha1' (= 0 here): the stop is at delta_d - |v|/k
    assert abs(q_min - (DELTA_D - V_IN / k)) < DEPTH_TOL


def test_ppc_at_half_the_bound_penetrates():
    assert _entry(0.5 * V_IN / DELTA_D) < 0


def _polar(mode):
    import vpf_sym.robots as robots

    robot = robots.load("polar")
    sc = Scenario(robot="polar", start=START, target=TARGET, obstacles=(SLAB,),
                  steering=Steering(mode=mode))
    ctrl = build_controller(sc, robot)

    def rhs(t, y):
        q, dq = y[:2], y[2:]
        return np.r_[dq, robot.forward_dynamics(q, dq, ctrl(q, dq))]

    sol = solve_ivp(rhs, (0, 100), np.r_[START, 0, 0], rtol=1e-6, atol=1e-8, max_step=0.1)
    X = np.array([robot.fk(q)[:2] for q in sol.y[:2].T])
    clear = np.array([ctrl.clearances(q)[0] for q in sol.y[:2].T])
    return X, clear, ctrl


@pytest.mark.slow
def test_polar_spf_stalls_above_the_slab():
    X, clear, _ = _polar("spf")
    assert clear.min() > 0
    assert np.linalg.norm(X[-1] - [2.0, 0.0]) > 0.5
    assert 1.2 < X[-1, 1] < 1.6  # stalls on top of the band (MATH.md §11: y ~ 1.45-1.55)


@pytest.mark.slow
def test_polar_vpf_reaches_the_target():
    X, clear, ctrl = _polar("vpf")
    assert clear.min() > 0
    assert np.linalg.norm(X[-1] - [2.0, 0.0]) < 0.05
    assert X[:, 0].max() > 3.0  # passes the right end of the slab (MATH.md §11: x ~ 3.4)
    assert ctrl.steering[0].field.lac_check().diagnostics["lac_orthogonality"] < 2e-2


@pytest.mark.parametrize(
    "kw, msg",
    [
        (dict(obstacles=(Obstacle(shape="box", lower=(0.6, 0.8), upper=(3.0, 1.2), band=0.0,
                                  name="s"),)), "band must be > 0"),
        (dict(start=(np.pi / 4, 1.4)), "start is inside"),
        (dict(target=(np.pi / 6, 2.0)), "target is inside"),
        (dict(obstacles=(SLAB, Obstacle(shape="ball", center=(2.0, 1.6), radius=0.2, band=0.2,
                                        name="ball"))), "'slab' and 'ball' intersect"),
    ],
)
def test_bad_scene_one_line(kw, msg):
    import vpf_sym.robots as robots

    base = dict(robot="polar", start=START, target=TARGET, obstacles=(SLAB,),
                steering=Steering(mode="spf"))
    base.update(kw)
    with pytest.raises(GeometryError, match=msg) as e:
        build_controller(Scenario(**base), robots.load("polar"))
    assert "\n" not in str(e.value)
