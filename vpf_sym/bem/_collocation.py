"""P0 collocation on flat triangles (3-D) and surface patches (N >= 4).

Each element carries a far-field rule (6-point degree-4 rule on triangles, the centroid on
patches). Element pairs closer than ``NEAR_FACTOR * h`` are integrated accurately instead: in
closed form on triangles (:mod:`._triangle`), with the refined tensor-Gauss rule on patches, and
the patch self-term of the single layer by the pyramid rule (:mod:`._patches`). The double-layer
diagonal is set by the row-sum identity ``(1/2 + K) 1 = 0`` (Gauss's flux theorem, [17] with
V = 1), exact for the continuous operator and cancelling most near-field quadrature error.

Patches with an exact geometry of a known map (spheres, ellipsoids, boxes, the parallel
surfaces of :mod:`._levelmaps`) assemble their columns in compiled kernels when numba is on
(:func:`fast_columns`): the far rule (:func:`._jitpatch.far_columns`), the adaptive near rule
and the known data's excess on the same pairs (:func:`._patch_quad._fast`), the same sums as
the NumPy path to rounding, ~4x faster at N = 5 (measured: res 3, 19 s -> 5 s) and with work
memory ``O(rows x elements)`` instead of ``O(rows x elements x rule points)``.
"""

from __future__ import annotations

import weakref

import numpy as np
from scipy.spatial import cKDTree

from vpf_sym.bem import _fareval, _kernels, _patch_quad
from vpf_sym.bem._patches import PatchGeometry
from vpf_sym.bem._triangle import triangle_terms
from vpf_sym.bem.boundary import Boundary
from vpf_sym.bem.green import sphere_area

NEAR_FACTOR = {"triangles": 2.0, "patches": 2.5}  # accurate rule below this many sizes h
# (patches: the adaptive rule may split pieces out to ~ETA sqrt(N-1) sizes, see _patch_quad)
PAIR_CHUNK = 200_000  # (pair x rule point) entries per near-field work block
DENSE_PAIRS = 1_000_000  # near-pair search by all distances up to this many (target, element)
# pairs, by k-d trees beyond. Measured (5-D box table, 11,680 targets x 513 patches, 0-0.5 % of
# pairs near): all distances 3-4 s, k-d trees 0.004-0.28 s per search; at 13 % near (10,260
# targets on the patches) 4.0 s against 4.8 s. Below 1e6 pairs either takes milliseconds.
_RULES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # _column_rules cache


def _near_pairs(b: Boundary, x: np.ndarray, factor: float) -> tuple[np.ndarray, np.ndarray]:
    # per-element size (twice the side of a square of equal measure, >= the diameter of a
    # near-regular element): small elements next to big ones keep few near pairs
    size = np.minimum(2.0 * b.weights ** (1.0 / (b.dim - 1)), b.h)
    if len(x) * b.size <= DENSE_PAIRS:  # all distances (fast when most pairs are near)
        rad2 = (factor * size) ** 2
        step = max(1, PAIR_CHUNK * 10 // (b.size * b.dim))  # ~16 MB of differences
        parts = []
        for lo in range(0, len(x), step):
            d = x[lo : lo + step, None, :] - b.nodes[None]
            r, c = np.nonzero(np.einsum("mni,mni->mn", d, d) < rad2)
            parts.append((r + lo, c))
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    found = cKDTree(x).sparse_distance_matrix(cKDTree(b.nodes), factor * b.h, output_type="ndarray")
    order = np.lexsort((found["j"], found["i"]))  # by target, then element
    rows, cols = found["i"][order].astype(int), found["j"][order].astype(int)
    keep = np.linalg.norm(x[rows] - b.nodes[cols], axis=1) < factor * size[cols]
    return rows[keep], cols[keep]


def _rule_sums(
    x: np.ndarray,
    pts: np.ndarray,
    w: np.ndarray,
    nu: np.ndarray,
    gradient: bool,
    flux: np.ndarray | None = None,
    value: np.ndarray | None = None,
):
    """Quadrature over one element per pair of Phi and d_nu Phi (and their x-gradients).

    With per-point densities ``flux, value (k, q)``, returns instead the representation sum
    ``int flux Phi - value d_nu Phi`` (and its gradient) as ``(s, None, gs, None)``.
    """
    dim = x.shape[1]
    area = sphere_area(dim)
    d = x[:, None, :] - pts
    nu = np.broadcast_to(nu[:, None, :], d.shape) if nu.ndim == 2 else nu  # per-point normals
    r2 = np.einsum("kqi,kqi->kq", d, d)
    r2 = np.where(r2 > 0, r2, np.inf)  # a rule point on the target: no contribution (N >= 3)
    nd = np.einsum("kqi,kqi->kq", d, nu)
    inv = r2 ** (-dim / 2) / area
    phi = _kernels.phi_of_r2(r2, dim, 1.0)
    if flux is not None and value is not None:
        wf, wv = w * flux, w * value
        s = np.sum(wf * phi - wv * nd * inv, axis=1)
        if not gradient:
            return s, None, None, None
        gs = -np.einsum("kq,kqi->ki", wf * inv, d)
        gs -= np.einsum("kq,kqi->ki", wv * inv, nu) - np.einsum(
            "kq,kqi->ki", wv * dim * nd * inv / r2, d
        )
        return s, None, gs, None
    s = np.sum(w * phi, axis=1)
    k = np.sum(w * nd * inv, axis=1)
    if not gradient:
        return s, k, None, None
    gs = -np.einsum("kq,kqi->ki", w * inv, d)
    gk = np.einsum("kq,kqi->ki", w * inv, nu) - np.einsum("kq,kqi->ki", w * dim * nd * inv / r2, d)
    return s, k, gs, gk


def _accurate(b: Boundary, sign: float, x: np.ndarray, cols: np.ndarray, gradient: bool):
    if b.kind == "triangles":
        tri = b.vertices[b.elements[cols]]
        i_s, om, g_s, g_om = triangle_terms(x, tri, b.normals[cols], gradient)
        c = 1 / (4 * np.pi)
        gk = None if g_om is None else sign * c * g_om
        return c * i_s, sign * c * om, None if g_s is None else c * g_s, gk
    if b.geometry is not None:  # patches: adaptive subdivision with the exact map
        return _patch_quad.near_sums(b.geometry, sign, x, cols, gradient)  # type: ignore[arg-type]
    return _rule_sums(
        x, b.near_points[cols], b.near_weights[cols], sign * b.point_normals(True)[cols], gradient
    )


def live_excess(excess: tuple | None) -> tuple | None:
    """``excess`` unless it is absent or all zero (data constant per element): then None."""
    if excess is None or not any(np.any(e) for e in excess):
        return None
    return excess


def near_pairs(b: Boundary, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Target/element index pairs ``(rows, cols)`` needing the accurate rule, sorted by row."""
    return _near_pairs(b, x, NEAR_FACTOR[b.kind])


def columns(
    b: Boundary,
    sign: float,
    x: np.ndarray,
    self_idx: np.ndarray,
    pairs: tuple[np.ndarray, np.ndarray] | None = None,
    excess: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Columns of S and K for the elements of ``b`` at targets ``x (m, N)``.

    ``pairs`` (from :func:`near_pairs` for these targets) avoids rebuilding the search tree.
    The K entries of self pairs are left at 0: the caller applies the row-sum identity.
    With ``excess`` (see :func:`evaluate`), also returns its representation sum ``(m,)`` from the
    same kernel matrices (else None).
    """
    if fast_columns(b):
        return _fast_columns(b, sign, x, self_idx, excess)
    m, dim = x.shape
    n, q = b.quad_weights.shape
    nu = sign * b.point_normals().reshape(-1, dim)
    g, dl = _kernels.point_matrices(x, b.quad_points.reshape(-1, dim), nu, 1.0)
    own = np.nonzero(self_idx >= 0)[0]
    if own.size and b.kind == "patches":  # odd Gauss orders: a far point on the node
        for mat in (g, dl):
            blk = mat.reshape(m, n, q)[own, self_idx[own]]
            mat.reshape(m, n, q)[own, self_idx[own]] = np.where(np.isfinite(blk), blk, 0.0)
    w = b.quad_weights.reshape(1, n, q)
    s_mat = np.einsum("mnq,nq->mn", g.reshape(m, n, q), w[0])
    k_mat = np.einsum("mnq,nq->mn", dl.reshape(m, n, q), w[0])
    if b.kind == "patches" and b.geometry is not None:  # every pair the adaptive rule splits
        pairs = _near_pairs(b, x, _patch_quad.reach(dim, _patch_quad.eta_nodes(dim)))
    rows, cols = near_pairs(b, x) if pairs is None else pairs
    corr = None
    excess = live_excess(excess)
    if excess is not None:
        corr = g @ (w[0] * excess[0]).ravel() - dl @ (w[0] * excess[1]).ravel()
        corr += _near_excess(b, sign, x, rows, cols, excess)
    is_self = cols == self_idx[rows]
    if b.kind == "patches" and b.geometry is not None:
        keep = ~is_self
        geom: PatchGeometry = b.geometry  # type: ignore[assignment]
        eta = _patch_quad.eta_nodes(dim)
        xs, cs = x[rows[keep]], cols[keep]
        s_near, k_near, _, _ = _patch_quad.near_sums(geom, sign, xs, cs, False, eta)
        s_mat[rows[keep], cols[keep]] = s_near
        k_mat[rows[keep], cols[keep]] = k_near
        s_mat[rows[is_self], cols[is_self]] = b.self_single[cols[is_self]]
    elif b.kind == "patches":
        keep = ~is_self
        s_near, k_near, _, _ = _accurate(b, sign, x[rows[keep]], cols[keep], False)
        s_mat[rows[keep], cols[keep]] = s_near
        k_mat[rows[keep], cols[keep]] = k_near
        s_mat[rows[is_self], cols[is_self]] = b.self_single[cols[is_self]]
    else:
        s_near, k_near, _, _ = _accurate(b, sign, x[rows], cols, False)
        s_mat[rows, cols] = s_near
        k_mat[rows, cols] = k_near
    k_mat[rows[is_self], cols[is_self]] = 0.0
    return s_mat, k_mat, corr


def fast_columns(b: Boundary) -> bool:
    """True when :func:`columns` of ``b`` runs in compiled kernels (patches with an exact
    geometry of a known map, numba on): its work memory is then ``O(rows x elements)``."""
    geom = getattr(b, "geometry", None)
    return b.kind == "patches" and geom is not None and _patch_quad._prepared(geom) is not None


def _column_rules(b: Boundary, sign: float, excess: tuple | None) -> tuple:
    """Kernel arguments of :func:`_fast_columns` (cached per boundary and data)."""
    key = (sign, None if excess is None else id(excess))
    per = _RULES.setdefault(b, {})
    hit = per.get(key)
    if hit is not None and hit[0] is excess:
        return hit[1]
    dim = b.dim
    n = b.size
    area = sphere_area(dim)
    c = np.ascontiguousarray
    far = (c(b.quad_points.transpose(1, 2, 0)), c(b.point_normals().transpose(1, 2, 0)),
           c((b.quad_weights / area).T))  # fmt: skip
    if excess is None:
        ex: tuple = (np.empty((0, n)), np.empty((0, n)))
        rule = None
    else:
        ex = (c(excess[0].T), c(excess[1].T))
        rule = (np.concatenate([b.quad_points, b.near_points], axis=1),
                np.concatenate([-b.quad_weights, b.near_weights], axis=1),
                np.concatenate([b.point_normals(), b.point_normals(True)], axis=1),
                np.concatenate([excess[0], excess[2]], axis=1),
                np.concatenate([excess[1], excess[3]], axis=1))  # fmt: skip
    args = (far, ex, rule)
    per.clear()  # one data set at a time (the current solve)
    per[key] = (excess, args)
    return args


def release(b: Boundary) -> None:
    """Drops the cached kernel arguments of :func:`_column_rules` (end of an assembly)."""
    _RULES.pop(b, None)


def _fast_columns(b, sign, x, self_idx, excess):
    """:func:`columns` by the compiled kernels: far rule (:func:`._jitpatch.far_columns`) and
    the adaptive rule of :mod:`._patch_quad` on every pair it may split, the excess's near
    rule minus its far rule on the same pairs (as :func:`_near_excess`)."""
    m, dim = x.shape
    n = b.size
    excess = live_excess(excess)
    (fy, fn, fw), (ef, ev), rule = _column_rules(b, sign, excess)
    jit = _fareval.kernels("_jitpatch")
    assert jit is not None
    s_mat, k_mat, corr = np.empty((m, n)), np.empty((m, n)), np.zeros(m)
    x = np.ascontiguousarray(x, dtype=float)
    cuts = np.linspace(0, m, min(m, _fareval._threads()) + 1).astype(int)

    def run(i: int) -> None:
        lo, hi = cuts[i], cuts[i + 1]
        jit.far_columns(x[lo:hi], fy, fn, fw, ef, ev, sign, s_mat[lo:hi], k_mat[lo:hi],
                        corr[lo:hi])  # fmt: skip

    _fareval.run_parallel(len(cuts) - 1, run)
    geom = b.geometry
    eta = _patch_quad.eta_nodes(dim)
    rows, cols = _near_pairs(b, x, _patch_quad.reach(dim, eta))
    is_self = cols == self_idx[rows]
    res = _patch_quad._fast(geom, sign, x, rows, cols, False, eta, rule, adapt=~is_self)
    assert res is not None
    out, xout = res
    keep = ~is_self
    s_mat[rows[keep], cols[keep]] = out[keep, 0]
    k_mat[rows[keep], cols[keep]] = out[keep, 1]
    s_mat[rows[is_self], cols[is_self]] = b.self_single[cols[is_self]]
    k_mat[rows[is_self], cols[is_self]] = 0.0
    if excess is None:
        return s_mat, k_mat, None
    assert xout is not None
    return s_mat, k_mat, corr + np.bincount(rows, xout[:, 0], minlength=m)


def _near_excess(b, sign, x, rows, cols, excess) -> np.ndarray:
    """Near pairs: the excess's near rule minus its far rule, summed per target ``(m,)``."""
    pts = np.concatenate([b.quad_points, b.near_points], axis=1)
    wts = np.concatenate([-b.quad_weights, b.near_weights], axis=1)
    nrm = np.concatenate([b.point_normals(), b.point_normals(True)], axis=1)
    fr = np.concatenate([excess[0], excess[2]], axis=1)
    vr = np.concatenate([excess[1], excess[3]], axis=1)
    add = np.empty(rows.size)
    step = max(1, PAIR_CHUNK // pts.shape[1])
    for lo in range(0, rows.size, step):
        sl = slice(lo, lo + step)
        cs = cols[sl]
        add[sl] = _rule_sums(x[rows[sl]], pts[cs], wts[cs], sign * nrm[cs], False,
                             fr[cs], vr[cs])[0]  # fmt: skip
    return np.bincount(rows, add, minlength=len(x))


def evaluate(
    b: Boundary,
    sign: float,
    x: np.ndarray,
    flux: np.ndarray,
    value: np.ndarray,
    gradient: bool,
    origin: np.ndarray,
    excess: tuple | None = None,
    pairs: tuple[np.ndarray, np.ndarray] | None = None,
    cache: dict | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Contribution of the elements of ``b`` to [15] (and [16]) at targets ``x (m, N)``.

    Element constants ``flux, value (n,)`` (closed-form / refined near field), plus, if given,
    ``excess = (flux_far, value_far, flux_near, value_near)``: known data minus the constants at
    the far (``(n, q)``) and near (``(n, p)``) rule points. Without ``pairs`` the compiled
    kernels of :mod:`._fareval` are used when available (``cache``: see there): entirely for
    triangles and plain patches; for patches with an exact ``geometry`` (near rule
    :func:`_accurate`, adaptive) the far rule only, the near pairs then as below.
    """
    excess = live_excess(excess)
    n, q = b.quad_weights.shape
    if pairs is None:  # compiled kernels: same sums fused per target (see _fareval)
        own = b.kind == "patches" and getattr(b, "geometry", None) is not None
        near = near_pairs(b, x) if own else None
        fast = _fareval.element_sums(
            b, sign, x, flux, value, gradient, origin, excess, NEAR_FACTOR[b.kind], cache, near
        )
        if fast is not None and near is None:
            return fast
        if fast is not None and near is not None:
            rule = None
            if excess is not None:
                rule = (b.near_points, b.near_weights, b.point_normals(True), *excess[2:])
            extra = _patch_quad.target_sums(
                b.geometry,  # type: ignore[arg-type]
                sign,
                x,
                near,
                flux,
                value,
                gradient,
                rule,
                cache=cache,
            )
            if extra is not None:  # the near pairs by the compiled adaptive rule
                val, grad = fast
                val += extra[0]
                if grad is not None and extra[1] is not None:
                    grad += extra[1]
                return val, grad
            return _add_near(b, sign, x, flux, value, gradient, near, rule, *fast)
    dim = x.shape[1]
    wq = b.quad_weights
    fq = np.repeat(flux, q) if excess is None else (flux[:, None] + excess[0]).ravel()
    vq = np.repeat(value, q) if excess is None else (value[:, None] + excess[1]).ravel()
    val, grad = _kernels.point_sums(
        x - origin, b.quad_points.reshape(-1, dim) - origin,
        sign * b.point_normals().reshape(-1, dim), wq.ravel() * fq, wq.ravel() * vq, 1.0, gradient,
        b.kind == "patches",  # odd Gauss orders put a far point on the node (a self pair)
    )  # fmt: skip
    # replace the far rule on near pairs: constants in closed form, excess on the near rule;
    # the far rule (negative weights) and the excess's near rule are one merged rule
    pts, wts, nrm = b.quad_points, -wq, b.point_normals()
    fr, vr = fq.reshape(n, q), vq.reshape(n, q)
    if excess is not None:
        pts = np.concatenate([pts, b.near_points], axis=1)
        wts = np.concatenate([wts, b.near_weights], axis=1)
        nrm = np.concatenate([nrm, b.point_normals(True)], axis=1)
        fr = np.concatenate([fr, excess[2]], axis=1)
        vr = np.concatenate([vr, excess[3]], axis=1)
    near = near_pairs(b, x) if pairs is None else pairs
    return _add_near(b, sign, x, flux, value, gradient, near, (pts, wts, nrm, fr, vr), val, grad)


def _add_near(b, sign, x, flux, value, gradient, pairs, rule, val, grad):
    """Adds to ``val, grad`` the near pairs: :func:`_accurate` for the element constants plus
    the per-point ``rule = (points, weights, normals, flux, value)`` (each ``(n, r, ...)``;
    None: no rule), summed per target."""
    rows, cols = pairs
    if rows.size == 0:
        return val, grad
    dim = x.shape[1]
    add = np.empty(rows.size)
    gadd = np.empty((rows.size, dim)) if gradient else None
    step = max(1, PAIR_CHUNK // (1 if rule is None else rule[0].shape[1]))  # cache-sized
    for lo in range(0, rows.size, step):
        sl = slice(lo, lo + step)
        xs, cs = x[rows[sl]], cols[sl]
        s_, k_, gs, gk = _accurate(b, sign, xs, cs, gradient)
        add[sl] = s_ * flux[cs] - k_ * value[cs]
        if gadd is not None:
            gadd[sl] = gs * flux[cs, None] - gk * value[cs, None]  # type: ignore[operator]
        if rule is not None:
            pts, wts, nrm, fr, vr = rule
            es, _, egs, _ = _rule_sums(
                xs, pts[cs], wts[cs], sign * nrm[cs], gradient, fr[cs], vr[cs]
            )  # fmt: skip
            add[sl] += es
            if gadd is not None:
                gadd[sl] += egs
    val += np.bincount(rows, add, minlength=len(x))
    if grad is not None and gadd is not None:
        for i in range(dim):
            grad[:, i] += np.bincount(rows, gadd[:, i], minlength=len(x))
    return val, grad
