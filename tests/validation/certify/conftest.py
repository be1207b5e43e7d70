"""Shared ur5-ball setup for the ur5 certificate tests: the scenario, its robot and obstacle,
the certifier's conditions (built once per session), and fresh band states drawn independently
of the certifier's cube-face parametrisation."""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify.conditions import build_conditions
from vpf_sym.control.bands import band_params
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot


@pytest.fixture(scope="session")
def ur5_conditions():
    """``(scenario, robot, obstacle, conditions, cell)`` of ur5-ball (one cell: the ball)."""
    sc = load_scenario("ur5-ball")
    robot = load_robot(sc)
    o = sc.obstacles[0]
    oc = build_conditions(sc, robot, o, sc.certify.max_speed)
    (cell,) = oc.cells
    return sc, robot, o, oc, cell


def _inner_band_states(o, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniform in direction with radius uniform in ``[R, R + delta_d]`` (the inner
    band of the ball obstacle ``o``): positions ``q`` (n, 6) and unit outward normals ``u``."""
    _, delta_d = band_params(o)
    u = rng.normal(size=(n, 6))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    q = np.asarray(o.center, float) + (o.radius + delta_d * rng.random(n))[:, None] * u
    return q, u


@pytest.fixture(scope="session")
def inner_band_states():
    """The function ``(obstacle, rng, n) -> (q (n, 6), u (n, 6))`` of fresh inner-band states."""
    return _inner_band_states
