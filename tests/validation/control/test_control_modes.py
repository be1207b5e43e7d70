"""Modes beyond PPC/VPF on the slab: blind LAC, clamp, the N-D (projected-goal) LAC in a joint
space, pickling, explicit gains, and one-line errors."""

import pickle

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vpf_sym.control import MODES, build_controller
from vpf_sym.control.gains import free_motion
from vpf_sym.control.pd import PDController
from vpf_sym.exceptions import GeometryError, ScenarioError
from vpf_sym.scenario import Obstacle, Scenario, Steering

SLAB = Obstacle(shape="box", lower=(0.6, 0.8), upper=(3.0, 1.2), band=0.3, name="slab")
START, TARGET = (np.pi / 4, np.sqrt(8.0)), (0.0, 2.0)
REACH_TOL = 0.05  # the target tolerance [m] / [rad]


@pytest.fixture(scope="module")
def polar():
    import vpf_sym.robots as robots

    return robots.load("polar")


def _run(robot, ctrl, q0, horizon=100.0):
    n = robot.nq

    def rhs(t, y):
        return np.r_[y[n:], robot.forward_dynamics(y[:n], y[n:], ctrl(y[:n], y[n:]))]

    sol = solve_ivp(rhs, (0, horizon), np.r_[q0, np.zeros(n)], rtol=1e-6, atol=1e-8,
                    max_step=0.1)
    clear = np.array([ctrl.clearances(q) for q in sol.y[:n].T])
    return sol.y[:n].T, clear


def test_modes_registry_names():
    assert {"free", "spf", "vpf", "blind"} <= set(MODES)


@pytest.mark.slow
def test_blind_clockwise_passes_the_slab(polar):
    sc = Scenario(robot="polar", start=START, target=TARGET, obstacles=(SLAB,),
                  steering=Steering(mode="blind", circulation="cw"))
    ctrl = build_controller(sc, polar)
    Q, clear = _run(polar, ctrl, START)
    assert clear.min() > 0
    assert np.linalg.norm(polar.fk(Q[-1])[:2] - [2.0, 0.0]) < REACH_TOL


@pytest.mark.slow
def test_vpf_with_clamp_reaches(polar):
    sc = Scenario(robot="polar", start=START, target=TARGET, obstacles=(SLAB,),
                  steering=Steering(mode="vpf", clamp=True))
    ctrl = build_controller(sc, polar)
    Q, clear = _run(polar, ctrl, START)
    assert clear.min() > 0
    assert np.linalg.norm(polar.fk(Q[-1])[:2] - [2.0, 0.0]) < REACH_TOL


def test_joint_space_ball_uses_nd_lac(polar):
    """A ball in the 2-D joint space takes the N-D path (exact radial field, projected-goal
    LAC): Q_t . Q_n = 0 exactly, and the closed loop reaches without penetration."""
    sc0 = Scenario(robot="polar", start=START, target=TARGET, space="joint")
    Q, _ = free_motion(sc0, polar, PDController.from_scenario(sc0, polar))
    mid = Q[np.argmin(np.abs(np.linalg.norm(Q - START, axis=1)
                             - 0.5 * np.linalg.norm(np.subtract(TARGET, START))))]
    ball = Obstacle(shape="ball", center=tuple(mid), radius=0.15, band=0.15, name="ball")
    sc = Scenario(robot="polar", start=START, target=TARGET, space="joint", obstacles=(ball,),
                  steering=Steering(mode="vpf"))
    ctrl = build_controller(sc, polar)
    fld = ctrl.steering[0].field
    rng = np.random.default_rng(0)
    u = rng.normal(size=(200, 2))
    x = mid + (0.15 + rng.uniform(0, 0.15, 200))[:, None] * u / np.linalg.norm(u, axis=1)[:, None]
    smp = fld.sample(x)
    assert np.max(np.abs(np.sum(smp.Qt * smp.Qn, axis=1))) < 1e-12
    Qs, clear = _run(polar, ctrl, START)
    assert clear.min() > 0
    assert np.linalg.norm(Qs[-1] - TARGET) < REACH_TOL


def test_controller_pickles(polar):
    sc = Scenario(robot="polar", start=START, target=TARGET, obstacles=(SLAB,),
                  steering=Steering(mode="spf", gains=(("alpha1", 2.0), ("c_qdot", 3.0),
                                                       ("alpha2", 1.0), ("v_sat", 1.0))))
    ctrl = build_controller(sc, polar)
    other = pickle.loads(pickle.dumps(ctrl))
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = np.array([rng.uniform(0.2, 0.7), rng.uniform(1.5, 3.0)])
        dq = rng.normal(size=2) * 0.1
        np.testing.assert_array_equal(ctrl(q, dq), other(q, dq))
    assert ctrl.gains["slab"]["alpha1"] == 2.0


@pytest.mark.parametrize(
    "steering, err, msg",
    [
        (Steering(mode="nope"), ScenarioError, "unknown steering mode 'nope'"),
        (Steering(mode="spf", gains=(("alpha9", 1.0),)), ScenarioError, "unknown gain 'alpha9'"),
        (Steering(mode="spf", gains="magic"), ScenarioError, "unknown gains policy 'magic'"),
    ],
)
def test_bad_steering_one_line(polar, steering, err, msg):
    sc = Scenario(robot="polar", start=START, target=TARGET, obstacles=(SLAB,), steering=steering)
    with pytest.raises(err, match=msg) as e:
        build_controller(sc, polar)
    assert "\n" not in str(e.value)


def test_start_in_band_and_unknown_shape(polar):
    sc = Scenario(robot="polar", start=(np.arctan2(1.35, 2.0), np.hypot(2.0, 1.35)),
                  target=TARGET, obstacles=(SLAB,), steering=Steering(mode="spf"))
    with pytest.raises(GeometryError, match="start is inside the band of obstacle 'slab'"):
        build_controller(sc, polar)
    bad = Obstacle(shape="torus", band=0.2, center=(0.0, 0.0), name="t")  # type: ignore[arg-type]
    sc = Scenario(robot="polar", start=START, target=TARGET, obstacles=(bad,),
                  steering=Steering(mode="spf"))
    with pytest.raises(GeometryError, match="unknown shape 'torus'"):
        build_controller(sc, polar)


def test_free_mode_clearances_one_per_obstacle(polar):
    """Free mode applies no steering but still reports the signed distance to each obstacle:
    against the closed form for an axis-aligned box (outside: Euclidean distance to the box)."""
    ball = Obstacle(shape="ball", center=(2.0, 2.5), radius=0.2, band=0.2, name="ball")
    sc = Scenario(robot="polar", start=START, target=TARGET, obstacles=(SLAB, ball),
                  steering=Steering(mode="free"))
    ctrl = build_controller(sc, polar)
    assert ctrl.steering == ()
    rng = np.random.default_rng(3)
    for q in np.column_stack([rng.uniform(0.0, np.pi / 2, 20), rng.uniform(1.5, 3.5, 20)]):
        x = polar.fk(q)[:2]
        d_box = np.linalg.norm(np.maximum(np.maximum([0.6, 0.8] - x, x - [3.0, 1.2]), 0.0))
        c = ctrl.clearances(q)
        assert c.shape == (2,)
        if d_box > 0:
            assert abs(c[0] - d_box) < 1e-12
        assert abs(c[1] - (np.linalg.norm(x - [2.0, 2.5]) - 0.2)) < 1e-12


def test_lac_cache_distinguishes_robot_options(polar):
    """The Gamma_T/Gamma_0 partition depends on the dynamics, so a heavier polar arm must not
    reuse the LAC field cached for the 1 kg arm (the geometry-only fields may be shared)."""
    import vpf_sym.robots as robots

    sc = Scenario(robot="polar", start=START, target=TARGET, obstacles=(SLAB,),
                  steering=Steering(mode="vpf", gains=(("alpha1", 2.0), ("c_qdot", 3.0),
                                                       ("alpha2", 4.0))))
    light = build_controller(sc, polar).steering[0].field
    heavy_robot = robots.load("polar", mass=3.0)
    heavy = build_controller(sc, heavy_robot).steering[0].field
    again = build_controller(sc, polar).steering[0].field
    assert again is light
    assert heavy is not light
