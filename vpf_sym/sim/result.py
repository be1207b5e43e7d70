"""Results of one closed-loop simulation: metrics, trajectory, JSON export."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from vpf_sym.scenario.schema import Scenario

__all__ = ["Metrics", "SimResult", "Trajectory"]


@dataclass(frozen=True)
class Metrics:
    """Outcome of a simulation (MATH.md §3 non-interference, §4 invariance, §6 convergence).

    Attributes:
        reached: ``final_error <= sim.target_tolerance`` at the end (a free path may reach
            the target through an obstacle: see ``penetrated``).
        final_error: task scenarios: distance [m] of the frame (gripper) to its position at
            the target; joint scenarios: ``|q(T) - q_d|`` [joint units].
        time_to_target: first time [s] after which the error stays within the tolerance
            (None if not reached).
        min_clearance: per obstacle, the minimum of the signed distance ``q_n`` of the field
            point to the obstacle over the run (< 0: penetrated) [field units].
        obstacle_names: the obstacles' names (or ``obstacle<i>``), same order.
        penetrated: the field point entered an obstacle (``q_n < 0``).
        stalled: not reached, not penetrated, and ``|dq(T)| < sim.stall_speed``: the motion
            rests at a local equilibrium away from the target.
        peak_effort: ``max_t |u(t)|``, Euclidean norm of the generalised force [N m, N mixed].
        final_speed: ``|dq(T)|``.
        t_end: time the integration ended [s] (< duration if a terminal event fired).
        n_rhs: number of right-hand side evaluations; n_steps: accepted integrator steps.
        wall_time: seconds spent (excluded from equality: results compare equal across runs).
    """

    reached: bool
    final_error: float
    time_to_target: float | None
    min_clearance: tuple[float, ...]
    obstacle_names: tuple[str, ...]
    penetrated: bool
    stalled: bool
    peak_effort: float
    final_speed: float
    t_end: float
    n_rhs: int
    n_steps: int
    wall_time: float = field(default=0.0, compare=False)

    @property
    def min_clearance_overall(self) -> float | None:
        """Smallest clearance over all obstacles (None without obstacles)."""
        return min(self.min_clearance) if self.min_clearance else None

    def to_dict(self) -> dict:
        """JSON-ready dict; ``min_clearance`` is the overall minimum, per obstacle apart."""
        d = asdict(self)
        d["min_clearance"] = self.min_clearance_overall
        d["min_clearance_per_obstacle"] = dict(
            zip(self.obstacle_names, self.min_clearance, strict=True)
        )
        del d["obstacle_names"]
        return {k: _finite_or_none(v) for k, v in d.items()}


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Sampled trajectory on the output grid (``K`` samples).

    Attributes:
        t: (K,) times [s]. q, dq, u: (K, nq) positions, velocities, generalised forces.
        x: (K, dim) field point (task: frame position, first ``dim`` coordinates; joint: q).
        gripper: (K, 3) world position of the frame [m].
        clearance: (K, n_obstacles) signed distance of the field point to each obstacle.
        error: (K,) distance to the target (as ``Metrics.final_error``).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    u: np.ndarray
    x: np.ndarray
    gripper: np.ndarray
    clearance: np.ndarray
    error: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready dict of lists."""
        return {k: np.asarray(v).tolist() for k, v in self.__dict__.items()}

    def equals(self, other: Trajectory) -> bool:
        """Bitwise equality of every array."""
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in self.__dict__)


@dataclass(frozen=True, eq=False)
class SimResult:
    """Everything one ``simulate(scenario, seed)`` call produced.

    Attributes:
        scenario: the simulated scenario. seed: the seed used.
        q0: (nq,) start actually used (``start`` plus seeded noise, if any).
        x_target: (dim,) field point of the target (task: frame position; joint: q_d).
        metrics: :class:`Metrics`. trajectory: :class:`Trajectory` or None.
        status: "completed", "penetrated" (terminal event) or "failed" (integrator error).
        message: the integrator's message.
    """

    scenario: Scenario
    seed: int
    q0: np.ndarray
    x_target: np.ndarray
    metrics: Metrics
    trajectory: Trajectory | None
    status: str
    message: str

    def equals(self, other: SimResult) -> bool:
        """Same scenario, seed, metrics (wall time aside) and trajectory, bit for bit."""
        same_traj = (self.trajectory is None and other.trajectory is None) or (
            self.trajectory is not None
            and other.trajectory is not None
            and self.trajectory.equals(other.trajectory)
        )
        return (
            self.scenario == other.scenario
            and self.seed == other.seed
            and np.array_equal(self.q0, other.q0)
            and np.array_equal(self.x_target, other.x_target)
            and self.metrics == other.metrics
            and self.status == other.status
            and same_traj
        )

    def to_dict(self, *, trajectory: bool = False) -> dict:
        """JSON-ready dict: scenario name, seed, status, the metrics at top level, and the
        trajectory if asked and available."""
        out: dict = {
            "scenario": self.scenario.name,
            "seed": self.seed,
            "status": self.status,
            "message": self.message,
            **self.metrics.to_dict(),
            "q0": self.q0.tolist(),
            "x_target": self.x_target.tolist(),
        }
        if trajectory and self.trajectory is not None:
            out["trajectory"] = self.trajectory.to_dict()
        return out

    def to_json(self, *, trajectory: bool = False, indent: int | None = 2) -> str:
        """JSON text of :meth:`to_dict` (non-finite numbers become null)."""
        return json.dumps(self.to_dict(trajectory=trajectory), indent=indent)


def _finite_or_none(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (list, tuple)):
        return [_finite_or_none(x) for x in v]
    if isinstance(v, dict):
        return {k: _finite_or_none(x) for k, x in v.items()}
    return v
