"""Closed-loop simulation of the true dynamics under a steering controller.

``ddq = robot.forward_dynamics(q, dq, u(q, dq))`` (MATH.md [1]-[3]) is integrated with
:func:`scipy.integrate.solve_ivp`. Default method DOP853 (explicit, order 8, adaptive): the
closed loops here are not stiff enough to justify an implicit method (polar arm at the target:
eigenvalues -0.1 ... -4.9 1/s over a 100 s horizon, i.e. a stiffness ratio ~50; the band brake
``C_qdot |dq_n|`` adds damping only inside the thin band), the band fields are only piecewise
smooth (ramps, cut lines), which implicit methods with their Jacobians handle worse, and at the
tight tolerances used for the paper's claims a high order takes the fewest steps. Any
``solve_ivp`` method can be chosen per scenario (``[sim] method``).

Events: entering an obstacle (``min_i q_n,i`` crosses 0 downward; terminal unless
``[sim] stop_on_penetration = false``) and the error crossing the target tolerance (not
terminal; gives the time to target).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from vpf_sym.scenario.schema import Scenario
from vpf_sym.sim.result import Metrics, SimResult, Trajectory

__all__ = ["simulate"]


def simulate(
    scenario: Scenario,
    seed: int = 0,
    *,
    trajectory: bool = True,
    robot: Any = None,
    controller: Any = None,
) -> SimResult:
    """Simulate ``scenario`` from its start to ``sim.duration`` and measure the outcome.

    A pure function: the result depends only on ``scenario`` and ``seed`` (and on the robot and
    controller, which are built from the scenario when not given), so it is the same on any
    worker process. The seed drives ``[sim] start_noise`` (Gaussian perturbation of ``q(0)``).

    Args:
        scenario: the problem (frozen, picklable).
        seed: seed of ``np.random.default_rng``.
        trajectory: keep the sampled trajectory (``dt_output`` grid) in the result.
        robot: a robot with ``forward_dynamics(q, dq, u)``, ``fk(q, frame)``; default
            ``vpf_sym.robots.load(scenario.robot, **robot_options)``.
        controller: a controller per the control contract (``__call__(q, dq)``,
            ``clearances(q)``, ``field_point(q)``); default
            ``vpf_sym.control.build_controller(scenario, robot)``.

    Returns:
        :class:`SimResult` with the metrics (and the trajectory if asked).
    """
    wall0 = time.perf_counter()
    if robot is None:
        from vpf_sym.scenario.check import load_robot

        robot = load_robot(scenario)
    if controller is None:
        from vpf_sym.control import build_controller

        controller = build_controller(scenario, robot)
    sim = scenario.sim
    nq = scenario.nq
    rng = np.random.default_rng(seed)
    q0 = np.array(scenario.start, dtype=float)
    if sim.start_noise > 0:
        q0 = q0 + rng.normal(0.0, sim.start_noise, nq)
    dq0 = np.zeros(nq) if scenario.start_velocity is None else np.array(scenario.start_velocity)
    error = _error_function(scenario, robot)
    n_obs = len(scenario.obstacles)
    clearances = _clearance_function(scenario, controller, q0)
    counter = [0]

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        counter[0] += 1
        q, dq = y[:nq], y[nq:]
        u = controller(q, dq)
        return np.concatenate([dq, robot.forward_dynamics(q, dq, u)])

    def enter_obstacle(_t: float, y: np.ndarray) -> float:
        return float(np.min(clearances(y[:nq])))

    def at_target(_t: float, y: np.ndarray) -> float:
        return error(y[:nq]) - sim.target_tolerance

    enter_obstacle.terminal = sim.stop_on_penetration  # type: ignore[attr-defined]
    enter_obstacle.direction = -1.0  # type: ignore[attr-defined]
    at_target.terminal = False  # type: ignore[attr-defined]
    events = [at_target] + ([enter_obstacle] if n_obs else [])

    sol = solve_ivp(
        rhs,
        (0.0, sim.duration),
        np.concatenate([q0, dq0]),
        method=sim.method,
        rtol=sim.rtol,
        atol=sim.atol,
        max_step=np.inf if sim.max_step is None else sim.max_step,
        events=events,
        dense_output=True,
    )
    t_end = float(sol.t[-1])
    hit = n_obs > 0 and sim.stop_on_penetration and len(sol.t_events[1]) > 0
    status = "penetrated" if hit else ("completed" if sol.status >= 0 else "failed")

    grid = np.arange(0.0, t_end, sim.dt_output)
    grid = np.append(grid, t_end) if grid[-1] < t_end else grid
    y_grid = sol.sol(grid).T if len(sol.t) > 1 else np.tile(sol.y[:, -1], (len(grid), 1))
    y_grid[-1] = sol.y[:, -1]  # the end state exactly as integrated
    q_grid, dq_grid = y_grid[:, :nq], y_grid[:, nq:]
    u_grid = np.array([controller(q, dq) for q, dq in zip(q_grid, dq_grid, strict=True)])
    err_grid = np.array([error(q) for q in q_grid])
    clear_grid = (
        np.array([clearances(q) for q in q_grid]) if n_obs else np.zeros((len(grid), 0))
    )

    min_clear = _min_clearances(sol, clearances, nq, n_obs, grid, clear_grid)
    u_steps = [controller(y[:nq], y[nq:]) for y in sol.y.T]
    peak = float(max(np.max(np.linalg.norm(u_grid, axis=1)),
                     max(np.linalg.norm(u) for u in u_steps)))
    penetrated = bool(hit or (n_obs > 0 and min(min_clear) < 0.0))
    final_error = float(err_grid[-1])
    reached = bool(final_error <= sim.target_tolerance)
    final_speed = float(np.linalg.norm(dq_grid[-1]))
    metrics = Metrics(
        reached=reached,
        final_error=final_error,
        time_to_target=_time_to_target(reached, sol.t_events[0], float(err_grid[0]),
                                       sim.target_tolerance),
        min_clearance=tuple(min_clear),
        obstacle_names=tuple(o.name or f"obstacle{i + 1}"
                             for i, o in enumerate(scenario.obstacles)),
        penetrated=penetrated,
        stalled=bool(not reached and not penetrated and final_speed < sim.stall_speed),
        peak_effort=peak,
        final_speed=final_speed,
        t_end=t_end,
        n_rhs=counter[0],
        n_steps=len(sol.t) - 1,
        wall_time=time.perf_counter() - wall0,
    )
    traj = None
    if trajectory:
        frame = scenario.frame
        gripper = np.array([robot.fk(q, frame) for q in q_grid])
        x = np.array([controller.field_point(q) for q in q_grid])
        traj = Trajectory(t=grid, q=q_grid, dq=dq_grid, u=u_grid, x=x, gripper=gripper,
                          clearance=clear_grid, error=err_grid)
    x_target = np.asarray(controller.field_point(np.array(scenario.target, dtype=float)),
                          dtype=float)
    return SimResult(scenario=scenario, seed=seed, q0=q0, x_target=x_target, metrics=metrics,
                     trajectory=traj,
                     status=status, message=str(sol.message))


def _error_function(scenario: Scenario, robot: Any):
    """Distance to the target: frame position [m] (task) or joint vector (joint)."""
    target = np.array(scenario.target, dtype=float)
    if scenario.space == "joint":
        return lambda q: float(np.linalg.norm(q - target))
    frame = scenario.frame
    x_target = np.asarray(robot.fk(target, frame), dtype=float)
    return lambda q: float(np.linalg.norm(np.asarray(robot.fk(q, frame)) - x_target))


def _time_to_target(reached: bool, crossings: np.ndarray, err0: float, tol: float):
    """Last time the error crossed into the tolerance (0 if it started inside and stayed)."""
    if not reached:
        return None
    if len(crossings) == 0:
        return 0.0 if err0 <= tol else None
    return float(crossings[-1])


def _clearance_function(scenario: Scenario, controller: Any, q0: np.ndarray):
    """``q -> (n_obstacles,)`` signed distances of the field point to every obstacle region.

    The controller's own ``clearances`` when it covers every obstacle; otherwise (the free
    mode steers around nothing, so its controller has no obstacles) the scenario's regions.
    """
    n_obs = len(scenario.obstacles)
    if n_obs == 0 or len(controller.clearances(q0)) == n_obs:
        return controller.clearances
    from vpf_sym.control.obstacles import region_from_obstacle

    regions = [region_from_obstacle(o, scenario.field_dim) for o in scenario.obstacles]

    def clearances(q: np.ndarray) -> np.ndarray:
        x = np.asarray(controller.field_point(q), dtype=float)[None]
        return np.array([float(r.signed_distance(x)[0]) for r in regions])

    return clearances


def _min_clearances(sol, clearances, nq: int, n_obs: int, grid: np.ndarray,
                    clear_grid: np.ndarray) -> list[float]:
    """Per-obstacle minimum clearance: sampled on the grid and the integrator's steps, then
    refined by a bounded scalar minimisation of the dense output around the sampled minimum."""
    if n_obs == 0:
        return []
    times = np.concatenate([grid, sol.t])
    clear_steps = np.array([clearances(y[:nq]) for y in sol.y.T])
    values = np.concatenate([clear_grid, clear_steps])
    order = np.argsort(times, kind="stable")
    times, values = times[order], values[order]
    out = []
    for j in range(n_obs):
        k = int(np.argmin(values[:, j]))
        best = float(values[k, j])
        lo, hi = times[max(k - 1, 0)], times[min(k + 1, len(times) - 1)]
        if hi > lo and sol.sol is not None:
            res = minimize_scalar(
                lambda s, j=j: float(clearances(sol.sol(s)[:nq])[j]),
                bounds=(lo, hi), method="bounded", options={"xatol": 1e-6 * max(hi - lo, 1e-9)},
            )
            best = min(best, float(res.fun))
        out.append(best)
    return out
