"""Adaptive near-field quadrature on mapped patches (N >= 4).

For a target ``x`` and a patch (a cell of the cube surface mapped by ``F``), the cell is split
recursively into its ``2^(N-1)`` children (halving every cube coordinate, exact map) until each
piece ``P`` satisfies ``|x - F(centre P)| >= eta * diam(P)``; each accepted piece gets a tensor
Gauss rule. For an integrand analytic off ``x``, the Gauss error on a piece falls like
``rho^(-2g)`` with ``rho ~ 2 eta + sqrt(4 eta^2 + 1)`` (Bernstein ellipse of the pole): 4.2 at
eta = 1, i.e. ~3e-3 per piece at g = 2, ~2e-4 at g = 3; the whole integral errs less (most
pieces are farther than the threshold). The depth is capped (``MAX_LEVEL``): targets closer than
``diam / 2^MAX_LEVEL`` to a patch (evaluation very near the boundary) lose accuracy gradually.

Two implementations of the same sums: the compiled kernels of :mod:`._jitpatch` (numba, used
when :func:`._fareval.kernels` allows and the map is one of the four known ones) and the NumPy
path below (reference, ``VPF_SYM_JIT=0``, and any other map); they agree to rounding. The
compiled path keeps per geometry the level-0 rule of every patch (points, weights, normals:
level 0 of the NumPy path, mapped once at the first call, i.e. during assembly) so that pairs
accepted whole map nothing, and it subdivides each patch once for all the targets near it (a
piece is mapped once, its rule summed for every target that accepts it). Measured on shells
(V and grad V, 1,000 points 1.1 < r < 1.9, loaded 2-core machine): 13x the NumPy speed at
N = 4 (432 unknowns) and N = 5 (1,620), 40x at N = 6 (768); the cost left is the deep pieces
(few targets each): their mapping and one fused pass per target and rule point.
"""

from __future__ import annotations

import weakref
from functools import lru_cache

import numpy as np

from vpf_sym.bem import _fareval, _kernels, _levelmaps
from vpf_sym.bem._patches import BoxMap, PatchGeometry, SphereMap, tensor_gauss
from vpf_sym.bem.green import sphere_area

ETA = 1.0  # evaluation: accept a piece when its centre is >= ETA diameters from the target
ETA_NODES = {4: 0.5}  # assembly by N (else 0.7): targets are nodes, >= half a patch from any
# other patch. Measured flux errors: N = 4 (3^3-point pieces) 9e-5 at 0.5, 3e-5 at 0.7 for 2x
# the time; N = 5 (2^4) 1.9e-3 at 0.7, 3.3e-4 at 1.0 for 3x the time; N = 6 3.0e-4 at 0.7
MAX_LEVEL = {4: 4, 5: 3}  # subdivision depth cap by N (else 2): 2^(L (N-1)) pieces at most
LEAF_GAUSS = {4: 3}  # Gauss points per axis on a piece by N (else 2): at N = 5, 3^4 points
# gave flux error 1.2e-4 instead of 1.6e-3 for 5x the assembly time
CHUNK = 300_000  # (piece x rule point) entries per work block
# compiled path: per-geometry kernel arguments (level-0 rules), alive as long as the geometry
_PREPARED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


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


def _map_code(fmap) -> tuple[int, np.ndarray] | None:
    """Kind and parameter vector of a facet map for :func:`._jitmaps._surface` (None: the map
    has no compiled twin; exact types only, a subclass may change ``surface``)."""
    t = type(fmap)
    if t is SphereMap:
        return 0, np.concatenate([fmap.center, fmap.axes])
    if t is BoxMap:
        return 1, np.concatenate([fmap.mid, fmap.half])
    if t is _levelmaps.RoundedBoxMap:
        return 2, np.concatenate([fmap.mid, fmap.half, fmap.b, [fmap.r]])
    if t is _levelmaps.ParallelEllipsoidMap:
        return 3, np.concatenate([fmap.center, fmap.axes, [fmap.s]])
    return None


def _prepared(geom: PatchGeometry):
    """``(kernels, args)`` of the compiled path for ``geom`` (cached), or None (unavailable)."""
    jit = _fareval.kernels("_jitpatch")
    code = _map_code(geom.fmap)
    if jit is None or code is None:
        return None
    args = _PREPARED.get(geom)
    if args is None:
        dim = geom.centre.shape[1]
        child, pts, gw = _tables(dim, leaf_gauss(dim))
        c, h, k = geom.centre, geom.half, geom.axis
        node = geom.surface(c, k)[0]
        diam0 = np.linalg.norm(geom.surface(c + h, k)[0] - geom.surface(c - h, k)[0], axis=1)
        y, ds, nu = geom.surface(c[:, None, :] + pts[k] * h[:, None, :], k[:, None])
        w = ds * gw * np.prod(np.where(h > 0, h, 1.0), axis=1)[:, None] / sphere_area(dim)
        nu = np.broadcast_to(nu, y.shape)
        gx = np.polynomial.legendre.leggauss(leaf_gauss(dim))[0]
        gidx = np.abs(pts[..., None] - gx).argmin(axis=-1)  # node index per coordinate
        cont = np.ascontiguousarray
        args = (code[0], cont(code[1], dtype=float), cont(c, dtype=float), cont(h, dtype=float),
                cont(k, dtype=np.int64), cont(node), cont(diam0), cont(y.transpose(0, 2, 1)),
                cont(w), cont(nu.transpose(0, 2, 1)),
                cont(child), cont(pts), cont(gw), cont(gx), cont(gidx, dtype=np.int64),
                sphere_area(dim))  # fmt: skip
        _PREPARED[geom] = args
    return jit, args


def _fast(geom, sign, x, prow, cols, gradient, eta, rule=None, adapt=None, cache=None):
    """Compiled adaptive sums for pairs ``(x[prow[i]], cols[i])``, or None (unavailable).

    Returns ``out (P, 2 + 2N)`` (``S, K, grad S, grad K`` per pair; 0 where ``adapt (P,)`` is
    False) and, with ``rule`` (see :func:`target_sums`), ``xout (P, 1 + N)``: the excess sums
    per pair (else None). ``cache``: see :func:`target_sums`.
    """
    prep = _prepared(geom)
    if prep is None:
        return None
    jit, args = prep
    dim = x.shape[1]
    n = len(geom.axis)
    p = len(cols)
    order = np.argsort(cols, kind="stable")
    pptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=n))]).astype(np.int64)
    prow_s = np.ascontiguousarray(prow[order], dtype=np.int64)
    adapt_s = np.ones(p, dtype=np.bool_) if adapt is None else np.ascontiguousarray(adapt[order])
    cont = np.ascontiguousarray
    # the normals (rule[2]) follow from the points; flat boundaries rebuild them per call
    key = ("patch rule", sign, None if rule is None else tuple(id(rule[i]) for i in (0, 1, 3, 4)))
    ex = None if cache is None else cache.get(key)
    if ex is None:
        if rule is None:
            ey, en, ew = np.empty((n, dim, 0)), np.empty((n, dim, 0)), np.empty((n, 0))
            ef = ev = ew
        else:
            pts, wts, nrm, ef, ev = rule
            ey, en, ew = pts.transpose(0, 2, 1), nrm.transpose(0, 2, 1), wts / sphere_area(dim)
        ex = (cont(ey, dtype=float), cont(ew, dtype=float), cont(en, dtype=float),
              cont(ef, dtype=float), cont(ev, dtype=float))  # fmt: skip
        if cache is not None:
            cache[key] = ex
    out = np.empty((p, 2 + 2 * dim))
    xout = np.empty((p, 1 + dim)) if rule is not None else np.empty((0, 1 + dim))
    x = cont(x, dtype=float)
    top = MAX_LEVEL.get(dim, 2)
    # patch ranges of ~equal pair counts, a few per thread (dynamic balance)
    parts = 4 * _fareval._threads()
    cuts = np.unique(np.searchsorted(pptr, np.linspace(0, p, parts + 1)[1:-1]))
    bounds = np.concatenate([[0], cuts, [n]]).astype(int)

    def run(i: int) -> None:
        jit.patch_sums(int(bounds[i]), int(bounds[i + 1]), pptr, prow_s, adapt_s, x, sign,
                       eta**2, top,
                       *args, gradient, *ex, out, xout)  # fmt: skip

    _fareval.run_parallel(len(bounds) - 1, run)
    inv = np.empty(p, dtype=np.int64)
    inv[order] = np.arange(p)
    return out[inv], (xout[inv] if rule is not None else None)


def target_sums(
    geom: PatchGeometry,
    sign: float,
    x: np.ndarray,
    pairs: tuple[np.ndarray, np.ndarray],
    flux: np.ndarray,
    value: np.ndarray,
    gradient: bool,
    rule: tuple | None = None,
    eta: float = ETA,
    cache: dict | None = None,
) -> tuple[np.ndarray, np.ndarray | None] | None:
    """Near-pair part of [15]-[16] at targets ``x (m, N)`` by the compiled kernels, or None.

    ``pairs = (rows, cols)``: ``V_i = sum flux_e S_ie - value_e K_ie`` (and the gradient
    ``(m, N)``) over the pairs of target ``i``, :func:`near_sums` rules; ``rule = (points,
    weights, normals, flux, value)`` (each ``(n, p, ...)``) adds the known data's excess
    ``int flux Phi - value d_nu Phi`` on that fixed rule per pair (None: nothing).
    """
    rows, cols = pairs
    m, dim = x.shape
    res = _fast(geom, sign, x, rows, cols, gradient, eta, rule, cache=cache)
    if res is None:
        return None
    out, xout = res
    add = flux[cols] * out[:, 0] - value[cols] * out[:, 1]
    if xout is not None:
        add += xout[:, 0]
    val = np.bincount(rows, add, minlength=m)
    if not gradient:
        return val, None
    gadd = flux[cols, None] * out[:, 2 : 2 + dim] - value[cols, None] * out[:, 2 + dim :]
    if xout is not None:
        gadd += xout[:, 1:]
    grad = np.stack([np.bincount(rows, gadd[:, i], minlength=m) for i in range(dim)], axis=1)
    return val, grad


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
    ``eta``: acceptance ratio. Compiled kernels when available (:func:`_fast`), else NumPy.
    """
    dim = x.shape[1]
    fast = _fast(geom, sign, x, np.arange(len(cols)), cols, gradient, eta)
    if fast is not None:
        out = fast[0]
        if not gradient:
            return out[:, 0].copy(), out[:, 1].copy(), None, None
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2 : 2 + dim], out[:, 2 + dim :]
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
