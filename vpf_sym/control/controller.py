"""The navigation control ``u = u_g + sum_i u_l,i`` and the modes registry.

``build_controller(scenario, robot)`` validates the scene, builds (or fetches from the cache)
each obstacle's band field, the gains, and for "vpf" the partition of Gamma and the LAC.
``MODES`` maps a mode name to a builder ``(scenario, robot) -> Controller``; peer methods plug
in as one more entry behind the same interface.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vpf_sym._validate import as_vector
from vpf_sym.control import partition as _part
from vpf_sym.control.bands import FIELD_CACHE, band_field
from vpf_sym.control.check import check_scene, field_point
from vpf_sym.control.fields import NdLac, RadialBandField, blind_direction
from vpf_sym.control.gains import (
    _Dyn,
    default_gains,
    explicit_gains,
    gains_from_certificate,
    refine_alpha2,
)
from vpf_sym.control.obstacles import region_from_obstacle
from vpf_sym.control.pd import PDController
from vpf_sym.control.steering import ObstacleSteering
from vpf_sym.exceptions import ScenarioError

__all__ = ["MODES", "Controller", "build_controller", "register_mode"]


@dataclass(frozen=True)
class Controller:
    """``u(q, dq) = u_g + sum_i u_l,i`` (nq,) [generalised forces]. Picklable."""

    mode: str
    pd: PDController
    steering: tuple[ObstacleSteering, ...]
    robot: object
    space: str
    dim: int
    frame: str | None = None
    regions: tuple = ()  # obstacle regions A (one per scenario obstacle), also in "free" mode

    @property
    def gains(self) -> dict:
        """Gains in use, per obstacle name."""
        return {(s.obstacle.name or s.obstacle.shape): dict(s.gains)  # type: ignore[attr-defined]
                for s in self.steering}

    def field_point(self, q) -> np.ndarray:
        """Field point (dim,): ``fk(q)[:dim]`` (task) or ``q`` (joint)."""
        q = np.asarray(q, dtype=float)
        if self.space == "joint":
            return q
        return self.robot.fk(q, self.frame)[: self.dim]  # type: ignore[attr-defined]

    def clearances(self, q) -> np.ndarray:
        """Signed distance of the field point to each obstacle region ``A`` (n_obstacles,)."""
        x = self.field_point(q)[None]
        regions = self.regions or tuple(s.field.region for s in self.steering)
        return np.array([r.signed_distance(x)[0] for r in regions], dtype=float)

    def drift(self, q, dq, J=None):
        """Callable returning ``(f_x (dim,), Lambda^-1 (dim, dim))`` at ``(q, dq)``, computed on
        first call (MATH.md [3], [18]: the field acceleration without steering; the pointwise
        ``alpha1'`` needs it inside a band only). ``J``: the field Jacobian, if known."""
        memo: list = []

        def get():
            if not memo:
                dyn = _Dyn(self.robot, self.pd, self.space, self.dim, self.frame)
                memo.extend(dyn.terms(q, dq, J)[:2])
            return memo[0], memo[1]
        return get

    def local(self, q, dq) -> np.ndarray:
        """``sum_i u_l,i`` (nq,)."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        u = np.zeros(len(q))
        if not self.steering:
            return u
        if self.space == "joint":
            drift = self.drift(q, dq)
            for s in self.steering:
                u += s.force(q, dq, drift)[0]
            return u
        x = self.robot.fk(q, self.frame)[: self.dim]  # type: ignore[attr-defined]
        J = self.robot.jacobian(q, self.frame)[: self.dim]  # type: ignore[attr-defined]
        v = J @ dq
        drift = self.drift(q, dq, J)
        F = np.zeros(self.dim)
        for s in self.steering:
            F += s.force(x, v, drift)[0]
        return J.T @ F

    def __call__(self, q, dq) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        return self.pd(q, dq) + self.local(q, dq)


MODES: dict[str, Callable[..., Controller]] = {}


def register_mode(name: str, builder: Callable[..., Controller]) -> None:
    """Register a control method ``builder(scenario, robot) -> Controller`` under ``name``."""
    MODES[name] = builder


def build_controller(scenario, robot) -> Controller:
    """The controller of ``scenario`` for ``robot``.

    Raises:
        ScenarioError: unknown mode; GeometryError: invalid scene (see ``check_scene``).
    """
    mode = scenario.steering.mode
    if mode not in MODES:
        raise ScenarioError(f"unknown steering mode '{mode}' (known: {', '.join(sorted(MODES))})",
                            "steering.mode")
    return MODES[mode](scenario, robot)


def _space(scenario, robot):
    n = robot.nq
    as_vector("start", scenario.start, n)
    as_vector("target", scenario.target, n)
    return scenario.space, scenario.field_dim, scenario.frame


def _free(scenario, robot) -> Controller:
    space, dim, frame = _space(scenario, robot)
    regions = tuple(region_from_obstacle(o, dim) for o in scenario.obstacles)
    return Controller("free", PDController.from_scenario(scenario, robot), (), robot, space, dim,
                      frame, regions)


def _gains(scenario, robot, pd, fld, space, dim, frame, name) -> dict:
    g = scenario.steering.gains
    def dflt():
        return default_gains(fld, scenario, robot, pd, space, dim, frame)
    if g == "default":
        return dflt()
    if g == "certified":
        return gains_from_certificate(scenario, name)
    if isinstance(g, str):
        raise ScenarioError(f"unknown gains policy '{g}' (use default, certified or numbers)",
                            "steering.gains")
    return explicit_gains(dict(g), dflt)


def _blind_plane(scenario, robot, fld, dim):
    if dim == 2:
        return None
    c = fld.region.nearest(field_point(scenario.start, scenario, robot)[None])[0]
    a = field_point(scenario.start, scenario, robot) - c
    a /= np.linalg.norm(a)
    b = field_point(scenario.target, scenario, robot) - c
    b -= (b @ a) * a
    if np.linalg.norm(b) < 1e-9:
        b = np.eye(dim)[int(np.argmin(np.abs(a)))]
        b -= (b @ a) * a
    return np.stack([a, b / np.linalg.norm(b)])


def _steered(scenario, robot, mode: str) -> Controller:
    check_scene(scenario, robot)
    space, dim, frame = _space(scenario, robot)
    pd = PDController.from_scenario(scenario, robot)
    out = []
    sense = -1.0 if getattr(scenario.steering, "circulation", "ccw") == "cw" else 1.0
    for o in scenario.obstacles:
        fld = band_field(o, dim, scenario.steering.fields)
        name = o.name or o.shape
        gains = _gains(scenario, robot, pd, fld, space, dim, frame, name)
        plane = None
        refine = scenario.steering.gains == "default"
        if mode == "vpf":
            fld = _with_lac(scenario, robot, pd, fld, gains, space, dim, frame, o)
            if refine:
                def along_lac(x, _f=fld):
                    smp = _f.sample(x)
                    return smp.Qt, smp.V2t * 0 + (1.0 - smp.chi_T)
                gains = refine_alpha2(gains, fld, scenario, robot, pd, space, dim, frame,
                                      along_lac)
        elif mode == "blind":
            plane = _blind_plane(scenario, robot, fld, dim)
            if refine:
                def along_blind(x, _f=fld, _p=plane):
                    return blind_direction(_f.sample(x).Qn, sense, _p), np.ones(len(x))
                gains = refine_alpha2(gains, fld, scenario, robot, pd, space, dim, frame,
                                      along_blind)
        out.append(ObstacleSteering(o, fld, mode, gains, robot, space, dim, frame,
                                    clamp=bool(scenario.steering.clamp), sense=sense, plane=plane))
    return Controller(mode, pd, tuple(out), robot, space, dim, frame,
                      tuple(s.field.region for s in out))


def _with_lac(scenario, robot, pd, fld, gains, space, dim, frame, o):
    # everything the partition depends on: the robot as built (spec includes options such as
    # the polar mass), the field space, the PD and the gains
    key = (fld.key, "lac", getattr(robot, "spec", getattr(robot, "name", "")), space, frame,
           tuple(scenario.start), tuple(scenario.target), str(scenario.pd),
           tuple(sorted(gains.items())), o.xi_r, o.xi_n, scenario.steering.lac)
    hit = FIELD_CACHE.get(key)
    if hit is not None:
        return hit
    pts, labels, params = _part.classify(fld, gains, scenario, robot, pd, space, dim, frame)
    xs = field_point(scenario.start, scenario, robot)
    xt = field_point(scenario.target, scenario, robot)
    xi_r, xi_n = _part.choose_cuts(fld, pts, labels, params, xs, xt, o.xi_r, o.xi_n)
    if dim == 2 and hasattr(fld, "curve"):
        grid, chi = _part.smooth_labels_periodic(params, labels, fld.curve.period,
                                                 0.5 * fld.delta, erode=fld.delta)
        lac_fld = fld.with_lac(xi_r, xi_n, grid, chi)
    else:
        g = fld.region.normal(np.asarray(xi_r)[None])[0]
        skew = None
        if scenario.steering.lac == "skew":
            a = g
            b = xs - xt
            b = b - (b @ a) * a
            b = b / max(np.linalg.norm(b), 1e-12)
            skew = np.outer(b, a) - np.outer(a, b)
        width = 0.5 * (fld.region.radius if isinstance(fld, RadialBandField) else fld.delta)
        lac = NdLac(np.asarray(xi_r), np.asarray(xi_n), scenario.steering.lac, pts, labels,
                    width, 0.05, g=g, skew=skew)
        lac_fld = fld.with_lac(lac)
    FIELD_CACHE[key] = lac_fld
    return lac_fld


def _mode(name):
    def build(scenario, robot):
        return _steered(scenario, robot, name)
    build.__name__ = f"build_{name}"
    return build


register_mode("free", _free)
for _m in ("spf", "vpf", "blind"):
    register_mode(_m, _mode(_m))
