"""Surface patches for N >= 4: cube-facet grids mapped onto hyperspheres, ellipsoids and boxes.

The boundary of the cube ``[-1, 1]^N`` has 2N facets; each is split into a grid of cells, and a map
``F`` takes facet points to the surface (radial projection for spheres and ellipsoids, an affine
map for boxes). Each cell becomes one patch: node ``F(centre)``, normal, measure and tensor
Gauss rules (exact map, with the exact normal at every rule point: the double-layer kernel needs
it, a centre normal costs an O(h) error across boundaries), plus the self-integral of the
fundamental solution over the tangent cell.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vpf_sym.bem.green import sphere_area

MapFn = Callable[[np.ndarray, int, int], tuple[np.ndarray, np.ndarray, np.ndarray]]
_GAUSS_FAR = {4: 3, 5: 3}  # Gauss points per axis of the far-field rule by N (else 2): 3^(N-1)
# points cut the cross-boundary and evaluation error ~5x at N = 4, 5; 3^5 at N >= 6 cost too much
_GAUSS_NEAR = 3  # Gauss points per axis of a patch's refined (near-field) rule
_GAUSS_SELF = 4  # Gauss points per axis on the faces of the self-integral pyramids
_GAUSS_T = 6  # Gauss points along the pyramid axis (curved self-integral)


def facet_cells(dim: int, counts: np.ndarray, k: int):
    """Cell centres ``(c, N-1)`` and half sizes ``(N-1,)`` of facet ``k`` of ``[-1, 1]^N``."""
    axes = [i for i in range(dim) if i != k]
    ticks = [(np.arange(counts[i]) + 0.5) * 2 / counts[i] - 1 for i in axes]
    centres = np.stack(np.meshgrid(*ticks, indexing="ij"), axis=-1).reshape(-1, dim - 1)
    half = np.array([1.0 / counts[i] for i in axes])
    return centres, half


class _Map:
    """A facet map with a flag: are all 2N facets congruent (equal axes)?"""

    def __init__(self, fn, congruent: bool, flat: bool):
        self.fn, self.congruent, self.flat = fn, congruent, flat

    def __call__(self, u: np.ndarray, k: int, side: int):
        return self.fn(u, k, side)


def sphere_map(center: np.ndarray, axes: np.ndarray) -> MapFn:
    """Map ``u`` on facet (k, side) to the ellipsoid ``center + axes * p/|p|``; axes may be equal.

    Returns ``(x (m, N), J (m, N, N-1), normal (m, N))`` where J = dx/du.
    """

    def fn(u: np.ndarray, k: int, side: int):
        dim = u.shape[1] + 1
        p = np.insert(u, k, float(side), axis=1)
        rho = np.linalg.norm(p, axis=1)
        ph = p / rho[:, None]
        proj = (np.eye(dim)[None] - ph[:, :, None] * ph[:, None, :]) / rho[:, None, None]
        jac = np.delete(proj, k, axis=2) * axes[None, :, None]
        nrm = ph / axes
        return center + axes * ph, jac, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)

    return _Map(fn, bool(np.all(axes == axes[0])), False)


def box_map(lower: np.ndarray, upper: np.ndarray) -> MapFn:
    """Affine map of facet (k, side) of ``[-1, 1]^N`` onto the box face."""
    mid, half = (lower + upper) / 2, (upper - lower) / 2

    def fn(u: np.ndarray, k: int, side: int):
        m, dim = u.shape[0], u.shape[1] + 1
        p = np.insert(u, k, float(side), axis=1)
        jac = np.broadcast_to(np.delete(np.diag(half), k, axis=1), (m, dim, dim - 1))
        nrm = np.zeros((m, dim))
        nrm[:, k] = side
        return mid + half * p, jac, nrm

    return _Map(fn, False, True)


def _gram(jac: np.ndarray) -> np.ndarray:
    return np.sqrt(np.linalg.det(np.einsum("mij,mik->mjk", jac, jac)))


def _tensor_gauss(dim: int, g: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(g)
    pts = np.stack(np.meshgrid(*([x] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    wts = np.prod(np.stack(np.meshgrid(*([w] * dim), indexing="ij"), axis=-1), axis=-1).ravel()
    return pts, wts


def self_single(jac: np.ndarray) -> np.ndarray:
    """Integral of Phi(|J s|) Gram(J) over s in [-1, 1]^(N-1), per patch ``J (m, N, N-1)``.

    Pyramids from the centre to each face of the reference cell: with ``s = t p``, ``p`` on the
    face, the radial integral is exact (``int_0^1 t^(2-N) t^(N-2) dt = 1``), leaving a smooth
    integral over the (N-2)-dimensional face done with tensor Gauss.
    """
    m, dim, d1 = jac.shape
    fp, fw = _tensor_gauss(d1 - 1, _GAUSS_SELF)
    total = np.zeros(m)
    for k in range(d1):
        for side in (-1.0, 1.0):
            p = np.insert(fp, k, side, axis=1)  # (q, N-1)
            r = np.linalg.norm(np.einsum("mij,qj->mqi", jac, p), axis=2)
            total += (r ** (2.0 - dim)) @ fw
    return total * _gram(jac) / ((dim - 2) * sphere_area(dim))


def curved_self_single(
    fmap: MapFn, k: int, side: int, centres: np.ndarray, half: np.ndarray
) -> np.ndarray:
    """Self-integral of Phi over the *curved* patches of facet (k, side), from their centres.

    Pyramids in parameter space: ``u = u_c + t p half`` with ``p`` on a face of ``[-1, 1]^(N-1)``;
    ``t^(N-2) Phi(|F(u) - F(u_c)|) Gram(u)`` is smooth in t, so Gauss in t and on the face.
    """
    dim = centres.shape[1] + 1
    xc = fmap(centres, k, side)[0]
    tx, tw = np.polynomial.legendre.leggauss(_GAUSS_T)
    tx, tw = (tx + 1) / 2, tw / 2
    fp, fw = _tensor_gauss(dim - 2, _GAUSS_SELF if dim <= 4 else _GAUSS_SELF - 1)
    total = np.zeros(len(centres))
    for j in range(dim - 1):
        for s in (-1.0, 1.0):
            p = np.insert(fp, j, s, axis=1)  # (f, N-1)
            u = centres[:, None, None, :] + tx[None, :, None, None] * p[None, None] * half
            y, jac, _ = fmap(u.reshape(-1, dim - 1), k, side)
            g = _gram(jac * half[None, None, :]).reshape(u.shape[:3])
            r = np.linalg.norm(y.reshape(*u.shape[:3], dim) - xc[:, None, None, :], axis=3)
            integrand = tx[None, :, None] ** (dim - 2.0) * r ** (2.0 - dim) * g
            total += np.einsum("mtf,t,f->m", integrand, tw, fw)
    return total / ((dim - 2) * sphere_area(dim))


def build_patches(dim: int, counts: np.ndarray, fmap: MapFn) -> dict[str, np.ndarray | float]:
    """All patch data of a mapped cube-facet grid (see :class:`~vpf_sym.bem.Boundary`)."""
    gp, gw = _tensor_gauss(dim - 1, _GAUSS_NEAR)
    fp, fw = _tensor_gauss(dim - 1, _GAUSS_FAR.get(dim, 2))
    keys = ("x", "n", "jac", "np", "nw", "nn", "h", "s", "fp", "fw", "fn")
    out: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    flat = getattr(fmap, "flat", True)
    congruent = getattr(fmap, "congruent", False)
    shared = None
    for k in range(dim):
        centres, half = facet_cells(dim, counts, k)
        for side in (-1, 1):
            x, jac, nrm = fmap(centres, k, side)
            jac = jac * half[None, None, :]
            sub = (centres[:, None, :] + gp[None] * half).reshape(-1, dim - 1)
            xs, js, ns = fmap(sub, k, side)
            ws = _gram(js * half[None, None, :]).reshape(len(centres), -1) * gw
            out["nn"].append(ns.reshape(len(centres), -1, dim))
            out["x"].append(x)
            out["n"].append(nrm)
            out["jac"].append(jac)
            out["np"].append(xs.reshape(len(centres), -1, dim))
            out["nw"].append(ws)
            sub = (centres[:, None, :] + fp[None] * half).reshape(-1, dim - 1)
            xs, js, ns = fmap(sub, k, side)
            out["fn"].append(ns.reshape(len(centres), -1, dim))
            out["fp"].append(xs.reshape(len(centres), -1, dim))
            out["fw"].append(_gram(js * half[None, None, :]).reshape(len(centres), -1) * fw)
            out["h"].append(2 * np.linalg.norm(jac, axis=1).max(axis=1))
            if flat:
                out["s"].append(self_single(jac))
            elif congruent:
                if shared is None:
                    shared = curved_self_single(fmap, k, side, centres, half)
                out["s"].append(shared)
            else:
                out["s"].append(curved_self_single(fmap, k, side, centres, half))
    near_w = np.concatenate(out["nw"])
    nodes = np.concatenate(out["x"])
    return {
        "nodes": nodes,
        "normals": np.concatenate(out["n"]),
        "weights": near_w.sum(axis=1),
        "quad_points": np.concatenate(out["fp"]),
        "quad_weights": np.concatenate(out["fw"]),
        "near_points": np.concatenate(out["np"]),
        "near_weights": near_w,
        "quad_normals": np.concatenate(out["fn"]),
        "near_normals": np.concatenate(out["nn"]),
        "self_single": np.concatenate(out["s"]),
        "h": float(np.concatenate(out["h"]).max()),
    }
