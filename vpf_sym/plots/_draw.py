"""Drawing helpers shared by the figures: obstacles and bands from their signed distance."""

from __future__ import annotations

import numpy as np

OBSTACLE_COLOR = "0.55"
BAND_COLOR = "tab:orange"
GRID = 240  # pixels per side of the signed-distance raster (smooth contours at paper scale)


def regions(scenario):
    """The control layer's regions (signed distance) of the scenario's obstacles."""
    from vpf_sym.control.obstacles import region_from_obstacle

    return [region_from_obstacle(o, scenario.field_dim) for o in scenario.obstacles]


def draw_obstacles(ax, scenario, plane, extent, *, label=True) -> None:
    """Fill each obstacle's cut by ``plane`` and outline its band edge ``q_n = band``.

    Args:
        ax: matplotlib axes (plane coordinates).
        scenario: the scenario (its obstacles).
        plane: :class:`~vpf_sym.sim.plane.Plane` of the picture.
        extent: (smin, smax, tmin, tmax) of the raster.
    """
    if not scenario.obstacles:
        return
    s = np.linspace(extent[0], extent[1], GRID)
    t = np.linspace(extent[2], extent[3], GRID)
    S, T = np.meshgrid(s, t)
    pts = plane.to_field(np.stack([S.ravel(), T.ravel()], axis=1))
    for i, (obs, reg) in enumerate(zip(scenario.obstacles, regions(scenario), strict=True)):
        qn = reg.signed_distance(pts).reshape(S.shape)
        ax.contourf(S, T, qn, levels=[-np.inf, 0.0], colors=[OBSTACLE_COLOR], zorder=1)
        ax.contour(S, T, qn, levels=[0.0], colors="k", linewidths=0.8, zorder=2)
        ax.contour(S, T, qn, levels=[obs.band], colors=[BAND_COLOR], linewidths=0.8,
                   linestyles="--", zorder=2)
        if label and i == 0:
            ax.plot([], [], color=OBSTACLE_COLOR, lw=6, label="obstacle $A$")
            ax.plot([], [], color=BAND_COLOR, ls="--", lw=0.8,
                    label=r"band edge $\Gamma_\delta$")


def extent_of(points_list, scenario, plane, margin: float = 0.25):
    """Square-ish bounding box (smin, smax, tmin, tmax) of paths and obstacles in the plane."""
    from vpf_sym.sim.plane import obstacle_center

    pts = [np.atleast_2d(p) for p in points_list if len(p)]
    for o in scenario.obstacles:
        c = plane.to_plane(obstacle_center(o))[0]
        if o.lower is not None and plane.identity:
            pts.append(np.array([o.lower, o.upper]))
        reach = o.band + (o.radius or 0.0) + (max(o.semi_axes) if o.semi_axes else 0.0)
        pts.append(np.array([c - reach, c + reach]))
        if o.vertices is not None and plane.identity:
            pts.append(np.array(o.vertices))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = margin * max(hi - lo)
    return (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)


def axis_labels(ax, scenario, plane) -> None:
    """Axis names: x, y [m] for a planar task space; s, t along e1, e2 otherwise."""
    if plane.identity and scenario.space == "task":
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    else:
        where = "joint space" if scenario.space == "joint" else "task space"
        ax.set_xlabel(f"s: start to target ({where})")
        ax.set_ylabel("t: orthogonal, through the obstacle")
