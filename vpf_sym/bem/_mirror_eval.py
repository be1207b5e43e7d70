"""Fast values of a mirror-symmetric solution at many points (private; the table fill).

``V(x) = sum_R v(R x)`` (:mod:`._mirror`): every target has ``2^N`` images (64 at N = 6), each
summed over the orthant patches. :func:`values` evaluates the same discrete sums as
:meth:`~vpf_sym.bem._mirror.MirrorSolution.represent` through :func:`._collocation.evaluate`
(far rule on every pair outside the near radius, the compiled adaptive rule of
:mod:`._patch_quad` on the near pairs), values only: the far part by the vectorised kernel of
:mod:`._jitmirror` instead of the scalar value-and-gradient kernel of :mod:`._jitrules`,
the images of a block of targets stacked into one call. Agrees with ``represent`` to
rounding (tests); used when numba is on and every boundary is a P0 patch boundary with an
exact map and no known-data excess (constant Dirichlet data: the band fields), else None.
"""

from __future__ import annotations

import numpy as np

from vpf_sym.bem import _collocation, _fareval, _patch_quad
from vpf_sym.bem._p1patch import P1Boundary

POINT_BLOCK = 1000  # targets per pass (2^N images each: 64,000 image targets at N = 6)


def _usable(base) -> bool:
    for k, b in enumerate(base.domain.boundaries):
        if isinstance(b, P1Boundary) or b.kind != "patches" or b.geometry is None:
            return False
        if _patch_quad._prepared(b.geometry) is None:
            return False
        if base.excess and _collocation.live_excess(base.excess[k]) is not None:
            return False
    return True


def values(base, centre: np.ndarray, signs: np.ndarray, points: np.ndarray) -> np.ndarray | None:
    """``V (m,)`` at ``points (m, N)`` (off the boundary, unchecked) of the even solution whose
    orthant part is the :class:`~vpf_sym.bem.Solution` ``base``; ``signs (2^N, N)`` the
    reflections. None when the fast path does not apply (see the module doc)."""
    jit = _fareval.kernels("_jitmirror")
    if jit is None or not _usable(base):
        return None
    from vpf_sym.bem.solution import _KERNEL_CACHE

    cache = _KERNEL_CACHE.setdefault(base, {})
    origin = np.mean(base.domain.outer.nodes, axis=0)
    off = base.offsets
    m, dim = points.shape
    nim = len(signs)
    out = np.zeros(m)
    for lo in range(0, m, POINT_BLOCK):
        p = points[lo : lo + POINT_BLOCK]
        x = (centre + signs[:, None, :] * (p - centre)[None]).reshape(-1, dim)
        xs = np.ascontiguousarray(x - origin)
        tot = np.zeros(len(x))
        for k, b in enumerate(base.domain.boundaries):
            sign = 1.0 if k == 0 else -1.0
            flux = base.boundary_flux[off[k] : off[k + 1]]
            value = base.boundary_values[off[k] : off[k + 1]]
            key = ("mirror far", id(b), sign, origin.tobytes())
            args = cache.get(key)
            if args is None:
                full = _fareval._element_args(b, sign, flux, value, origin, None,
                                              _collocation.NEAR_FACTOR[b.kind])  # fmt: skip
                args = full[2:8]  # q, fy, fn, fa, fb, tiny
                cache[key] = args
            rows, cols = _collocation.near_pairs(b, x)
            tot += _far(jit.far_values6 if dim == 6 else jit.far_values, xs, args, rows, cols)
            if len(rows):
                near = _patch_quad.target_sums(b.geometry, sign, x, (rows, cols), flux, value,
                                               False, cache=cache)  # fmt: skip
                assert near is not None
                tot += near[0]
        out[lo : lo + len(p)] = tot.reshape(nim, len(p)).sum(axis=0)
    return out


def _far(kern, xs: np.ndarray, args: tuple, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The far rule at targets ``xs (M, N)`` (origin-shifted) without their near elements
    ``(rows, cols)`` (sorted by row), by ``kern`` on the thread pool of :mod:`._fareval`."""
    m = len(xs)
    ptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=m))]).astype(np.int64)
    cols64 = np.ascontiguousarray(cols, dtype=np.int64)
    out = np.empty(m)

    def run(a: int, z: int) -> None:
        kern(xs[a:z], *args, ptr[a : z + 1], cols64, out[a:z])

    _fareval._blocks(m, run)
    return out
