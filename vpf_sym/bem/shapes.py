"""Constructors of closed boundaries: spheres, ellipsoids, boxes, polygons, rounded rectangles,
triangle meshes. The dimension is ``len(center)`` (or of ``lower``); normals point outward.

``resolution`` means, by dimension and shape:

- 2-D smooth curves (circle, ellipse, rounded rectangle): number of Nystrom nodes (rounded up to
  even);
- 2-D box: panels along the longest side (others in proportion);
- 3-D sphere / ellipsoid: icosahedron subdivision frequency f, giving ``20 f^2`` triangles;
- 3-D box: cells along the longest edge (two triangles per cell);
- N >= 4: cells along each facet edge of the cube ``[-1, 1]^N`` mapped to the shape (``2N r^(N-1)``
  patches), or along the longest edge for boxes.
"""

from __future__ import annotations

import numpy as np

from vpf_sym._validate import as_points, as_vector
from vpf_sym.bem import _mesh, _patches, _regions
from vpf_sym.bem.boundary import Boundary
from vpf_sym.bem.green import MAX_DIM, MIN_DIM
from vpf_sym.exceptions import GeometryError, InputError

__all__ = ["box", "ellipsoid", "polygon", "rounded_rectangle", "sphere", "trimesh"]


def _resolution(resolution, minimum: int) -> int:
    if not isinstance(resolution, int | np.integer) or resolution < minimum:
        raise InputError(f"resolution must be an integer >= {minimum}, got {resolution!r}")
    return int(resolution)


def _dim_of(name: str, vec: np.ndarray) -> int:
    if not MIN_DIM <= vec.size <= MAX_DIM:
        raise InputError(f"{name} must have 2 to {MAX_DIM} entries (the dimension), got {vec.size}")
    return int(vec.size)


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be a positive number, got {value!r}") from e
    if not np.isfinite(v) or v <= 0:
        raise InputError(f"{name} must be a positive number, got {value!r}")
    return v


def _nystrom(region, n: int) -> Boundary:
    n += n % 2
    t = 2 * np.pi * np.arange(n) / n
    x, d1, d2 = region.curve(t)
    speed = np.linalg.norm(d1, axis=1)
    normals = np.stack([d1[:, 1], -d1[:, 0]], axis=1) / speed[:, None]  # CCW: outward = right
    weights = 2 * np.pi / n * speed
    return Boundary(
        kind="nystrom", nodes=x, normals=normals, weights=weights, region=region,
        h=float(weights.max()), speed=speed, accel=d2,
    )  # fmt: skip


def _triangles(vertices: np.ndarray, faces: np.ndarray, region) -> Boundary:
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1) / 2
    qp = np.einsum("qk,fki->fqi", _mesh.TRI_BARY, tri)
    near = np.einsum("qk,fki->fqi", _mesh.NEAR_BARY, tri)
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    return Boundary(
        kind="triangles", nodes=tri.mean(axis=1), normals=cross / (2 * area[:, None]),
        weights=area, region=region, h=float(edges.max()), vertices=vertices, elements=faces,
        quad_points=qp, quad_weights=area[:, None] * _mesh.TRI_WEIGHTS[None, :],
        near_points=near, near_weights=area[:, None] * _mesh.NEAR_WEIGHTS[None, :],
    )  # fmt: skip


def _patches_boundary(dim: int, counts: np.ndarray, fmap, region,
                      orthant: bool = False) -> Boundary:
    """Patch boundary of a cube-facet grid ``counts`` mapped by ``fmap``; ``orthant``: only
    the positive-orthant patches (even ``counts``; for :func:`vpf_sym.bem._mirror.solve`)."""
    data = _patches.build_patches(dim, counts, fmap, orthant)
    h = float(data.pop("h"))  # type: ignore[arg-type]
    return Boundary(kind="patches", region=region, h=h, **data)  # type: ignore[arg-type]


def sphere(center, radius: float, resolution: int) -> Boundary:
    """Sphere ``|x - center| = radius`` in R^N, N = len(center) (2-D: a circle, Nystrom).

    Args:
        center: centre, shape ``(N,)``.
        radius: radius > 0 [length].
        resolution: see the module docstring.
    """
    c = as_vector("center", center)
    dim = _dim_of("center", c)
    r = _positive("radius", radius)
    return ellipsoid(c, np.full(dim, r), resolution, _region=_regions.Ball(c, r))


def ellipsoid(center, semi_axes, resolution: int, _region=None) -> Boundary:
    """Axis-aligned ellipsoid ``sum(((x - center)/semi_axes)^2) = 1`` in R^N.

    Args:
        center: centre, shape ``(N,)``.
        semi_axes: positive semi-axes, shape ``(N,)`` [length].
        resolution: see the module docstring.
    """
    c = as_vector("center", center)
    dim = _dim_of("center", c)
    a = as_vector("semi_axes", semi_axes, dim)
    if np.any(a <= 0):
        raise InputError(f"semi_axes must be positive, got {a.tolist()}")
    region = _region if _region is not None else _regions.Ellipsoid(c, a)
    if dim == 2:
        return _nystrom(region, _resolution(resolution, 8))
    if dim == 3:
        v, f = _mesh.icosphere(_resolution(resolution, 1))
        return _triangles(c + a * v, f, region)
    counts = np.full(dim, _resolution(resolution, 1))
    return _patches_boundary(dim, counts, _patches.sphere_map(c, a), region)


def _box_counts(lower: np.ndarray, upper: np.ndarray, resolution: int) -> np.ndarray:
    lengths = upper - lower
    return np.maximum(1, np.ceil(resolution * lengths / lengths.max() - 1e-9)).astype(int)


def box(lower, upper, resolution: int) -> Boundary:
    """Axis-aligned box ``[lower, upper]`` in R^N (2-D: polygon panels; 3-D: triangles).

    Args:
        lower, upper: opposite corners, shape ``(N,)``, ``lower < upper`` [length].
        resolution: cells along the longest edge (others in proportion).
    """
    lo = as_vector("lower", lower)
    dim = _dim_of("lower", lo)
    hi = as_vector("upper", upper, dim)
    if np.any(hi <= lo):
        raise InputError(f"box needs lower < upper in every axis, got {lo.tolist()}, {hi.tolist()}")
    counts = _box_counts(lo, hi, _resolution(resolution, 1))
    region = _regions.Box(lo, hi)
    if dim == 2:
        corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        return polygon(corners, max_panel=float(np.max((hi - lo) / counts)) * (1 + 1e-9))
    if dim == 3:
        v, f = _mesh.box_surface(lo, hi, counts)
        return _triangles(v, f, region)
    return _patches_boundary(dim, counts, _patches.box_map(lo, hi), region)


def rounded_rectangle(lower, upper, radius: float, resolution: int) -> Boundary:
    """The rectangle ``[lower, upper]`` inflated by ``radius`` (2-D; C^{1,1} curve, Nystrom).

    This is the paper's slab obstacle with a safety margin. Kress quadrature converges
    algebraically here (curvature jumps at the 8 arc ends), not spectrally.
    """
    lo = as_vector("lower", lower, 2)
    hi = as_vector("upper", upper, 2)
    if np.any(hi < lo):
        raise InputError(
            f"rounded_rectangle needs lower <= upper, got {lo.tolist()}, {hi.tolist()}"
        )
    rho = _positive("radius", radius)
    return _nystrom(_regions.RoundedRectangle(lo, hi, rho), _resolution(resolution, 16))


def _segments_intersect(v: np.ndarray) -> tuple[int, int] | None:
    a, b = v, np.roll(v, -1, axis=0)
    k = len(v)
    d = b - a
    for i in range(k):
        j = np.arange(i + 2, k if i > 0 else k - 1)
        if j.size == 0:
            continue
        den = d[i, 0] * d[j, 1] - d[i, 1] * d[j, 0]
        w = a[j] - a[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (w[:, 0] * d[j, 1] - w[:, 1] * d[j, 0]) / den
            t = (w[:, 0] * d[i, 1] - w[:, 1] * d[i, 0]) / den
        hit = (den != 0) & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
        if np.any(hit):
            return i, int(j[np.argmax(hit)])
    return None


def polygon(vertices, max_panel: float | None = None) -> Boundary:
    """Closed polygon in 2-D, counter-clockwise, as flat P0 panels (one per edge, or more).

    Args:
        vertices: corners ``(k, 2)``, counter-clockwise; a repeated first vertex at the end is
            dropped. Curved boundaries given as fine polylines are fine (flow lines, etc.).
        max_panel: if given, edges longer than this are split into equal panels [length].
            Without it, element i is the edge from vertex i to vertex i+1, so per-edge boundary
            conditions (e.g. the pieces of a LAC subdomain) are masks over edge indices.

    Raises:
        GeometryError: fewer than 3 vertices, repeated vertices, clockwise orientation (inward
            normals) or self-intersection.
    """
    v = as_points("vertices", vertices, 2)
    if len(v) > 3 and np.allclose(v[0], v[-1]):
        v = v[:-1]
    if len(v) < 3:
        raise GeometryError(f"polygon needs at least 3 distinct vertices, got {len(v)}")
    seg = np.roll(v, -1, axis=0) - v
    length = np.linalg.norm(seg, axis=1)
    if np.any(length <= 1e-12 * np.ptp(v, axis=0).max()):
        raise GeometryError(f"polygon vertex {int(np.argmin(length))} is repeated: remove it")
    area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    if area < 0:
        raise GeometryError("polygon is clockwise (normals would point inward): reverse vertices")
    if (hit := _segments_intersect(v)) is not None:
        raise GeometryError(f"polygon is self-intersecting: edges {hit[0]} and {hit[1]} cross")
    region = _regions.PolygonRegion(v)
    if max_panel is not None:
        step = _positive("max_panel", max_panel)
        parts = np.maximum(1, np.ceil(length / step - 1e-9)).astype(int)
        v = np.concatenate([v[i] + np.arange(p)[:, None] / p * seg[i] for i, p in enumerate(parts)])
    k = len(v)
    elements = np.stack([np.arange(k), (np.arange(k) + 1) % k], axis=1)
    a, b = v[elements[:, 0]], v[elements[:, 1]]
    d = b - a
    ln = np.linalg.norm(d, axis=1)
    normals = np.stack([d[:, 1], -d[:, 0]], axis=1) / ln[:, None]
    return Boundary(
        kind="panel2d", nodes=(a + b) / 2, normals=normals, weights=ln, region=region,
        h=float(ln.max()), vertices=v, elements=elements,
    )  # fmt: skip


def trimesh(vertices, faces) -> Boundary:
    """Closed triangle mesh in 3-D (flat P0 triangles), faces counter-clockwise seen from outside.

    Args:
        vertices: ``(nv, 3)``.
        faces: vertex indices ``(nf, 3)``.

    Raises:
        GeometryError: open mesh, inconsistent or inward orientation, degenerate faces.
    """
    v = as_points("vertices", vertices, 3)
    try:
        f = np.asarray(faces)
    except (TypeError, ValueError) as e:
        raise InputError("faces must be an integer array of shape (nf, 3)") from e
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise InputError(f"faces must be an integer array of shape (nf, 3), got {f.shape}")
    if f.size == 0 or f.min() < 0 or f.max() >= len(v):
        raise InputError(f"faces must index vertices 0..{len(v) - 1}")
    _mesh.check_closed_mesh(v, f)
    return _triangles(v, f, _regions.MeshRegion(v, f))
