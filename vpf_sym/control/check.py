"""Scene validation: bands, overlaps, start and target placement (MATH.md §3 non-interference).

Each check raises a :class:`~vpf_sym.exceptions.GeometryError` with one line naming the
obstacle(s) and the fix.
"""

from __future__ import annotations

import numpy as np

from vpf_sym.control.bands import band_params
from vpf_sym.control.obstacles import Ball, Region, region_from_obstacle
from vpf_sym.exceptions import GeometryError

__all__ = ["bands_overlap", "check_scene", "field_point"]


def field_point(q, scenario, robot) -> np.ndarray:
    """Field-space point of configuration ``q``: ``fk(q)[:dim]`` (task) or ``q`` (joint)."""
    q = np.asarray(q, dtype=float)
    if scenario.space == "joint":
        return q
    return robot.fk(q, scenario.frame)[: scenario.field_dim]


def _clear(a: Region, b: Region, da: float, db: float) -> bool:
    """True if the closed bands (q_n <= delta, measured from A inflated) are disjoint."""
    if isinstance(a, Ball) and isinstance(b, Ball):
        gap = np.linalg.norm(np.subtract(a.center, b.center)) - a.radius - b.radius
        return bool(gap > da + db)
    # alternating projections onto the two closed bands (both convex for convex shapes);
    # for nonconvex polygons this is a local test from several starts
    rng = np.random.default_rng(0)
    starts = [np.asarray(b.nearest(a.nearest(np.zeros((1, a.dim)))[0][None])[0])]
    starts += [rng.normal(size=a.dim) * 10 for _ in range(6)]
    for x in starts:
        x = np.asarray(x, dtype=float)
        for _ in range(200):
            qa, pa, ea = a.closest(x[None])
            y = x if qa[0] <= da else pa[0] + da * ea[0]
            qb, pb, eb = b.closest(y[None])
            x_new = y if qb[0] <= db else pb[0] + db * eb[0]
            if np.linalg.norm(x_new - x) < 1e-12:
                break
            x = x_new
        in_a = a.signed_distance(x[None])[0] <= da + 1e-9
        if in_a and b.signed_distance(x[None])[0] <= db + 1e-9:
            return False
    return True


def bands_overlap(obstacles, dim: int) -> tuple[str, str] | None:
    """Names of the first pair of obstacles whose bands intersect, or None."""
    regs = [region_from_obstacle(o, dim) for o in obstacles]
    widths = [band_params(o)[0] * 1.1 for o in obstacles]  # + rho inflation of Gamma
    for i in range(len(regs)):
        for j in range(i + 1, len(regs)):
            if not _clear(regs[i], regs[j], widths[i], widths[j]):
                return regs[i].name, regs[j].name
    return None


def check_scene(scenario, robot) -> None:
    """Validate obstacles against each other and against the start and target.

    Raises:
        GeometryError: band <= 0 or inner out of range; two bands intersect (names both);
            the start inside an obstacle or its band; the target inside a band.
    """
    dim = scenario.field_dim
    names = [o.name or f"{o.shape}#{i}" for i, o in enumerate(scenario.obstacles)]
    if len(set(names)) != len(names):
        raise GeometryError(f"obstacle names must be unique, got {names}")
    for o in scenario.obstacles:
        band_params(o)
        region_from_obstacle(o, dim)
    pair = bands_overlap(scenario.obstacles, dim)
    if pair is not None:
        raise GeometryError(
            f"bands of obstacles '{pair[0]}' and '{pair[1]}' intersect: move them apart or "
            "narrow their bands (the method needs disjoint bands)"
        )
    xs = field_point(scenario.start, scenario, robot)
    xt = field_point(scenario.target, scenario, robot)
    for o in scenario.obstacles:
        reg = region_from_obstacle(o, dim)
        delta = band_params(o)[0]
        gamma_margin = 1.1 * delta  # band measured from Gamma = A inflated by rho <= 0.1 delta
        qs = float(reg.signed_distance(xs[None])[0])
        if qs <= 0:
            raise GeometryError(
                f"start is inside obstacle '{reg.name}': move the start or the obstacle"
            )
        if qs < gamma_margin:
            raise GeometryError(
                f"start is inside the band of obstacle '{reg.name}' (distance {qs:.3g} < "
                f"{gamma_margin:.3g}): move the start out or narrow the band"
            )
        qt = float(reg.signed_distance(xt[None])[0])
        if qt < gamma_margin:
            where = "obstacle" if qt <= 0 else "band of obstacle"
            raise GeometryError(
                f"target is inside the {where} '{reg.name}' (distance {qt:.3g}): move the target "
                "out or narrow the band"
            )
