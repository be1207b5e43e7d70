"""Steering fields sampled on a picture plane (data for ``vpf plot-field``).

For a 2-D task space (the polar arm) the plane is the x-y plane itself; for N-D fields it is
the plane through the start and the target of :func:`vpf_sym.sim.plane.slice_plane`, and the
vectors shown are the in-plane components. All vectors are evaluated **at rest** (``dq = 0``),
where ``u_l`` is the PPC's static part plus the LAC and ``u = u_g + u_l``:

- ``v1n``: ``V_1n`` of the obstacle whose band holds the point (NaN outside every band);
- ``steer``: the field-space steering force ``F = sum_i F_i(x, 0)`` (MATH.md [18]:
  ``u_l = J^T F``), NaN inside obstacles;
- ``total``: the rest acceleration under the whole control, the quasi-static drift of MATH.md
  §1 with the steering added: joint space ``ddq = D^-1 (u(q, 0) - g)``; task space
  ``ddx = J D^-1 (u(q, 0) - g)`` (``dJ/dt dq = 0`` at rest), with ``q`` from Newton inverse
  kinematics seeded along the raster when ``J`` is square (``nq == dim``); otherwise None.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from vpf_sym.scenario.schema import Scenario
from vpf_sym.sim.plane import Plane, slice_plane

__all__ = ["FieldSlice", "field_slice"]

_IK_TOL = 1e-10  # [m] residual of the inverse kinematics
_IK_ITERS = 30


@dataclass(frozen=True, eq=False)
class FieldSlice:
    """Fields on a plane grid: ``s`` (nx,), ``t`` (ny,), arrays (ny, nx[, 2])."""

    scenario: Scenario
    plane: Plane
    s: np.ndarray
    t: np.ndarray
    v1n: np.ndarray
    steer: np.ndarray
    total: np.ndarray | None
    total_label: str
    start: np.ndarray
    target: np.ndarray


def field_slice(scenario: Scenario, robot: Any = None, controller: Any = None, *,
                n: int = 81, extent=None) -> FieldSlice:
    """Sample ``V_1n``, ``u_l`` and ``u`` on an ``n x n`` grid of the picture plane.

    Args:
        scenario: the scene. robot, controller: built from it when not given.
        n: grid points per side.
        extent: (smin, smax, tmin, tmax) in plane coordinates; default: the start, target and
            obstacles with a margin.
    """
    from vpf_sym.control.obstacles import region_from_obstacle
    from vpf_sym.plots._draw import extent_of

    if robot is None:
        from vpf_sym.scenario.check import load_robot

        robot = load_robot(scenario)
    if controller is None:
        from vpf_sym.control import build_controller

        controller = build_controller(scenario, robot)
    q0 = np.array(scenario.start, dtype=float)
    qd = np.array(scenario.target, dtype=float)
    x0 = np.asarray(controller.field_point(q0), dtype=float)
    xd = np.asarray(controller.field_point(qd), dtype=float)
    plane = slice_plane(x0, xd, scenario.obstacles)
    st0, std = plane.to_plane(x0)[0], plane.to_plane(xd)[0]
    if extent is None:
        extent = extent_of([np.array([st0, std])], scenario, plane, margin=0.15)
    s = np.linspace(extent[0], extent[1], n)
    t = np.linspace(extent[2], extent[3], n)
    S, T = np.meshgrid(s, t)
    x = plane.to_field(np.stack([S.ravel(), T.ravel()], axis=1))
    dim = x.shape[1]
    v0 = np.zeros(dim)
    v1n = np.full(len(x), np.nan)
    force = np.zeros((len(x), dim))
    for steer in controller.steering:
        inside = np.asarray(steer.field.in_band(x), dtype=bool)
        if np.any(inside):
            v1n[inside] = np.fmax(v1n[inside], steer.field.V1n(x[inside]))
        force += np.asarray(steer.force(x, v0), dtype=float)
    total, label = None, ""
    if scenario.space == "joint":
        total = np.array([_rest_acceleration(robot, controller, q) for q in x])
        label = r"rest acceleration $\ddot q = D^{-1}(u - g)$, $u = u_g + u_l$ (in-plane part)"
    elif robot.nq == dim:
        total = _task_acceleration(robot, controller, scenario, x, q0)
        label = r"rest acceleration $\ddot x = J D^{-1}(u - g)$, $u = u_g + u_l$"
    inside = np.zeros(len(x), dtype=bool)
    for obs in scenario.obstacles:
        inside |= region_from_obstacle(obs, dim).signed_distance(x) < 0
    force[inside] = np.nan  # no field inside A: nothing to draw there
    if total is not None:
        total[inside] = np.nan
    shape = S.shape
    return FieldSlice(
        scenario=scenario, plane=plane, s=s, t=t, v1n=v1n.reshape(shape),
        steer=plane.project(force).reshape(*shape, 2),
        total=None if total is None else plane.project(total).reshape(*shape, 2),
        total_label=label, start=st0, target=std,
    )


def _rest_acceleration(robot, controller, q) -> np.ndarray:
    """``D^-1 (u(q, 0) - g(q))`` (nq,): the forward dynamics at rest."""
    dq = np.zeros_like(q)
    return np.asarray(robot.forward_dynamics(q, dq, controller(q, dq)), dtype=float)


def _task_acceleration(robot, controller, scenario, x, q_seed) -> np.ndarray:
    """``J D^-1 (u(q, 0) - g)`` at task points x (m, dim); NaN where the IK fails or J is
    singular."""
    dim = x.shape[1]
    frame = scenario.frame
    out = np.full((len(x), dim), np.nan)
    q = q_seed.copy()
    for k, xk in enumerate(x):
        q_try = q.copy()
        for _ in range(_IK_ITERS):
            r = xk - np.asarray(robot.fk(q_try, frame))[:dim]
            if np.linalg.norm(r) < _IK_TOL:
                break
            J = np.asarray(robot.jacobian(q_try, frame))[:dim]
            q_try = q_try + np.linalg.lstsq(J, r, rcond=None)[0]
        J = np.asarray(robot.jacobian(q_try, frame))[:dim]
        if np.linalg.norm(xk - np.asarray(robot.fk(q_try, frame))[:dim]) > 1e3 * _IK_TOL or \
                np.linalg.cond(J) > 1e8:
            continue
        q = q_try
        out[k] = J @ _rest_acceleration(robot, controller, q)
    return out
