"""Scenario dataclasses: the frozen, picklable description of one navigation problem.

A scenario is everything a simulation needs: robot, field space, start and target, PD gains,
steering mode and gains, obstacles with their bands, simulation and certification settings.
``simulate(scenario, seed)`` is a pure function of it. Parsing and strict validation of TOML
files live in :mod:`vpf_sym.scenario.load`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

Space = Literal["task", "joint"]
Shape = Literal["box", "ball", "ellipsoid", "polygon"]


@dataclass(frozen=True)
class Obstacle:
    """One obstacle region ``A`` with its steering band ``A_delta`` (MATH.md §3).

    Attributes:
        shape: "box" (``lower``, ``upper``), "ball" (``center``, ``radius``), "ellipsoid"
            (``center``, ``semi_axes``) or "polygon" (2-D ``vertices``, counter-clockwise).
        band: width ``delta`` of ``A_delta`` [field-space units], > 0.
        inner: width ``delta_d`` of the full-strength sub-band ``A_delta_d``; None = default
            fraction of ``band`` chosen by the controller.
        name: label used in messages and metrics.
    """

    shape: Shape
    band: float
    lower: tuple[float, ...] | None = None
    upper: tuple[float, ...] | None = None
    center: tuple[float, ...] | None = None
    radius: float | None = None
    semi_axes: tuple[float, ...] | None = None
    vertices: tuple[tuple[float, ...], ...] | None = None
    inner: float | None = None
    name: str = ""


@dataclass(frozen=True)
class PD:
    """Global PD controller ``u_g = -Kp (q - q_d) - Kd dq (+ g(q))`` (MATH.md [2])."""

    kp: float | tuple[float, ...] = 0.5
    kd: float | tuple[float, ...] = 5.0
    gravity_compensation: bool = False


@dataclass(frozen=True)
class Steering:
    """Steering mode and gains.

    Attributes:
        mode: "vpf" | "spf" | "blind" | "free" (peers later: "apf", "cbf", "ds").
        gains: "certified", "default", or a mapping of explicit gain values
            (``alpha1``, ``c_qdot``, ``alpha2``, ...), stored as a tuple of pairs.
        clamp: enable clamping over Gamma_0 (MATH.md [9]).
        lac: N-D LAC construction ("projected" or "skew"); 2-D uses the flow-line mixed problem.
    """

    mode: str = "vpf"
    gains: str | tuple[tuple[str, float], ...] = "default"
    clamp: bool = False
    lac: str = "projected"


@dataclass(frozen=True)
class Sim:
    """Integration settings: duration [s], output step [s], tolerances, target tolerance."""

    duration: float = 100.0
    dt_output: float = 0.05
    rtol: float = 1e-8
    atol: float = 1e-10
    target_tolerance: float = 0.05


@dataclass(frozen=True)
class Certify:
    """Declared sets for certification (MATH.md [8a], [8b]): speed bounds are assumptions."""

    max_speed: float | None = None
    max_normal_speed: float | None = None
    margin: float = 0.1


@dataclass(frozen=True)
class Scenario:
    """One navigation problem. ``start``/``target`` are joint vectors ``(nq,)``.

    ``space`` says where obstacles live: "task" (positions of ``frame``; the first ``dim``
    coordinates, 2 for planar arms) or "joint" (regions in q).
    """

    robot: str
    start: tuple[float, ...]
    target: tuple[float, ...]
    space: Space = "task"
    frame: str | None = None
    start_velocity: tuple[float, ...] | None = None
    robot_options: tuple[tuple[str, float], ...] = ()
    pd: PD = field(default_factory=PD)
    steering: Steering = field(default_factory=Steering)
    obstacles: tuple[Obstacle, ...] = ()
    sim: Sim = field(default_factory=Sim)
    certify: Certify = field(default_factory=Certify)
    name: str = ""
