"""Band geometry of an obstacle and the per-obstacle field cache.

``Gamma`` is the boundary of ``A`` for smooth shapes (ball, ellipse/ellipsoid) and of ``A``
inflated by ``rho = ROUNDING * delta`` for boxes and polygons (C^1,1: convex corners become arcs
of radius ``rho``; reentrant polygon corners are filleted with radius ``FILLET * delta`` so the
normal chart covers the band). ``Gamma_delta`` is the parallel surface at distance ``delta``
from ``Gamma``; ``Gamma_delta_d`` at ``delta_d`` (default ``INNER * delta``).

:func:`band_field` returns the cached :class:`~vpf_sym.control.fields.BandField` of one
obstacle: the cache key is the obstacle's geometry and band parameters, so adding or deleting
an obstacle rebuilds only that obstacle's fields.

3-D boxes and ellipsoids get distance-based fields by default (``OffsetBandField``: ``Q_n =
e_n``, not harmonic) and the harmonic BEM fields of :mod:`~vpf_sym.control._spatial` with
``HARMONIC_3D = True`` (opt-in: ~10-15 s of BEM per obstacle, ~0.5 ms per field evaluation,
``Q_n`` within ~3e-2 of the direct BEM for ellipsoids, ~0.2 at rounded box edges). N >= 4:
distance-based only.
"""

from __future__ import annotations

import numpy as np

from vpf_sym.control._curve2d import ArcLineCurve, EllipseCurve
from vpf_sym.control._planar import build_planar_field
from vpf_sym.control._spatial import build_spatial_field
from vpf_sym.control.fields import BandField, OffsetBandField, RadialBandField
from vpf_sym.control.obstacles import Ball, Box, Ellipsoid, Polygon, Region, region_from_obstacle
from vpf_sym.exceptions import GeometryError

__all__ = ["FIELD_CACHE", "INNER", "ROUNDING", "band_field", "band_params", "clear_cache"]

INNER = 0.4  # default delta_d / delta
ROUNDING = 0.1  # rho / delta for boxes and polygons
FILLET = 2.0  # reentrant-corner fillet radius / delta (> 1: chart covers the band)

HARMONIC_3D = False  # 3-D boxes/ellipsoids: BEM fields (_spatial) instead of distance-based
ROUNDING_3D = 0.5  # rho / delta for 3-D boxes with BEM fields (sharper edges need finer tables)

FIELD_CACHE: dict[tuple, BandField] = {}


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


def _key(obstacle, dim: int) -> tuple:
    return (
        obstacle.shape, dim, obstacle.lower, obstacle.upper, obstacle.center, obstacle.radius,
        obstacle.semi_axes, obstacle.vertices, float(obstacle.band), obstacle.inner,
        HARMONIC_3D and dim == 3,
    )


def band_region(obstacle, dim: int) -> Region:
    """The obstacle region (exactly ``A``) in a ``dim``-D field space."""
    return region_from_obstacle(obstacle, dim)


def band_field(obstacle, dim: int) -> BandField:
    """Cached fields of one obstacle (geometry-only part; the LAC is added by the controller).

    Raises:
        GeometryError: bad band parameters, or a band that folds onto itself.
    """
    key = _key(obstacle, dim)
    hit = FIELD_CACHE.get(key)
    if hit is not None:
        return hit
    region = band_region(obstacle, dim)
    delta, dd = band_params(obstacle)
    fld = _build(region, delta, dd, key)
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


def _build(region: Region, delta: float, dd: float, key: tuple) -> BandField:
    if isinstance(region, Ball):
        return RadialBandField(region, delta, dd, key=key)
    if region.dim == 2:
        curve, rho = planar_curve(region, delta)
        _check_band_chart(curve, delta, region.name)
        return build_planar_field(region, curve, delta, dd, rho, key=key)
    if isinstance(region, Polygon):  # pragma: no cover - polygons are 2-D
        raise GeometryError(f"obstacle '{region.name}': polygons are 2-D")
    if HARMONIC_3D and region.dim == 3:
        rho3 = ROUNDING_3D * delta if isinstance(region, Box) else 0.0
        return build_spatial_field(region, delta, dd, rho3, key=key)
    rho = ROUNDING * delta if isinstance(region, Box) else 0.0
    return OffsetBandField(region, delta, dd, rho=rho, key=key)
