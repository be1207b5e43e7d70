"""Fast interior evaluation of [15]-[16]: compiled kernels when numba is installed.

The compiled kernels (:mod:`._jitrules`, :mod:`._jit2d`; the adaptive N-D patch rule is
:mod:`._jitpatch`, called from :mod:`._patch_quad`) evaluate the same discrete sums as the
NumPy paths of :mod:`._collocation`, :mod:`._panels2d` and :mod:`._close2d` (same rules, same
near/far split), fused per target so that no ``(points x sources)`` array is formed: about
1.5 ns per (target, rule point) pair in 3-D instead of ~10 passes over memory. They are used when
``numba`` imports and the environment variable ``VPF_SYM_JIT`` is not ``0``; otherwise every
function here returns None and the callers use their NumPy path. The first call in a fresh
environment compiles the kernels (a few seconds, then cached on disk by numba).

The kernels release the GIL: targets are split into blocks run on a small thread pool
(``VPF_SYM_THREADS`` threads, default the usable cores; each call is independent, so callers may
also run evaluations from several threads).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from types import ModuleType

import numpy as np

from vpf_sym.bem.boundary import Boundary
from vpf_sym.bem.green import sphere_area

ENV_SWITCH = "VPF_SYM_JIT"  # set to "0" to force the NumPy paths
COINCIDE = 1e-20  # as _kernels.COINCIDE: far points this close (relative) to a target are skipped
THREAD_ENV = "VPF_SYM_THREADS"  # threads for one evaluation (default: usable cores)
BLOCK = 500  # targets per thread-pool task (dynamic balance on a loaded machine)


def kernels(name: str) -> ModuleType | None:
    """The compiled-kernel module ``vpf_sym.bem.<name>``, or None (numba absent or disabled)."""
    if os.environ.get(ENV_SWITCH, "1") == "0":
        return None
    try:
        return importlib.import_module(f"vpf_sym.bem.{name}")
    except ImportError:  # numba not installed: NumPy fallback
        return None


def _threads() -> int:
    env = os.environ.get(THREAD_ENV, "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    return max(1, len(os.sched_getaffinity(0)))


def _blocks(m: int, call: Callable[[int, int], None]) -> None:
    """``call(lo, hi)`` over blocks of ``BLOCK`` targets, on up to ``_threads()`` threads."""
    n = min(_threads(), -(-m // BLOCK))
    if n <= 1:
        call(0, m)
        return
    with ThreadPoolExecutor(n) as pool:
        for fut in [pool.submit(call, lo, min(m, lo + BLOCK)) for lo in range(0, m, BLOCK)]:
            fut.result()


def run_parallel(count: int, call: Callable[[int], None]) -> None:
    """``call(i)`` for ``i < count`` on up to ``_threads()`` threads (serial for one)."""
    workers = min(_threads(), count)
    if workers <= 1:
        for i in range(count):
            call(i)
        return
    with ThreadPoolExecutor(workers) as pool:
        for fut in [pool.submit(call, i) for i in range(count)]:
            fut.result()


def element_sums(
    b: Boundary,
    sign: float,
    x: np.ndarray,
    flux: np.ndarray,
    value: np.ndarray,
    gradient: bool,
    origin: np.ndarray,
    excess: tuple | None,
    factor: float,
    cache: dict | None = None,
    pairs: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray | None] | None:
    """[15]-[16] of P0 elements (triangles, patches) at targets ``x (m, N)``, or None.

    Same sums as :func:`._collocation.evaluate`: far rule (``quad_points``) with data
    ``flux + excess_far``; elements whose node is within ``factor * size_e`` of the target (the
    :func:`._collocation.near_pairs` criterion) by the closed forms (triangles, constants) or the
    refined rule (patches), plus ``excess_near`` on the refined rule. ``excess`` is None or the
    live 4-tuple of :class:`~vpf_sym.bem.bc.NodeData`. ``cache``: a dict owned by the caller
    in which the per-boundary kernel arguments are kept (valid while the data are unchanged,
    e.g. for the life of a :class:`~vpf_sym.bem.Solution`): repeated small calls skip their
    O(n) preparation. ``pairs = (rows, cols)`` (sorted by row, as
    :func:`._collocation.near_pairs`): only the far rule over the other pairs is summed, the
    caller adds the near pairs by its own rule.
    """
    jit = kernels("_jitrules")
    if jit is None:
        return None
    key = ("elements", id(b), sign, factor, np.asarray(origin, dtype=float).tobytes())
    args = None if cache is None else cache.get(key)
    if args is None:
        args = _element_args(b, sign, flux, value, origin, excess, factor)
        if cache is not None:
            cache[key] = args
    x = np.ascontiguousarray(x - origin, dtype=float)
    m = len(x)
    val = np.empty(m)
    grad = np.empty(x.shape)
    if pairs is None:
        ptr, cols = np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    else:
        ptr = np.concatenate([[0], np.cumsum(np.bincount(pairs[0], minlength=m))])
        cols = np.ascontiguousarray(pairs[1], dtype=np.int64)

    def run(lo: int, hi: int) -> None:
        p = ptr[lo : hi + 1] if ptr.size else ptr
        jit.element_sums(x[lo:hi], *args, p, cols, val[lo:hi], grad[lo:hi])

    _blocks(m, run)
    return val, (grad if gradient else None)


def _element_args(b, sign, flux, value, origin, excess, factor) -> tuple:
    """Kernel arguments of :func:`._jitrules.element_sums` after the targets (see there)."""
    n, q = b.quad_weights.shape
    dim = b.dim
    area = sphere_area(dim)
    fy = b.quad_points.reshape(-1, dim) - origin
    fn = sign * b.point_normals().reshape(-1, dim)
    fq = np.repeat(flux, q) if excess is None else (flux[:, None] + excess[0]).ravel()
    vq = np.repeat(value, q) if excess is None else (value[:, None] + excess[1]).ravel()
    wq = b.quad_weights.ravel() / area
    size = np.minimum(2.0 * b.weights ** (1.0 / (dim - 1)), b.h)
    rad2 = (factor * size) ** 2
    tiny = COINCIDE * (float(np.max(np.sum(fy * fy, axis=1))) + 1.0)
    if b.kind != "patches":
        tiny = 1e-300  # triangles: no far point sits on a node
    if b.kind == "triangles":
        tri = b.vertices[b.elements] - origin
        tnrm = b.normals
        edge = np.roll(tri, -1, axis=1) - tri  # edge i: vertex i -> i + 1
        length = np.linalg.norm(edge, axis=2)
        m_out = np.cross(edge / length[..., None], tnrm[:, None, :])
        tedge = np.concatenate([m_out, length[..., None]], axis=2)
        ca, cb = flux / (4 * np.pi), sign * value / (4 * np.pi)
        if excess is None:
            npts = np.empty((n, dim, 0))
            nnrm, na, nb_ = npts, np.empty((n, 0)), np.empty((n, 0))
        else:
            na, nb_ = b.near_weights * excess[2] / area, b.near_weights * excess[3] / area
    else:
        tri, tnrm, tedge = np.empty((0, 3, 3)), np.empty((0, 3)), np.empty((0, 3, 4))
        ca = cb = np.empty(0)
        ef = 0.0 if excess is None else excess[2]
        ev = 0.0 if excess is None else excess[3]
        na = b.near_weights * (flux[:, None] + ef) / area
        nb_ = b.near_weights * (value[:, None] + ev) / area
    if b.kind == "patches" or excess is not None:
        npts = (b.near_points - origin).transpose(0, 2, 1)
        nnrm = (sign * b.point_normals(True)).transpose(0, 2, 1)
    c = np.ascontiguousarray
    return (c((b.nodes - origin).T), rad2, q, c(fy.T), c(fn.T), wq * fq, wq * vq, tiny,
            c(npts), c(nnrm), c(na), c(nb_), c(tri), c(tnrm), c(tedge), c(ca), c(cb))  # fmt: skip


def point_sums_2d(
    x: np.ndarray,
    y: np.ndarray,
    ny: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    log_scale: float,
    wdl: np.ndarray | None = None,
    vstar: np.ndarray | None = None,
    skip: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """2-D point-rule sums ``sum_s a_s Phi_L - (b_s - vstar_i wdl_s) d_nu Phi`` or None.

    ``x (m, 2)``, sources ``y, ny (n, 2)`` (signed normals), ``a, b, wdl (n,)``; ``vstar (m,)``
    (default 0); ``skip = (lo, count)`` per target leaves out sources ``lo .. lo + count - 1``
    (cyclic). Returns ``V (m,)`` and ``grad V (m, 2)`` as :func:`._kernels.point_sums`.
    """
    jit = kernels("_jit2d")
    if jit is None:
        return None
    m, n = len(x), len(y)
    c = np.ascontiguousarray
    wdl = np.zeros(n) if wdl is None else wdl
    vstar = np.zeros(m) if vstar is None else vstar
    lo, cnt = (np.zeros(m, dtype=np.int64),) * 2 if skip is None else skip
    val, grad = np.empty(m), np.empty((m, 2))
    x, vstar = c(x, dtype=float), c(vstar, dtype=float)
    lo, cnt = c(lo, dtype=np.int64), c(cnt, dtype=np.int64)
    src = (c(y[:, 0]), c(y[:, 1]), c(ny[:, 0]), c(ny[:, 1]), c(a, dtype=float),
           c(b, dtype=float), c(wdl, dtype=float))  # fmt: skip
    cl = 2 * np.log(log_scale)
    _blocks(m, lambda i, j: jit.point_sums(
        x[i:j], *src, vstar[i:j], lo[i:j], cnt[i:j], cl, val[i:j], grad[i:j]))  # fmt: skip
    return val, grad


def panel_sums_2d(
    b: Boundary,
    sign: float,
    x: np.ndarray,
    flux: np.ndarray,
    value: np.ndarray,
    log_scale: float,
    origin: np.ndarray,
    radius: float,
    gauss: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray] | None:
    """Flat panels (:mod:`._panels2d`) at targets ``x (m, 2)``, or None (no numba).

    Panels whose midpoint lies within ``radius`` of the target use the closed forms, the others
    the Gauss rule ``gauss = (points in [0, 1], weights summing to 1)``.
    """
    jit = kernels("_jit2d")
    if jit is None:
        return None
    gx, gw = gauss
    q = len(gx)
    start = b.vertices[b.elements[:, 0]] - origin
    tang = (b.vertices[b.elements[:, 1]] - b.vertices[b.elements[:, 0]]) / b.weights[:, None]
    gy = start[:, None, :] + (b.weights[:, None] * gx)[:, :, None] * tang[:, None, :]
    w = b.weights[:, None] * gw
    nu = sign * b.normals
    c = np.ascontiguousarray
    val, grad = np.empty(len(x)), np.empty((len(x), 2))
    xs = c(x - origin)
    args = (c((b.nodes - origin).T), radius**2, q, c(gy.reshape(-1, 2).T),
            c(np.repeat(nu, q, axis=0).T), (w * flux[:, None]).ravel(),
            (w * value[:, None]).ravel(), c(start), c(tang), c(b.normals), c(b.weights),
            c(flux, dtype=float), c(sign * value, dtype=float), 2 * np.log(log_scale))  # fmt: skip
    _blocks(len(x), lambda i, j: jit.panel_sums(xs[i:j], *args, val[i:j], grad[i:j]))
    return val, grad
