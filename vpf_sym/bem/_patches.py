"""Surface patches for N >= 4: cube-facet grids mapped onto hyperspheres, ellipsoids and boxes.

The boundary of the cube ``[-1, 1]^N`` has 2N facets; each is split into a grid of cells, and a map
``F`` takes facet points to the surface. Spheres and ellipsoids use the *equiangular* cube map
``w_j = tan(pi u_j / 4)``, ``F(u) = c + a * w / |w|`` (the gnomonic map ``w = u`` compresses the
facet corners by ``N^(N/2)`` in area, 216x at N = 6, which wrecks fixed-order quadrature on
coarse patches); boxes use the affine map. Each cell becomes one patch: node ``F(centre)``,
normal, measure, tensor Gauss rules (exact map, exact normal at every rule point) and the
self-integral of the fundamental solution by a pyramid rule. The cell itself (facet point of its
centre, half sizes, facet axis) is kept in :class:`PatchGeometry` so that near-field integrals
can subdivide it with the exact map (:mod:`._patch_quad`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpf_sym.bem.green import sphere_area
from vpf_sym.exceptions import GeometryError

_GAUSS_FAR = {4: 3}  # Gauss points per axis of the far-field rule by N (else 2): pairs
# closer than ~ETA diameters get the adaptive rule (_patch_quad), beyond it 2^(N-1) points err
# ~3e-3 per pair; at N = 5 the 3^4-point rule took 85 % of the assembly time for no accuracy
_GAUSS_NEAR = 3  # Gauss points per axis of a patch's refined rule (known-data deviation)
_GAUSS_SELF = {4: 6, 5: 5}  # per axis on the faces of the self-integral pyramids (else 4):
# the face integrand has poles at distance ~1 from faces of size 2, error ~ 2.4^(-2 g)
_GAUSS_T = 8  # Gauss points along the pyramid axis (smooth after the t^(N-2) cancellation)


def facet_cells(dim: int, counts: np.ndarray, k: int):
    """Cell centres ``(c, N-1)`` and half sizes ``(N-1,)`` of facet ``k`` of ``[-1, 1]^N``."""
    axes = [i for i in range(dim) if i != k]
    ticks = [(np.arange(counts[i]) + 0.5) * 2 / counts[i] - 1 for i in axes]
    centres = np.stack(np.meshgrid(*ticks, indexing="ij"), axis=-1).reshape(-1, dim - 1)
    half = np.array([1.0 / counts[i] for i in axes])
    return centres, half


class SphereMap:
    """Equiangular cube-surface map onto the ellipsoid ``c + a w/|w|``, ``w = tan(pi u / 4)``.

    Picklable (no closures): boundaries travel to worker processes with their solutions.
    """

    flat = False

    def __init__(self, center: np.ndarray, axes: np.ndarray):
        self.center = np.asarray(center, dtype=float)
        self.axes = np.asarray(axes, dtype=float)
        self.congruent = bool(np.all(self.axes == self.axes[0]))  # all 2N facets alike

    def surface(self, u: np.ndarray, k: np.ndarray | int) -> tuple[np.ndarray, ...]:
        """Points ``x (..., N)``, area density ``dS/du (...)`` and unit normals ``(..., N)``.

        ``u (..., N)`` are cube-surface points (``|u_k| = 1`` on facet ``k``). With
        ``w = tan(pi u / 4)``, ``omega = w/|w|``: ``dOmega = du_w / |w|^N`` (radial projection of
        the facet ``w_k = +-1``), ``dS = prod(a) |omega / a| dOmega`` (linear image of the unit
        sphere) and ``du_w = prod_{j != k} (pi/4)(1 + w_j^2) du``.
        """
        del k  # the formula is the same on every facet (w_k^2 = 1)
        w = np.tan(np.pi / 4 * u)
        rho = np.linalg.norm(w, axis=-1)
        om = w / rho[..., None]
        q = om / self.axes
        qn = np.linalg.norm(q, axis=-1)
        stretch = np.prod(np.pi / 4 * (1 + w * w), axis=-1) / (np.pi / 2)
        ds = np.prod(self.axes) * qn * stretch / rho ** u.shape[-1]
        return self.center + self.axes * om, ds, q / qn[..., None]


class BoxMap:
    """Affine map of facet k of ``[-1, 1]^N`` onto the face of the box ``[lower, upper]``."""

    flat = True
    congruent = False

    def __init__(self, lower: np.ndarray, upper: np.ndarray):
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.mid, self.half = (lo + hi) / 2, (hi - lo) / 2

    def surface(self, u: np.ndarray, k: np.ndarray | int) -> tuple[np.ndarray, ...]:
        """As :meth:`SphereMap.surface`; ``k``: facet axis (int or array over ``u.shape[:-1]``)."""
        kk = np.broadcast_to(np.asarray(k), u.shape[:-1])
        ds = np.prod(self.half) / self.half[kk]
        nrm = np.zeros(u.shape)
        side = np.take_along_axis(u, kk[..., None], axis=-1)
        np.put_along_axis(nrm, kk[..., None], np.sign(side), axis=-1)
        return self.mid + self.half * u, ds, nrm


def sphere_map(center: np.ndarray, axes: np.ndarray) -> SphereMap:
    """Facet map onto the ellipsoid with semi-axes ``axes`` (equal axes: a sphere)."""
    return SphereMap(center, axes)


def box_map(lower: np.ndarray, upper: np.ndarray) -> BoxMap:
    """Facet map onto the box ``[lower, upper]``."""
    return BoxMap(lower, upper)


@dataclass(frozen=True, eq=False)
class PatchGeometry:
    """The cells behind the patches of one boundary (for subdivision with the exact map).

    Attributes:
        fmap: :class:`SphereMap` or :class:`BoxMap`.
        centre: cube-surface point of each cell centre ``(n, N)`` (``centre[i, axis[i]] = +-1``).
        half: half sizes of each cell in cube coordinates ``(n, N)``, 0 along ``axis``.
        axis: facet axis of each cell ``(n,)``.
    """

    fmap: SphereMap | BoxMap
    centre: np.ndarray
    half: np.ndarray
    axis: np.ndarray

    def surface(self, u: np.ndarray, k: np.ndarray | int):
        """``fmap.surface``: points, area densities and normals at cube points ``u (..., N)``."""
        return self.fmap.surface(u, k)


def tensor_gauss(dim: int, g: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss-Legendre rule on ``[-1, 1]^dim``: points ``(g^dim, dim)``, weights."""
    x, w = np.polynomial.legendre.leggauss(g)
    pts = np.stack(np.meshgrid(*([x] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    wts = np.prod(np.stack(np.meshgrid(*([w] * dim), indexing="ij"), axis=-1), axis=-1).ravel()
    return pts, wts


def cell_rule(geom: PatchGeometry, idx: np.ndarray, g: int):
    """Tensor Gauss rule with ``g`` points per axis on cells ``idx``: ``(x, w, normals)``.

    Shapes ``(len(idx), g^(N-1), N)``, ``(len(idx), g^(N-1))``; weights include ``dS/du``.
    """
    dim = geom.centre.shape[1]
    gp, gw = tensor_gauss(dim - 1, g)
    c, h, k = geom.centre[idx], geom.half[idx], geom.axis[idx]
    full = np.zeros((len(idx), len(gw), dim))
    for a in range(dim):  # scatter the N-1 rule coordinates around the facet axis
        sel = k == a
        full[sel] = np.insert(gp, a, 0.0, axis=1)[None]
    u = c[:, None, :] + full * h[:, None, :]
    x, ds, nrm = geom.surface(u, k[:, None])
    vol = np.prod(np.where(h > 0, h, 1.0), axis=1)
    return x, ds * gw * vol[:, None], nrm


def self_single(geom: PatchGeometry, idx: np.ndarray) -> np.ndarray:
    """Integral of Phi over cells ``idx`` seen from their own nodes ``F(centre)``, ``(len(idx),)``.

    Pyramids in cube coordinates from the centre to each face of the cell: ``u = u_c + t p half``,
    ``p`` on a face of ``[-1, 1]^(N-1)``; the Jacobian ``t^(N-2)`` cancels ``Phi ~ t^(2-N)``,
    leaving an integrand smooth in ``t`` and on the face (tensor Gauss in both).
    """
    dim = geom.centre.shape[1]
    d1 = dim - 1
    c, h, k = geom.centre[idx], geom.half[idx], geom.axis[idx]
    tx, tw = np.polynomial.legendre.leggauss(_GAUSS_T)
    tx, tw = (tx + 1) / 2, tw / 2
    fp, fw = tensor_gauss(d1 - 1, _GAUSS_SELF.get(dim, 4))
    fast = _compiled_self(geom, c, h, k, fp, fw, tx, tw)
    if fast is not None:
        return fast
    xc = geom.surface(c, k)[0]
    vol = np.prod(np.where(h > 0, h, 1.0), axis=1)
    total = np.zeros(len(idx))
    for j in range(d1):
        for s in (-1.0, 1.0):
            p = np.insert(fp, j, s, axis=1)  # (f, N-1) on face j = s of the reference cell
            full = np.zeros((len(idx), len(fw), dim))
            for a in range(dim):
                full[k == a] = np.insert(p, a, 0.0, axis=1)[None]
            u = c[:, None, None, :] + tx[None, :, None, None] * full[:, None] * h[:, None, None]
            y, ds, _ = geom.surface(u, k[:, None, None])
            r2 = np.sum((y - xc[:, None, None, :]) ** 2, axis=3)
            integrand = tx[None, :, None] ** (dim - 2.0) * r2 ** (1.0 - dim / 2) * ds
            total += np.einsum("mtf,t,f->m", integrand, tw, fw) * vol
    return total / ((dim - 2) * sphere_area(dim))


def _compiled_self(geom: PatchGeometry, c, h, k, fp, fw, tx, tw) -> np.ndarray | None:
    """:func:`self_single` by the compiled maps (:func:`._jitpatch.self_single`, the same rule;
    ~10x faster: 6-D ur5 box level, 192 cells, 11 s -> ~1 s), or None (numba off, or a map
    without a compiled twin)."""
    from vpf_sym.bem import _fareval, _patch_quad

    jit = _fareval.kernels("_jitpatch")
    code = _patch_quad._map_code(geom.fmap)
    if jit is None or code is None or c.shape[1] < 4:
        return None
    cont = np.ascontiguousarray
    return jit.self_single(code[0], cont(code[1], dtype=float), cont(c, dtype=float),
                           cont(h, dtype=float), cont(k, dtype=np.int64), cont(fp), cont(fw),
                           cont(tx), cont(tw), sphere_area(c.shape[1]))


def cells(dim: int, counts: np.ndarray, fmap: SphereMap | BoxMap,
          orthant: bool = False) -> PatchGeometry:
    """The cells of all 2N facets (facet k = 0..N-1, side -1 then +1, grid order).

    ``orthant``: only the cells of the positive orthant of the cube (side +1, every tangent
    centre coordinate > 0; needs even ``counts`` so that no cell straddles ``u_j = 0``), the
    patches of a mirror-symmetric solve (:mod:`._mirror`).
    """
    if orthant and np.any(np.asarray(counts) % 2):
        raise GeometryError(
            "orthant patches need an even cell count on every axis, got "
            f"{np.asarray(counts).tolist()}"
        )
    centre, half, axis = [], [], []
    for k in range(dim):
        cen, hf = facet_cells(dim, counts, k)
        if orthant:
            cen = cen[np.all(cen > 0, axis=1)]
        for side in (1.0,) if orthant else (-1.0, 1.0):
            centre.append(np.insert(cen, k, side, axis=1))
            half.append(np.tile(np.insert(hf, k, 0.0), (len(cen), 1)))
            axis.append(np.full(len(cen), k))
    return PatchGeometry(fmap, np.concatenate(centre), np.concatenate(half), np.concatenate(axis))


def build_patches(dim: int, counts: np.ndarray, fmap: SphereMap | BoxMap,
                  orthant: bool = False) -> dict:
    """All patch data of a mapped cube-facet grid (see :class:`~vpf_sym.bem.Boundary`);
    ``orthant``: the positive-orthant cells only (see :func:`cells`)."""
    geom = cells(dim, counts, fmap, orthant)
    n = len(geom.axis)
    idx = np.arange(n)
    nodes, _, normals = geom.surface(geom.centre, geom.axis)
    fp, fw, fn = cell_rule(geom, idx, _GAUSS_FAR.get(dim, 2))
    npts, nw, nn = cell_rule(geom, idx, _GAUSS_NEAR)
    # size: longest image of a cell's mid-lines (its edge length on near-regular cells)
    size = np.zeros(n)
    for a in range(dim):
        step = np.zeros((n, dim))
        step[:, a] = geom.half[:, a]
        size = np.maximum(size, np.linalg.norm(
            geom.surface(geom.centre + step, geom.axis)[0]
            - geom.surface(geom.centre - step, geom.axis)[0], axis=1))  # fmt: skip
    if fmap.congruent:  # every facet is an image of facet 0 under a symmetry of the sphere
        facets = dim if orthant else 2 * dim
        per = n // facets
        s_self = np.tile(self_single(geom, idx[:per]), facets)
    else:
        s_self = self_single(geom, idx)
    return {
        "nodes": nodes,
        "normals": normals,
        "weights": nw.sum(axis=1),
        "quad_points": fp,
        "quad_weights": fw,
        "near_points": npts,
        "near_weights": nw,
        "quad_normals": np.empty((0, 0, 0)) if fmap.flat else fn,
        "near_normals": np.empty((0, 0, 0)) if fmap.flat else nn,
        "self_single": s_self,
        "h": float(size.max()),
        "geometry": geom,
    }
