"""Random joint states inside a robot's limits (tests, benchmarks, sampling-based bounds)."""

from __future__ import annotations

import numpy as np

from vpf_sym.robots.robot import Robot

__all__ = ["random_states"]


def random_states(
    robot: Robot, n: int, rng: np.random.Generator | int | None = None, speed: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random states: ``q`` uniform in the position limits, ``dq ~ N(0, speed^2)``.

    Infinite limits (continuous joints, unlimited prismatic ones) are clipped to [-pi, pi].

    Args:
        robot: the robot.
        n: number of states.
        rng: a numpy Generator or a seed.
        speed: standard deviation of every joint velocity [rad/s or m/s].

    Returns:
        ``(q, dq)``, each (n, nq).
    """
    rng = np.random.default_rng(rng)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return rng.uniform(lo, hi, (n, robot.nq)), speed * rng.standard_normal((n, robot.nq))
