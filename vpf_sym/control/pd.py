"""Global controller ``u_g = -Kp (q - q_d) - Kd dq (+ g(q))`` (MATH.md [2])."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpf_sym._validate import as_vector
from vpf_sym.exceptions import InputError

__all__ = ["PDController"]


def _gain(name: str, value, n: int) -> np.ndarray:
    if isinstance(value, int | float):
        arr = np.full(n, float(value))
    else:
        arr = as_vector(name, value, n)
    if not np.all(arr > 0):
        raise InputError(f"{name} must be > 0 (K must be positive definite), got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class PDController:
    """Diagonal PD toward ``target`` (nq,) with gains ``kp``, ``kd`` (nq,) [N m/rad, N m s/rad].

    ``gravity`` is the robot whose ``g(q)`` is added when gravity is compensated, else None.
    """

    target: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    robot: object | None = None

    @staticmethod
    def from_scenario(scenario, robot) -> PDController:
        n = robot.nq
        target = as_vector("target", scenario.target, n)
        kp = _gain("pd.kp", scenario.pd.kp, n)
        kd = _gain("pd.kd", scenario.pd.kd, n)
        return PDController(target, kp, kd, robot if scenario.pd.gravity_compensation else None)

    def __call__(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``u_g`` (nq,) at ``q``, ``dq`` (nq,)."""
        u = -self.kp * (q - self.target) - self.kd * dq
        if self.robot is not None:
            u = u + self.robot.g(q)  # type: ignore[attr-defined]
        return u
