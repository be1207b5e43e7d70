"""BEM meshes and solves of the N-D (N >= 4) band fields of :mod:`._spatial_nd` (private).

Every level surface (``Gamma``, ``Gamma_delta_d``, ``Gamma_delta``) is a cube-facet patch
boundary on an exact normal-coordinate map of :mod:`vpf_sym.bem._levelmaps`.

* Ellipsoids: ``MESH_CELLS[N]`` cells per facet axis.
* Boxes, N = 4 and ``BOX_ALIGNED[N]``: edges on cell boundaries (flat cells of size
  ``<= MESH_H delta`` / ``MESH_H_HIGH delta``, ``MESH_ARC`` cells per rounded-edge arc).
* Boxes, N in ``MIRROR_H`` (N = 5, 6): the 2^N reflection symmetry of an axis-aligned box with
  constant Dirichlet data (:mod:`vpf_sym.bem._mirror`): only the positive-orthant patches are
  unknowns (64x fewer at N = 6), on a uniform grid of :func:`mirror_counts` cells per facet
  axis (even: no cell straddles a symmetry plane) with the flat fraction ``b_j`` chosen so that
  the map's speed is the same on the flat part and on the arc (patches straddle the edges).
  Why not edges on cell boundaries at N = 6: on ``Gamma`` (arcs of radius ``rho = 0.1
  delta``) the arc cells are ~12x thinner than the flat ones, and the P0 system on those
  needle patches is unstable at N = 6 (the adaptive near rule halves every axis, depth <= 2):
  a harmonic quadratic as Dirichlet data (the exact answer) gave fluxes off by 1e7 on the
  corner patches (1e5 with depth 4, 5x the time), against 8e-2 (relative) on the straddling
  grid of 4 cells per axis, whose interior values err 3.6e-2 max, 7e-3 mean (relative,
  q_n/delta in [0.1, 0.9]; ``benchmarks/bench_bem.py --mirror``). At N = 4, 5 the aligned
  grid stays bounded (arc-patch flux errors up to 1.5x the exact maximum, interior values
  1.2e-2 at N = 4).
"""

from __future__ import annotations

import numpy as np

from vpf_sym import bem
from vpf_sym.bem._levelmaps import (
    ParallelEllipsoidLevel,
    ParallelEllipsoidMap,
    RoundedBoxLevel,
    RoundedBoxMap,
    rounded_box_counts,
)
from vpf_sym.bem._mirror import MirrorSolution, solve_mirror
from vpf_sym.bem.shapes import _patches_boundary
from vpf_sym.control.obstacles import Box, Region

MAX_PATCHES = 1500  # BEM unknown patches per surface beyond which bands.py keeps the fallback
# (dense LU of 2 x 1500 unknowns and the table's representation sums: minutes per obstacle)
MESH_H = 1.0  # BEM, N = 4: flat cell size / delta (boxes)
MESH_ARC = 1  # BEM, N = 4: cells per rounded-edge arc (boxes)
MESH_H_HIGH = 2.0  # BEM, boxes N = 5: flat cell size / delta (one flat cell per axis up to
# sides of 2 delta; longer boxes get more cells, and beyond MAX_PATCHES the fallback)
MESH_CELLS = {4: 3, 5: 2, 6: 2}  # BEM: cells per cube-facet axis (ellipsoids)
BOX_ALIGNED: dict[int, bool] = {}  # boxes N = 5 with edges on cell boundaries (3 cells per
# facet axis, 810 patches) until session 4: its P0 solution carried 0.8x the rigorous capacity
# lower bound (flux 1.35 < 1.66; _capacity), so 5-D boxes now use the mirror solve (1.96)
MIRROR_H = {5: 0.5, 6: 0.8}  # boxes N = 5, 6: mirror solve, patches across the edges;
# cells per orthant axis j: ceil(L_j / (MIRROR_H delta)), L_j = half_j + (rho + delta) pi/4 the
# length of the orthant axis on Gamma_delta (the ur5 box of sides 0.4, band 0.3: 2 cells, so 4
# per facet axis and 6 x 2^5 = 192 unknown patches per surface; the whole surface: 12,288)
MIRROR_MAX_PATCHES = {5: 1500, 6: 500}  # mirror solve: unknown patches per surface beyond
# which bands.py keeps the fallback (the assembly grows with its square and the number of
# images: 6-D 1458 patches ~50x the 192 case; 5-D 513 patches: solve 16 s)
MIRROR_DEFAULT = {5: True, 6: True}  # mirrored boxes harmonic by default (bands.py). N = 6
# since session 7: the ur5 box build passes every check of build_nd_field (decrease, end slopes,
# capacity bracket) in ~2.5 min (sparse level 4, value-only mirror sums: _spatial_nd docstring),
# and its Q_n is continuous (<= 3.8e-6 deg) across the face seams, piece breaks, switching level
# nodes and the fold's centre planes (_orthant_blends: BLEND, PIECE, LAM, FOLD) and points outward
# (_slope_floor); in the ur5 loop at the default rtol 1e-8 VPF reaches and SPF stalls. Before the
# level blend and fold fade the SPF chattered on those jumps for > 25 min.


def mirrored(region: Region) -> bool:
    """True when the fields of ``region`` are solved by the mirror solve (5-D, 6-D boxes)."""
    return isinstance(region, Box) and region.dim in MIRROR_H


def mirror_counts(lo: np.ndarray, hi: np.ndarray, rho: float, delta: float) -> np.ndarray:
    """Cells per facet axis (N,) of the mirror grid (even; see ``MIRROR_H``)."""
    length = 0.5 * (hi - lo) + (rho + delta) * np.pi / 4
    return 2 * np.maximum(1, np.ceil(length / (MIRROR_H[len(lo)] * delta) - 1e-9)).astype(int)


def patch_count(region: Region, delta: float, rho: float) -> int:
    """BEM patches with unknowns on the outer level surface (the largest) that
    :func:`~vpf_sym.control._spatial_nd.build_nd_field` uses (orthant only when mirrored)."""
    n = region.dim
    if isinstance(region, Box) and mirrored(region):
        half = mirror_counts(np.asarray(region.lower, float), np.asarray(region.upper, float),
                             rho, delta) // 2
        return int(sum(np.prod(np.delete(half, k)) for k in range(n)))
    if isinstance(region, Box) and (n == 4 or BOX_ALIGNED.get(n, False)):
        counts, _ = rounded_box_counts(np.asarray(region.lower, float),
                                       np.asarray(region.upper, float), rho + delta,
                                       (MESH_H if n == 4 else MESH_H_HIGH) * delta, MESH_ARC)
        return int(sum(2 * np.prod(np.delete(counts, k)) for k in range(n)))
    return 2 * n * MESH_CELLS.get(n, 2) ** (n - 1)


def within_budget(region: Region, delta: float, rho: float) -> bool:
    """True when bands.py builds the harmonic field of ``region``: the BEM mesh is small enough
    (``MAX_PATCHES``, or ``MIRROR_MAX_PATCHES`` for the mirror solve) and, for mirrored boxes,
    ``MIRROR_DEFAULT[N]``; else bands.py keeps the distance fallback."""
    if mirrored(region) and not MIRROR_DEFAULT[region.dim]:
        return False
    cap = MIRROR_MAX_PATCHES[region.dim] if mirrored(region) else MAX_PATCHES
    return patch_count(region, delta, rho) <= cap


def box_surface(lo: np.ndarray, hi: np.ndarray, r: float, delta: float, rho: float):
    """The box ``[lo, hi]`` inflated by ``r`` (a level ``rho <= r <= rho + delta`` of the band)
    as a patch boundary (see the module doc)."""
    n = len(lo)
    if n in MIRROR_H:
        half = 0.5 * (hi - lo)
        b = half / (half + r * np.pi / 4)
        return _patches_boundary(n, mirror_counts(lo, hi, rho, delta),
                                 RoundedBoxMap(lo, hi, r, b), RoundedBoxLevel(lo, hi, r),
                                 orthant=True)
    counts, b = rounded_box_counts(lo, hi, r, (MESH_H if n == 4 else MESH_H_HIGH) * delta,
                                   MESH_ARC)
    return _patches_boundary(n, counts, RoundedBoxMap(lo, hi, r, b), RoundedBoxLevel(lo, hi, r))


def ellipsoid_surface(c: np.ndarray, ax: np.ndarray, q: float):
    """The parallel surface at distance ``q`` of the ellipsoid ``(c, ax)`` as patches."""
    n = len(c)
    return _patches_boundary(n, np.full(n, MESH_CELLS[n]), ParallelEllipsoidMap(c, ax, q),
                             ParallelEllipsoidLevel(c, ax, q))


def solve_band(region: Region, inner, outer, v_inner: float) -> bem.Solution | MirrorSolution:
    """``V`` harmonic between the level surfaces ``inner`` (``V = v_inner``) and ``outer``
    (``V = 0``): ``bem.solve``, or the mirror solve about the box centre (5-D, 6-D boxes)."""
    dom = bem.Domain(outer=outer, holes=[inner])
    data = {"outer": 0.0, "holes": v_inner}
    if mirrored(region):
        assert isinstance(region, Box)
        c = 0.5 * (np.asarray(region.lower, float) + np.asarray(region.upper, float))
        return solve_mirror(dom, c, dirichlet=data)
    return bem.solve(dom, dirichlet=data)

