"""The a-posteriori check of the declared speeds: simulate the certified closed loop (private).

The declared velocity set of [8a], [8b] is an assumption (MATH.md §4: "verified a posteriori");
:func:`speed_check` simulates the scenario with the checked gains and measures the largest
field speed in each band. The simulation runs :func:`vpf_sym.sim.simulate` with the
controller's compiled CasADi SX twin (:func:`~vpf_sym.control.symbolic.build_symbolic_controller`,
the same law to rounding, ~40 us per call against ~0.4 ms for the Python law inside a band;
paper-fig7: 3 s instead of 9 s), checked against the Python controller at up to
``N_TWIN_CHECK`` states of the simulated band passage; where the twin is missing (4-D tables)
or disagrees, the Python controller runs instead. An estimate, not a rigorous bound: the
certificate says which controller ran (``speed_check["controller"]``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vpf_sym.exceptions import CertificationError

__all__ = ["speed_check"]

def speed_check(scenario, robot, cert, ocs) -> dict:
    """Simulate with the checked gains (``cert``); the largest field speed seen in each band of
    ``ocs`` (name -> ObstacleConditions), and which controller ran the simulation."""
    from vpf_sym.sim import simulate

    if scenario.steering.gains_dict() is None:
        sim_sc = dataclasses.replace(
            scenario, steering=dataclasses.replace(scenario.steering, gains="certified"))
        from vpf_sym.certify.certify import _CACHE

        _CACHE[(sim_sc, None, 0.1, 60.0, True)] = cert  # what the controller will ask for
    else:
        sim_sc = scenario
    ctrl = _fast_controller(sim_sc, robot)
    res = simulate(sim_sc, seed=0, trajectory=True, robot=robot, controller=ctrl)
    tr = res.trajectory
    if tr is None:  # pragma: no cover - asked for above
        raise CertificationError("the simulation returned no trajectory")
    near = np.any(tr.clearance < np.array([oc.rho + oc.delta for oc in ocs.values()]), axis=1)
    used = "CasADi SX twin" if isinstance(ctrl, _TwinController) else "Python controller"
    if not _twin_agrees(ctrl, tr.q[near], tr.dq[near]):  # pragma: no cover - twin tested
        used = "Python controller (the twin disagreed)"
        res = simulate(sim_sc, seed=0, trajectory=True, robot=robot)
        tr = res.trajectory
        if tr is None:
            raise CertificationError("the simulation returned no trajectory")
    seen, ok = {}, True
    for i, (name, oc) in enumerate(ocs.items()):
        band = tr.clearance[:, i] < oc.rho + oc.delta
        speeds = [0.0]
        for q, dq in zip(tr.q[band], tr.dq[band], strict=True):
            J = np.eye(q.size) if scenario.space == "joint" else robot.jacobian(
                q, scenario.frame)[: scenario.field_dim]
            speeds.append(float(np.linalg.norm(J @ dq)))
        seen[name] = max(speeds)
        ok &= seen[name] <= oc.v_bar
    return {"max_speed_seen": seen, "ok": bool(ok), "penetrated": bool(res.metrics.penetrated),
            "reached": bool(res.metrics.reached), "sampled_every": float(scenario.sim.dt_output),
            "controller": used}


# Largest |u_twin - u| / (1 + |u|) accepted at the check states: the twin reproduces the
# controller to rounding (~1e-15, tests/validation/export); anything larger means it differs.
TWIN_RTOL = 1e-9
N_TWIN_CHECK = 64  # band states at which the twin is compared with the controller


class _TwinController:
    """The closed loop of ``ctrl`` with ``u`` from its compiled CasADi SX twin
    (:func:`~vpf_sym.control.symbolic.build_symbolic_controller`, the same formulas), and
    everything else (clearances, field point) from ``ctrl``: the speed check is a simulation
    (an estimate, not a rigorous bound), and the twin costs ~40 us per call where the Python
    law costs ~0.4 ms inside a band."""

    def __init__(self, ctrl, fn):
        self._ctrl, self._fn = ctrl, fn

    def __call__(self, q, dq) -> np.ndarray:
        return np.asarray(self._fn(q, dq), dtype=float).ravel()

    def __getattr__(self, name):
        return getattr(self._ctrl, name)


def _fast_controller(scenario, robot):
    """The controller the speed-check simulation uses: :class:`_TwinController` when the SX
    twin exists, else the Python controller itself (checked afterwards, :func:`_twin_agrees`)."""
    from vpf_sym.control import build_controller
    from vpf_sym.control._sx_fields import SymbolicUnsupportedError
    from vpf_sym.control.symbolic import build_symbolic_controller

    ctrl = build_controller(scenario, robot)
    try:
        return _TwinController(ctrl, build_symbolic_controller(ctrl))
    except SymbolicUnsupportedError:
        return ctrl


def _twin_agrees(ctrl, q: np.ndarray, dq: np.ndarray) -> bool:
    """The twin reproduces the Python law at up to ``N_TWIN_CHECK`` states ``(q, dq)`` (k, nq)
    of the simulated trajectory (``TWIN_RTOL``); trivially true for the Python controller."""
    if not isinstance(ctrl, _TwinController):
        return True
    idx = np.unique(np.linspace(0, len(q) - 1, min(N_TWIN_CHECK, len(q))).astype(int))
    for i in idx:
        u = ctrl._ctrl(q[i], dq[i])
        if not np.linalg.norm(ctrl(q[i], dq[i]) - u) <= TWIN_RTOL * (1.0 + np.linalg.norm(u)):
            return False
    return True
