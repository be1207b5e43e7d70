"""Figures from computed results (compute in :mod:`vpf_sym.sim`, plot here).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no global
figure registry, Agg canvas), so nothing leaks between calls or threads.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vpf_sym.plots._draw import axis_labels, draw_obstacles, extent_of
from vpf_sym.sim.plane import slice_plane

__all__ = ["comparison_figure", "field_figure", "path_figure", "save_figure"]

PATH_COLORS = ("tab:blue", "tab:red", "tab:green", "tab:purple")


def save_figure(fig: Figure, path: str | Path, dpi: int = 130) -> Path:
    """Write ``fig`` as PNG to ``path`` (Agg canvas); return the path."""
    path = Path(path)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return path


def _plane_for(results):
    s = results[0].scenario
    xs = [r.trajectory.x for r in results if r.trajectory is not None]
    x0 = xs[0][0] if xs else np.array(s.start)
    x_target = _target_point(results[0])
    return slice_plane(x0, x_target, s.obstacles, xs)


def _target_point(result):
    """Field point of the target."""
    return result.x_target


def _width(ext, height: float) -> float:
    """Axes width [in] that shows ``ext`` at equal aspect with the given height, clipped."""
    aspect = (ext[3] - ext[2]) / max(ext[1] - ext[0], 1e-12)
    return float(np.clip(height / aspect, 0.6 * height, 1.8 * height))


def _extent(results, plane):
    """Bounding box of the paths, the target and the obstacles, in plane coordinates."""
    pts = [plane.to_plane(r.trajectory.x) for r in results]
    pts.append(plane.to_plane(_target_point(results[0])))
    return extent_of(pts, results[0].scenario, plane)


def _draw_paths(ax, results, labels, plane, scenario) -> None:
    x_target = plane.to_plane(_target_point(results[0]))[0]
    for k, (res, label) in enumerate(zip(results, labels, strict=True)):
        st = plane.to_plane(res.trajectory.x)
        color = PATH_COLORS[k % len(PATH_COLORS)]
        ax.plot(st[:, 0], st[:, 1], color=color, lw=1.6, label=label, zorder=4)
        ax.plot(*st[-1], marker="x", color=color, ms=8, mew=2, zorder=5)
    st0 = plane.to_plane(results[0].trajectory.x[0])[0]
    ax.plot(*st0, "o", color="k", ms=6, zorder=6, label="start")
    ax.plot(*x_target, "*", color="gold", mec="k", ms=14, zorder=6, label="target")
    axis_labels(ax, scenario, plane)


def path_figure(results, labels=None, title: str | None = None) -> Figure:
    """Field-point path(s) with the obstacles and band edges (the paper's Figs 5-8).

    Args:
        results: sequence of :class:`~vpf_sym.sim.SimResult` of the same scene, with
            trajectories.
        labels: one legend label per result (default: the steering mode).
        title: figure title (default: the scenario name and outcome).
    """
    results = list(results)
    s = results[0].scenario
    labels = list(labels) if labels else [r.scenario.steering.mode for r in results]
    plane = _plane_for(results)
    ext = _extent(results, plane)
    fig = Figure(figsize=(_width(ext, 5.0) + 1.0, 5.6), layout="constrained")
    ax = fig.add_subplot()
    draw_obstacles(ax, s, plane, ext)
    _draw_paths(ax, results, labels, plane, s)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(loc="best", fontsize=8)
    m = results[0].metrics
    ax.set_title(title or f"{s.name or 'scenario'}: {outcome(m, s)}", fontsize=10)
    return fig


def outcome(m, scenario=None) -> str:
    """One-line outcome of a run's metrics (for titles)."""
    if scenario is not None and scenario.steering.mode == "free" and m.penetrated:
        return f"free path crosses the obstacle (final error {m.final_error:.2g})"
    if m.penetrated:
        return "penetrated"
    if m.reached:
        return f"reached (error {m.final_error:.2g}, t = {m.time_to_target:.3g} s)"
    return f"{'stalled' if m.stalled else 'not reached'} (error {m.final_error:.2g})"


def comparison_figure(results, titles=None) -> Figure:
    """Side-by-side panels, one per result (e.g. Fig. 6 SPF vs Fig. 7 VPF), same axes."""
    results = list(results)
    titles = list(titles) if titles else [
        f"{r.scenario.name}: {outcome(r.metrics, r.scenario)}" for r in results
    ]
    plane = _plane_for(results)
    fig = Figure(figsize=(5.2 * len(results), 5.0), layout="constrained")
    axes = fig.subplots(1, len(results), sharex=True, sharey=True, squeeze=False)[0]
    ext = _extent(results, plane)
    for k, (ax, res, title) in enumerate(zip(axes, results, titles, strict=True)):
        draw_obstacles(ax, res.scenario, plane, ext, label=k == 0)
        _draw_paths(ax, [res], [res.scenario.steering.mode], plane, res.scenario)
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_aspect("equal")
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.set_title(title, fontsize=9)
        ax.legend(loc="best", fontsize=7)
    return fig


def field_figure(fs, title: str | None = None) -> Figure:
    """Equipotentials of ``V_1n`` with streamlines of ``u_l`` (left) and of ``u`` (right).

    Args:
        fs: :class:`~vpf_sym.sim.field_slice.FieldSlice` (computed on a plane grid).
        title: figure title.
    """
    s = fs.scenario
    n_panels = 2 if fs.total is not None else 1
    ext = (fs.s[0], fs.s[-1], fs.t[0], fs.t[-1])
    aspect = (ext[3] - ext[2]) / (ext[1] - ext[0])
    height = float(np.clip(5.0 * aspect, 2.8, 7.0)) + 1.0
    fig = Figure(figsize=(5.8 * n_panels, height), layout="constrained")
    axes = fig.subplots(1, n_panels, squeeze=False)[0]
    S, T = np.meshgrid(fs.s, fs.t)
    for ax in axes:
        draw_obstacles(ax, s, fs.plane, ext, label=ax is axes[0])
    ax = axes[0]
    if np.any(np.isfinite(fs.v1n)):
        cs = ax.contour(S, T, fs.v1n, levels=12, cmap="viridis", linewidths=0.7, zorder=3)
        fig.colorbar(cs, ax=ax, shrink=0.7, label=r"$V_{1n}$")
    _stream(ax, fs.s, fs.t, fs.steer, "tab:red")
    ax.set_title(r"$V_{1n}$ equipotentials, streamlines of $u_l$ (at rest)", fontsize=9)
    if fs.total is not None:
        _stream(axes[1], fs.s, fs.t, fs.total, "tab:blue", density=1.4)
        axes[1].set_title(fs.total_label, fontsize=9)
    for ax in axes:
        ax.plot(*fs.start, "o", color="k", ms=6, zorder=6, label="start")
        ax.plot(*fs.target, "*", color="gold", mec="k", ms=14, zorder=6, label="target")
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_aspect("equal")
        axis_labels(ax, s, fs.plane)
        ax.legend(loc="lower left", fontsize=7)
    fig.suptitle(title or f"{s.name or 'scenario'} ({s.steering.mode})", fontsize=10)
    return fig


def _stream(ax, s, t, vec, color, density=1.6) -> None:
    """Streamlines of ``vec`` (ny, nx, 2); NaN entries (inside obstacles) are masked out."""
    finite = np.isfinite(vec[..., 0]) & np.isfinite(vec[..., 1])
    if not np.any(np.hypot(*np.where(finite[..., None], vec, 0.0).transpose(2, 0, 1)) > 0):
        return
    u = np.ma.masked_array(vec[..., 0], mask=~finite)
    v = np.ma.masked_array(vec[..., 1], mask=~finite)
    ax.streamplot(s, t, u, v, color=color, density=density, linewidth=0.7, arrowsize=0.8,
                  zorder=3, broken_streamlines=True)
