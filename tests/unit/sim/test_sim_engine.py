"""The simulation engine on the polar arm's closed form (MATH.md §2, [4]) with stand-in
controllers defined here, so the engine is tested independently of the robot and control layers.
"""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from vpf_sym.scenario import Scenario
from vpf_sym.sim import simulate

KP, KD, MASS = 0.5, 5.0, 1.0
START = (math.pi / 4, math.sqrt(8.0))
TARGET = (0.0, 2.0)
# Slowest closed-loop modes at the target (MATH.md §2): r: s^2 + kd s + kp = 0; theta:
# r_d^2 s^2 + kd s + kp = 0. Late-time log-error slope lies between them.
S_R = (-KD + math.sqrt(KD**2 - 4 * KP)) / 2  # -0.1023
S_THETA = (-KD + math.sqrt(KD**2 - 4 * 4.0 * KP)) / (2 * 4.0)  # -0.1096
SLOPE_TOL = 2e-3  # fit over [60, 100] s: faster modes are below e^-1.1*60 there
EVENT_TOL = 1e-7  # event location of solve_ivp at rtol 1e-10 (root tolerance ~4 eps * t)
TRAJ_TOL = 1e-6  # two integrations of the same ODE at rtol 1e-10 / 1e-12, over 100 s
CLEAR_TOL = 1e-7  # refined minimum vs brute force on a 1e-4 s grid (quadratic in dt)


def polar_ddq(q, dq, u):
    th, r = q
    dth, dr = dq
    return np.array([(u[0] - 2 * MASS * r * dr * dth) / (MASS * r**2),
                     (u[1] + MASS * r * dth**2) / MASS])


class PolarClosedForm:
    """The polar arm of MATH.md [4]: D = diag(M r^2, M), c = (2 M r r' th', -M r th'^2)."""

    nq = 2

    def forward_dynamics(self, q, dq, u):
        return polar_ddq(q, dq, u)

    def fk(self, q, frame=None):
        return np.array([q[1] * math.cos(q[0]), q[1] * math.sin(q[0]), 0.0])


class PDWithRegions:
    """PD toward ``goal`` (MATH.md [2]); clearances of half-planes y > level or discs."""

    def __init__(self, goal=TARGET, walls=(), discs=()):
        self.goal = np.array(goal)
        self.walls = walls
        self.discs = discs

    def __call__(self, q, dq):
        return -KP * (q - self.goal) - KD * dq

    def field_point(self, q):
        return PolarClosedForm().fk(q)[:2]

    def clearances(self, q):
        x = self.field_point(q)
        out = [x[1] - level for level in self.walls]
        out += [float(np.linalg.norm(x - np.array(c))) - rad for c, rad in self.discs]
        return np.array(out)


def scenario(obstacles=(), **sim) -> Scenario:
    data = {"name": "t", "robot": "polar", "start": list(START), "target": list(TARGET),
            "steering": {"mode": "free"},
            "sim": {"duration": 100.0, "rtol": 1e-10, "atol": 1e-12, **sim},
            "obstacles": list(obstacles)}
    return Scenario.from_dict(data)


def reference(t_eval, t_end=100.0):
    """Independent integration of [4] under the PD (DOP853 at tighter tolerance)."""

    def f(_t, y):
        return np.concatenate([y[2:], polar_ddq(y[:2], y[2:], -KP * (y[:2] - TARGET)
                                                - KD * y[2:])])

    return solve_ivp(f, (0, t_end), [*START, 0, 0], method="DOP853", rtol=1e-12, atol=1e-14,
                     dense_output=True, t_eval=t_eval)


def box(lower_y):
    return {"shape": "box", "lower": [-10.0, lower_y - 5.0], "upper": [10.0, lower_y],
            "band": 0.1}


def disc(center, radius):
    return {"shape": "ball", "center": list(center), "radius": radius, "band": 0.1}


@pytest.fixture(scope="module")
def free_run():
    return simulate(scenario(), robot=PolarClosedForm(), controller=PDWithRegions())


def test_free_trajectory_matches_an_independent_integration(free_run):
    traj = free_run.trajectory
    ref = reference(traj.t)
    np.testing.assert_allclose(traj.q, ref.y[:2].T, atol=TRAJ_TOL)
    np.testing.assert_allclose(traj.dq, ref.y[2:].T, atol=TRAJ_TOL)
    np.testing.assert_allclose(traj.gripper[:, :2], traj.x, atol=0)
    np.testing.assert_allclose(traj.u, -KP * (traj.q - TARGET) - KD * traj.dq, atol=1e-15)


def test_free_error_decays_at_the_slowest_linear_rate(free_run):
    traj = free_run.trajectory
    late = traj.t >= 60.0
    slope = np.polyfit(traj.t[late], np.log(traj.error[late]), 1)[0]
    assert S_THETA - SLOPE_TOL <= slope <= S_R + SLOPE_TOL, slope


def test_free_metrics(free_run):
    m = free_run.metrics
    assert m.reached and not m.penetrated and not m.stalled
    assert m.final_error == pytest.approx(free_run.trajectory.error[-1], abs=0)
    assert m.final_error < 1e-3  # e^(-0.102 * 100) * 0.8 ~ 3e-5
    # time to target: the error crosses 0.05 there (independent root of the reference)
    ref = reference(None)
    def err(t):
        return np.hypot(*(PolarClosedForm().fk(ref.sol(t)[:2])[:2] - (2.0, 0.0))) - 0.05
    t_star = brentq(err, 20.0, 60.0, xtol=1e-12)
    assert m.time_to_target == pytest.approx(t_star, abs=EVENT_TOL * 100)
    # peak |u|: the initial PD force (at rest) is the largest along this overdamped motion
    u0 = np.linalg.norm(-KP * (np.array(START) - TARGET))
    assert m.peak_effort >= u0 and m.peak_effort == pytest.approx(
        np.max(np.linalg.norm(free_run.trajectory.u, axis=1)), rel=1e-3)
    assert m.min_clearance == () and m.t_end == 100.0 and m.n_rhs > m.n_steps > 10


def test_penetration_is_a_terminal_event_at_the_crossing():
    res = simulate(scenario([box(1.2)]), robot=PolarClosedForm(),
                   controller=PDWithRegions(walls=(1.2,)))
    ref = reference(None)
    t_star = brentq(lambda t: PolarClosedForm().fk(ref.sol(t)[:2])[1] - 1.2, 0.0, 20.0,
                    xtol=1e-13)
    assert res.status == "penetrated" and res.metrics.penetrated and not res.metrics.reached
    assert res.metrics.t_end == pytest.approx(t_star, abs=EVENT_TOL)
    assert res.trajectory.t[-1] == res.metrics.t_end
    assert abs(res.metrics.min_clearance[0]) < 1e-9


def test_min_clearance_is_refined_between_samples():
    """Disc beside the free path: the refined minimum matches a 1e-4 s brute-force scan."""
    center, radius = (2.6, 1.0), 0.2
    res = simulate(scenario([disc(center, radius)], dt_output=1.0), robot=PolarClosedForm(),
                   controller=PDWithRegions(discs=((center, radius),)))
    t = np.arange(0.0, 30.0, 1e-4)
    ref = reference(t, 30.0)
    xy = np.stack([ref.y[1] * np.cos(ref.y[0]), ref.y[1] * np.sin(ref.y[0])], axis=1)
    brute = np.min(np.linalg.norm(xy - center, axis=1)) - radius
    assert 0 < brute < 0.5
    assert res.metrics.min_clearance[0] == pytest.approx(brute, abs=CLEAR_TOL)
    assert res.metrics.min_clearance[0] < np.min(res.trajectory.clearance)  # coarse grid misses


def test_no_stop_on_penetration_runs_through():
    res = simulate(scenario([box(1.2)], stop_on_penetration=False), robot=PolarClosedForm(),
                   controller=PDWithRegions(walls=(1.2,)))
    assert res.status == "completed" and res.metrics.t_end == 100.0
    # the "obstacle" y < 1.2 holds the target: reached through it, and penetrated
    assert res.metrics.penetrated and res.metrics.reached and res.metrics.min_clearance[0] < -1


def test_stalled_when_resting_away_from_the_target():
    res = simulate(scenario(), robot=PolarClosedForm(),
                   controller=PDWithRegions(goal=(0.5, 2.5)))
    m = res.metrics
    assert m.stalled and not m.reached and m.final_error > 1.0 and m.final_speed < 1e-3


def test_seeded_start_noise_is_reproducible():
    s = scenario(start_noise=0.01, duration=1.0)
    def run(seed):
        return simulate(s, seed, robot=PolarClosedForm(), controller=PDWithRegions())
    a, b, c = run(3), run(3), run(4)
    assert a.equals(b) and not np.array_equal(a.q0, c.q0)
    assert np.array_equal(a.q0, np.array(START) + np.random.default_rng(3).normal(0, 0.01, 2))
    clean = simulate(scenario(duration=1.0), 3, robot=PolarClosedForm(),
                     controller=PDWithRegions())
    assert np.array_equal(clean.q0, START)


def test_result_pickles_and_serialises(free_run):
    again = pickle.loads(pickle.dumps(free_run))
    assert again.equals(free_run)
    data = json.loads(free_run.to_json(trajectory=True))
    for key in ("reached", "penetrated", "stalled"):
        assert isinstance(data[key], bool)
    for key in ("final_error", "time_to_target", "peak_effort"):
        assert isinstance(data[key], float)
    assert data["min_clearance"] is None and len(data["trajectory"]["t"]) == len(
        free_run.trajectory.t)
    assert "trajectory" not in json.loads(free_run.to_json())


def test_trajectory_can_be_dropped():
    res = simulate(scenario(duration=2.0), robot=PolarClosedForm(), controller=PDWithRegions(),
                   trajectory=False)
    assert res.trajectory is None and res.metrics.t_end == 2.0
