"""Band geometry of an obstacle and the per-obstacle field cache.

``Gamma`` is the boundary of ``A`` for smooth shapes (ball, ellipse/ellipsoid) and of ``A``
inflated by ``rho = ROUNDING * delta`` for boxes and polygons (C^1,1: convex corners become arcs
of radius ``rho``; reentrant polygon corners are filleted with radius ``FILLET * delta`` so the
normal chart covers the band). ``Gamma_delta`` is the parallel surface at distance ``delta``
from ``Gamma``; ``Gamma_delta_d`` at ``delta_d`` (default ``INNER * delta``).

:func:`band_field` returns the cached :class:`~vpf_sym.control.fields.BandField` of one
obstacle: the cache key is the obstacle's geometry and band parameters, so adding or deleting
an obstacle rebuilds only that obstacle's fields.

``fields`` (the scenario's ``[steering] fields``, :data:`FIELD_KINDS`) chooses the fields of
boxes and ellipsoids in 3-D and N-D field spaces: ``"harmonic"`` (the default, MATH.md §7:
``V1n``, ``V2n`` harmonic in the band) builds the BEM fields of
:mod:`~vpf_sym.control._spatial` in 3-D (two BEM solves per obstacle, a few seconds);
``"distance"`` builds :class:`~vpf_sym.control.fields.OffsetBandField` (``Q_n = e_n``, linear
ramps: not harmonic, no build cost). Both use the same ``Gamma`` (the box inflated by
``ROUNDING * delta``, or the ellipsoid), so clearances, bands and the certifier's geometry do
not depend on the choice. N = 4, 5 boxes and N = 4, 5, 6 ellipsoids get the BEM fields of
:mod:`~vpf_sym.control._spatial_nd` (tabulated on a folded orthant chart; the N = 5, 6 tables
are filled from a sparse grid of BEM evaluations, :mod:`~vpf_sym.control._sparse_table`).
Build times on the loaded 2-core test machine: N = 4 ~1-2 min, N = 5 ellipsoid ~0.5-2 min,
N = 5 box ~1-2 min (mirror-symmetric BEM, :mod:`~vpf_sym.control._nd_mesh`), N = 6 ellipsoid
~0.5-3 min, N = 6 box ~2.5 min (mirror-symmetric BEM; ``_nd_mesh.MIRROR_DEFAULT``). A box
whose mesh exceeds the budget (``_nd_mesh.within_budget``: a band narrow for the box) and N > 6
(``_spatial_nd.MAX_DIM``) boxes and ellipsoids have no harmonic
field: with ``"harmonic"`` they fall back to the distance-based field with a
:class:`FieldFallbackWarning` (an error would make every such scenario fail by default; the
fallback keeps what the steering law and its stopping argument need, ``Q_n = e_n`` on Gamma
exactly and magnitudes that go continuously from 1 to 0 across the band, and its ``repr``
says it is not harmonic). 2-D fields and balls (any N) are harmonic for either value,
and share one cache entry. Fields built by BEM are also kept on disk across processes
(:mod:`~vpf_sym.control._field_cache`: ``~/.cache/vpf_sym/fields``, ``$VPF_CACHE_DIR``,
``VPF_CACHE_DIR=off`` disables it; ``vpf cache info|clear``).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from vpf_sym.control import _field_cache
from vpf_sym.control._curve2d import ArcLineCurve, EllipseCurve
from vpf_sym.control._planar import build_planar_field
from vpf_sym.control._spatial import build_spatial_field
from vpf_sym.control._spatial_nd import MAX_DIM as ND_MAX_DIM
from vpf_sym.control._spatial_nd import MAX_PATCHES as ND_MAX_PATCHES
from vpf_sym.control._spatial_nd import build_nd_field
from vpf_sym.control._spatial_nd import within_budget as nd_within_budget
from vpf_sym.control.fields import BandField, OffsetBandField, RadialBandField
from vpf_sym.control.obstacles import Ball, Box, Ellipsoid, Polygon, Region, region_from_obstacle
from vpf_sym.exceptions import GeometryError, InputError

__all__ = [
    "FIELD_CACHE", "FIELD_KINDS", "INNER", "ROUNDING", "FieldFallbackWarning", "band_field",
    "band_params", "clear_cache",
]

INNER = 0.4  # default delta_d / delta
ROUNDING = 0.1  # rho / delta for boxes and polygons
FILLET = 2.0  # reentrant-corner fillet radius / delta (> 1: chart covers the band)

FIELD_KINDS = ("harmonic", "distance")  # values of the scenario key [steering] fields

NO_HARMONIC_ND = (f"harmonic fields of N > {ND_MAX_DIM} boxes/ellipsoids, or of boxes needing "
                  f"more BEM patches per surface than the budget ({ND_MAX_PATCHES}; mirrored "
                  "5-D/6-D boxes: _nd_mesh.MIRROR_MAX_PATCHES; a band narrow for the box) "
                  "are not built: distance-based")

FIELD_CACHE: dict[tuple, BandField] = {}


class FieldFallbackWarning(UserWarning):
    """Harmonic fields were asked for where none are built (N > 6, or meshes over budget)."""


def clear_cache() -> None:
    """Forget every cached field (tests, or to free memory)."""
    FIELD_CACHE.clear()


def band_params(obstacle) -> tuple[float, float]:
    """``(delta, delta_d)`` of a scenario obstacle, validated.

    Raises:
        GeometryError: ``band <= 0`` or ``inner`` not in (0, band).
    """
    name = obstacle.name or obstacle.shape
    delta = float(obstacle.band)
    if not np.isfinite(delta) or delta <= 0:
        raise GeometryError(f"obstacle '{name}': band must be > 0, got {obstacle.band}")
    dd = INNER * delta if obstacle.inner is None else float(obstacle.inner)
    if not 0 < dd < delta:
        raise GeometryError(
            f"obstacle '{name}': inner (delta_d) must be in (0, band={delta:g}), got {dd:g}"
        )
    return delta, dd


def _field_kind(obstacle, dim: int, fields: str) -> str:
    """The ``fields`` value that matters for this obstacle ("harmonic" where both agree)."""
    if fields not in FIELD_KINDS:
        raise InputError(
            f"fields must be one of {', '.join(FIELD_KINDS)}, got {fields!r}: set "
            "[steering] fields accordingly"
        )
    if dim == 2 or obstacle.shape == "ball":
        return "harmonic"  # 2-D fields and balls are harmonic for either value
    return fields


def _key(obstacle, dim: int, fields: str = "harmonic") -> tuple:
    return (
        obstacle.shape, dim, obstacle.lower, obstacle.upper, obstacle.center, obstacle.radius,
        obstacle.semi_axes, obstacle.vertices, float(obstacle.band), obstacle.inner,
        _field_kind(obstacle, dim, fields),
    )


def band_region(obstacle, dim: int) -> Region:
    """The obstacle region (exactly ``A``) in a ``dim``-D field space."""
    return region_from_obstacle(obstacle, dim)


def band_field(obstacle, dim: int, fields: str = "harmonic") -> BandField:
    """Cached fields of one obstacle (geometry-only part; the LAC is added by the controller).

    Args:
        obstacle: a scenario :class:`~vpf_sym.scenario.Obstacle`.
        dim: field-space dimension.
        fields: the scenario's ``[steering] fields``, one of :data:`FIELD_KINDS` (see the
            module docstring); part of the cache key.

    Raises:
        GeometryError: bad band parameters, or a band that folds onto itself.
        InputError: ``fields`` not in :data:`FIELD_KINDS`.
    """
    key = _key(obstacle, dim, fields)
    hit = FIELD_CACHE.get(key)
    if hit is not None:
        return hit
    region = band_region(obstacle, dim)
    delta, dd = band_params(obstacle)
    fld = _field_cache.load(key)  # disk cache ($VPF_CACHE_DIR, _field_cache): BEM builds only
    if fld is None:
        t0 = time.perf_counter()
        fld = _build(region, delta, dd, key, key[-1])
        _field_cache.store(key, fld, time.perf_counter() - t0)
    FIELD_CACHE[key] = fld
    return fld


def planar_curve(region: Region, delta: float):
    """``Gamma`` of a 2-D region as a curve with normal coordinates, and ``rho``."""
    rho = ROUNDING * delta
    if isinstance(region, Box):
        lo, hi = region.lower, region.upper
        v = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        return ArcLineCurve.rounded_polygon(v, rho, FILLET * delta, 0.5 * delta, region.name), rho
    if isinstance(region, Polygon):
        crv = ArcLineCurve.rounded_polygon(
            region.ccw_vertices, rho, FILLET * delta, 0.5 * delta, region.name
        )
        return crv, rho
    if isinstance(region, Ellipsoid):
        return EllipseCurve(tuple(region.center), tuple(region.semi_axes)), 0.0  # type: ignore[arg-type]
    raise GeometryError(f"obstacle '{region.name}': no planar curve for {type(region).__name__}")


def _check_band_chart(curve, delta: float, name: str) -> None:
    """The band must be a collar: every point ``X(s, q)``, ``0 <= q <= delta``, has ``(s, q)``
    as its normal coordinates (else the band overlaps itself: too wide for the shape)."""
    s = curve.parameter_nodes(delta, delta / 8)
    for q in (0.5 * delta, delta):
        x = curve.point(s, np.full(s.shape, q))
        s2, q2 = curve.project(x)
        ds = np.abs(np.mod(s2 - s + 0.5 * curve.period, curve.period) - 0.5 * curve.period)
        if np.max(np.abs(q2 - q)) > 1e-6 * max(1.0, delta) or np.max(ds) > 1e-6 * curve.period:
            raise GeometryError(
                f"obstacle '{name}': band {delta:g} folds onto itself (parts of the obstacle are "
                "closer than twice the band): narrow the band"
            )


def _build(region: Region, delta: float, dd: float, key: tuple, fields: str) -> BandField:
    if isinstance(region, Ball):
        return RadialBandField(region, delta, dd, key=key)
    if region.dim == 2:
        curve, rho = planar_curve(region, delta)
        _check_band_chart(curve, delta, region.name)
        return build_planar_field(region, curve, delta, dd, rho, key=key)
    if isinstance(region, Polygon):  # pragma: no cover - polygons are 2-D
        raise GeometryError(f"obstacle '{region.name}': polygons are 2-D")
    rho = ROUNDING * delta if isinstance(region, Box) else 0.0
    if fields == "harmonic" and region.dim == 3:
        return build_spatial_field(region, delta, dd, rho, key=key)
    if (fields == "harmonic" and 4 <= region.dim <= ND_MAX_DIM
            and nd_within_budget(region, delta, rho)):
        return build_nd_field(region, delta, dd, rho, key=key)
    note = ""
    if fields == "harmonic":
        note = NO_HARMONIC_ND
        warnings.warn(
            f"obstacle '{region.name}': {NO_HARMONIC_ND}; set [steering] fields = \"distance\" "
            "to silence this", FieldFallbackWarning, stacklevel=3)
    return OffsetBandField(region, delta, dd, rho=rho, key=key, note=note)
