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
            (``center``, ``semi_axes``) or "polygon" (2-D ``vertices``, either orientation).
        xi_r, xi_n: overrides of the LAC points on Gamma (MATH.md §6-§7; None = automatic).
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
    xi_r: tuple[float, ...] | None = None
    xi_n: tuple[float, ...] | None = None
    name: str = ""

    @property
    def dim(self) -> int:
        """Dimension of the space the obstacle lives in (length of its vectors)."""
        for vec in (self.lower, self.center):
            if vec is not None:
                return len(vec)
        if self.vertices:
            return len(self.vertices[0])
        raise ValueError(f"obstacle {self.name or self.shape!r} has no geometry")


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
        circulation: sense of the blind LAC's circulation, "ccw" or "cw" (2-D: counter-clockwise
            or clockwise seen from +z; N-D: along the controller's circulation plane).
        fields: band fields of boxes and ellipsoids in 3-D and N-D field spaces (MATH.md §7):
            "harmonic" (default: ``V1n``, ``V2n`` harmonic in the band, solved by boundary
            elements; in N >= 4 not built yet, so these shapes fall back to "distance" with a
            warning) or "distance" (``Q_n = e_n``, linear ramps: cheap, not harmonic). 2-D
            fields and balls are harmonic either way.
    """

    mode: str = "vpf"
    gains: str | tuple[tuple[str, float], ...] = "default"
    clamp: bool = False
    lac: str = "projected"
    circulation: str = "ccw"
    fields: str = "harmonic"

    def gains_dict(self) -> dict[str, float] | None:
        """Explicit gains as a dict, or None when ``gains`` names a policy."""
        return None if isinstance(self.gains, str) else dict(self.gains)


@dataclass(frozen=True)
class Sim:
    """Integration and metric settings.

    Attributes:
        duration: simulated time [s].
        dt_output: step of the recorded trajectory [s].
        rtol, atol: integrator tolerances (``scipy.integrate.solve_ivp``).
        method: ``solve_ivp`` method name ("DOP853", "RK45", "LSODA", "Radau", ...).
        max_step: largest integrator step [s]; None = unbounded.
        target_tolerance: final error below which the target counts as reached (task space:
            gripper distance [m]; joint space: ``|q - q_d|``).
        stall_speed: joint speed ``|dq|`` below which a motion that has not reached the
            target counts as stalled at a local equilibrium.
        start_noise: standard deviation of a Gaussian perturbation of ``q(0)`` drawn from the
            simulation seed (0 = none).
        stop_on_penetration: end the run when the field point enters an obstacle.
    """

    duration: float = 100.0
    dt_output: float = 0.05
    rtol: float = 1e-8
    atol: float = 1e-10
    method: str = "DOP853"
    max_step: float | None = None
    target_tolerance: float = 0.05
    stall_speed: float = 1e-3
    start_noise: float = 0.0
    stop_on_penetration: bool = True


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
    dim: int | None = None
    name: str = ""

    @property
    def nq(self) -> int:
        """Number of joint coordinates (length of ``start``)."""
        return len(self.start)

    @property
    def field_dim(self) -> int:
        """Dimension of the space the fields live in.

        Joint space: ``nq``. Task space: ``dim`` if given, else the obstacles' dimension,
        else 3 (the frame position).
        """
        if self.space == "joint":
            return self.nq
        if self.dim is not None:
            return self.dim
        if self.obstacles:
            return self.obstacles[0].dim
        return 3

    def to_dict(self) -> dict:
        """Plain-dict form (the TOML layout; None entries dropped). Inverse of ``from_dict``."""
        from vpf_sym.scenario.load import scenario_to_dict

        return scenario_to_dict(self)

    @classmethod
    def from_dict(cls, data: dict, *, where: str = "scenario") -> Scenario:
        """Build and strictly validate a scenario from its TOML-layout dict.

        Raises:
            ScenarioError: unknown key, wrong type or length, out-of-range value.
        """
        from vpf_sym.scenario.load import scenario_from_dict

        return scenario_from_dict(data, where=where)
