"""Checks of a scenario against its robot and its geometry.

Lengths against the robot (``start``, ``target``, ``start_velocity``, PD gain vectors vs
``nq``), a planar field for a planar robot, and the geometry of MATH.md §3 (non-interference:
``q(0)`` and ``q_d`` outside every closed band, bands pairwise disjoint). The geometric test is
the control layer's ``vpf_sym.control.check_scene(scenario, robot)``.
"""

from __future__ import annotations

from typing import Any

from vpf_sym.exceptions import ScenarioError
from vpf_sym.scenario.schema import Scenario

__all__ = ["check_scenario", "load_robot"]


def load_robot(scenario: Scenario) -> Any:
    """The scenario's robot: ``vpf_sym.robots.load(scenario.robot, **robot_options)``."""
    from vpf_sym.robots import load

    options: dict[str, float] = dict(scenario.robot_options)
    return load(scenario.robot, None, **options)


def check_scenario(scenario: Scenario, robot: Any = None, *, where: str | None = None,
                   geometry: bool = True) -> Any:
    """Check ``scenario`` against its robot (loaded if not given) and geometry.

    Args:
        scenario: a schema-valid scenario.
        robot: the loaded robot, or None to load it.
        where: file or label for the messages.
        geometry: also run the geometric checks (start/target clear of the bands, disjoint
            bands).

    Returns:
        The robot (so callers need not load it twice).

    Raises:
        ScenarioError: a length disagrees with ``nq``, or the scene is geometrically invalid
            (the control layer's error, prefixed with ``where``).
    """
    where = where or (f"scenario '{scenario.name}'" if scenario.name else "scenario")
    if robot is None:
        robot = load_robot(scenario)
    nq = int(robot.nq)
    if scenario.nq != nq:
        raise ScenarioError(f"'start' has {scenario.nq} entries but robot '{scenario.robot}' "
                            f"has nq = {nq} joint coordinates", where)
    for key in ("kp", "kd"):
        gain = getattr(scenario.pd, key)
        if isinstance(gain, tuple) and len(gain) != nq:
            raise ScenarioError(f"[pd] '{key}' has {len(gain)} entries, robot has nq = {nq}",
                                where)
    if geometry and scenario.obstacles:
        _check_geometry(scenario, robot, where)
    return robot


def _check_geometry(scenario: Scenario, robot: Any, where: str) -> None:
    from vpf_sym.control import check_scene
    from vpf_sym.exceptions import VpfError

    try:
        check_scene(scenario, robot)
    except VpfError as e:
        raise ScenarioError(str(e), where) from e
