"""Adaptive near-field quadrature on mapped patches (N >= 4).

For a target ``x`` and a patch (a cell of the cube surface mapped by ``F``), the cell is split
recursively into its ``2^(N-1)`` children (halving every cube coordinate, exact map) until each
piece ``P`` satisfies ``|x - F(centre P)| >= eta * diam(P)``; each accepted piece gets a tensor
Gauss rule. For an integrand analytic off ``x``, the Gauss error on a piece falls like
``rho^(-2g)`` with ``rho ~ 2 eta + sqrt(4 eta^2 + 1)`` (Bernstein ellipse of the pole): 4.2 at
eta = 1, i.e. ~3e-3 per piece at g = 2, ~2e-4 at g = 3; the whole integral errs less (most
pieces are farther than the threshold). The depth is capped (``MAX_LEVEL``): targets closer than
``diam / 2^MAX_LEVEL`` to a patch (evaluation very near the boundary) lose accuracy gradually.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from vpf_sym.bem import _kernels
from vpf_sym.bem._patches import PatchGeometry, tensor_gauss
from vpf_sym.bem.green import sphere_area

ETA = 1.0  # evaluation: accept a piece when its centre is >= ETA diameters from the target
ETA_NODES = {4: 0.5}  # assembly by N (else 0.7): targets are nodes, >= half a patch from any
# other patch. Measured flux errors: N = 4 (3^3-point pieces) 9e-5 at 0.5, 3e-5 at 0.7 for 2x
# the time; N = 5 (2^4) 1.9e-3 at 0.7, 3.3e-4 at 1.0 for 3x the time; N = 6 3.0e-4 at 0.7
MAX_LEVEL = {4: 4, 5: 3}  # subdivision depth cap by N (else 2): 2^(L (N-1)) pieces at most
LEAF_GAUSS = {4: 3}  # Gauss points per axis on a piece by N (else 2): at N = 5, 3^4 points
# gave flux error 1.2e-4 instead of 1.6e-3 for 5x the assembly time
CHUNK = 300_000  # (piece x rule point) entries per work block


def leaf_gauss(dim: int) -> int:
    """Gauss points per axis on accepted pieces (``LEAF_GAUSS``, else 2)."""
    return LEAF_GAUSS.get(dim, 2)


def eta_nodes(dim: int) -> float:
    """Acceptance ratio of the assembly (targets at nodes), see ``ETA_NODES``."""
    return ETA_NODES.get(dim, 0.7)


def reach(dim: int, eta: float = ETA) -> float:
    """Pairs with node distance below ``reach * size`` can need subdivision (``size`` as in
    ``_collocation._near_pairs``): the diagonal of a cell is ``sqrt(N-1)`` times its edge."""
    return eta * np.sqrt(dim - 1) * 1.25  # 1.25: the diagonal of curved cells is a bit longer


@lru_cache(maxsize=8)
def _tables(dim: int, g: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per facet axis k: child offsets ``(N, 2^(N-1), N)``, Gauss points ``(N, g^(N-1), N)``
    (0 along k) and the Gauss weights ``(g^(N-1),)``."""
    n1 = dim - 1
    signs = np.stack(np.meshgrid(*([[-1.0, 1.0]] * n1), indexing="ij"), -1).reshape(-1, n1)
    child = np.stack([np.insert(signs, k, 0.0, axis=1) for k in range(dim)])
    gp, gw = tensor_gauss(n1, g)
    pts = np.stack([np.insert(gp, k, 0.0, axis=1) for k in range(dim)])
    return child, pts, gw


def _split(geom: PatchGeometry, x, key, c, h, k, eta: float) -> np.ndarray:
    """True where a piece is closer to its target than ``eta`` diameters (one map evaluation
    per distinct piece)."""
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    cu, hu, ku = c[first], h[first], k[first]
    xc = geom.surface(cu, ku)[0]
    diam = np.linalg.norm(geom.surface(cu + hu, ku)[0] - geom.surface(cu - hu, ku)[0], axis=1)
    inv = inv.ravel()
    return np.sum((x - xc[inv]) ** 2, axis=1) < (eta * diam[inv]) ** 2


def _pieces(geom: PatchGeometry, x: np.ndarray, cols: np.ndarray, eta: float):
    """Accepted pieces per level: ``(pair, key, centre, half, axis)`` for pairs ``(x[i], cell
    cols[i])``; ``key`` names the piece (cell, child path), equal across targets."""
    dim = x.shape[1]
    child, _, _ = _tables(dim, leaf_gauss(dim))
    nc = child.shape[1]
    pid = np.arange(len(cols))
    key = cols.astype(np.int64)
    c, h, k = geom.centre[cols], geom.half[cols], geom.axis[cols]
    top = MAX_LEVEL.get(dim, 2)
    out = []
    for level in range(top + 1):
        if level == top:
            out.append((pid, key, c, h, k))
            break
        split = _split(geom, x[pid], key, c, h, k, eta)
        out.append((pid[~split], key[~split], c[~split], h[~split], k[~split]))
        if not split.any():
            break
        pid, key, c, h, k = pid[split], key[split], c[split], h[split], k[split]
        c = (c[:, None, :] + child[k] * h[:, None, :] / 2).reshape(-1, dim)
        h = np.repeat(h / 2, nc, axis=0)
        key = (key[:, None] * nc + np.arange(nc)).ravel()
        pid, k = np.repeat(pid, nc), np.repeat(k, nc)
    return out


def near_sums(
    geom: PatchGeometry,
    sign: float,
    x: np.ndarray,
    cols: np.ndarray,
    gradient: bool,
    eta: float = ETA,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """``S, K`` per pair ``(P,)`` and, with ``gradient``, their x-gradients ``(P, N)``.

    Pair ``i`` is target ``x[i] (P, N)`` and patch ``cols[i]``: ``S = int Phi(x - y) dS_y``,
    ``K = int d_nu_y Phi(x - y) dS_y`` with ``nu = sign * normal`` ([15]-[16], MATH.md §8). The
    target must not lie on the patch (self pairs are the pyramid rule's business).
    """
    dim = x.shape[1]
    area = sphere_area(dim)
    _, pts, gw = _tables(dim, leaf_gauss(dim))
    s = np.zeros(len(cols))
    k_ = np.zeros(len(cols))
    gs = np.zeros((len(cols), dim)) if gradient else None
    gk = np.zeros((len(cols), dim)) if gradient else None
    step = max(1, CHUNK // len(gw))
    for pid, key, c, h, kk in _pieces(geom, x, cols, eta):
        for lo in range(0, len(pid), step):
            sl = slice(lo, lo + step)
            ps = pid[sl]
            # the rule of each distinct piece once (many targets share the coarse pieces)
            _, first, inv = np.unique(key[sl], return_index=True, return_inverse=True)
            hu, ku = h[sl][first], kk[sl][first]
            yu, ds, nuu = geom.surface(c[sl][first][:, None, :] + pts[ku] * hu[:, None, :],
                                       ku[:, None])  # fmt: skip
            wu = ds * gw * np.prod(np.where(hu > 0, hu, 1.0), axis=1)[:, None] / area
            inv = inv.ravel()
            y, w, nu = yu[inv], wu[inv], nuu[inv]
            d = x[ps, None, :] - y
            r2 = np.einsum("pqi,pqi->pq", d, d)
            nd = sign * np.einsum("pqi,pqi->pq", d, nu)
            inv_r = _kernels._powers(r2, dim)[1]
            inv_r *= w  # w / (|S| r^N)
            s += np.bincount(ps, np.einsum("pq,pq->p", inv_r, r2), minlength=len(cols)) / (dim - 2)
            k_ += np.bincount(ps, np.einsum("pq,pq->p", inv_r, nd), minlength=len(cols))
            if gs is not None and gk is not None:
                # grad Phi = -(x-y) inv ; grad d_nu Phi = (nu - N nd (x-y)/r^2) inv
                a = -np.einsum("pq,pqi->pi", inv_r, d)
                b = sign * np.einsum("pq,pqi->pi", inv_r, nu) - np.einsum(
                    "pq,pqi->pi", dim * inv_r * nd / r2, d
                )
                for i in range(dim):
                    gs[:, i] += np.bincount(ps, a[:, i], minlength=len(cols))
                    gk[:, i] += np.bincount(ps, b[:, i], minlength=len(cols))
    return s, k_, gs, gk
