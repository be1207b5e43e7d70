"""Discontinuous linear (P1) densities on N-D patches (N >= 4): basis, collocation, boundaries.

On each patch (a cube cell of half sizes ``h`` mapped by ``F``, local coordinates
``t = (u - centre) / h`` in ``[-1, 1]^(N-1)``) the density is linear in ``t``:
``sum_j c_j L_j(t)``, with the Lagrange basis of N collocation points ``t_a``: Stroud's
``N``-point degree-2 rule of the cube (a regular simplex of circumradius ``sqrt((N-1)/3)``, equal
weights), rotated away from the cell edges. Degree 2 matters: the interpolant of a smooth density
then has the exact integral for quadratics and the exact first moments for linear functions, so
the far field of each patch errs at O(h^3) relative instead of O(h^2) (P0 midpoint); measured at
N = 4 with exact nodal data: 7.9e-3 (res 2) and 1.7e-3 (res 3) against P0's 4.4e-2 and 1.6e-2.
The unknowns are the density values at
the collocation points ``F(centre + h t_a)``, so a :class:`P1Boundary` is a
:class:`~vpf_sym.bem.Boundary` whose nodes are those points (``N`` per patch, patch-major) and
whose weights are the basis integrals ``int L_j dS``. MATH.md §8: the BIE [17] is collocated at
every node, the representation formula [15]-[16] sums ``L_j`` times the kernels.

The singular self-integral of a node on its own patch is split into the box of local half size
``1 - max|t_a|`` centred at the node (pyramid rule, :func:`._jitp1.self_moments`) and at most
``2(N-1)`` slabs around it (adaptive rule).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.optimize

from vpf_sym.bem._patches import PatchGeometry, tensor_gauss
from vpf_sym.bem.boundary import Boundary
from vpf_sym.exceptions import InputError

ROTATION_SEED = 0  # seed of the rotation search of collocation_points
ROTATION_STARTS = 4  # random starts of that search


def simplex(d1: int) -> np.ndarray:
    """Stroud's ``d1 + 1``-point degree-2 rule of the cube ``[-1, 1]^d1`` (Stroud 1957, formula
    Cn 2-1): the vertices ``(d1 + 1, d1)`` of a regular simplex of circumradius ``sqrt(d1 / 3)``,
    equal weights. Coordinates ``sqrt(2/3) cos(2 r k pi / (d1 + 1))``,
    ``sqrt(2/3) sin(...)`` for ``r = 1 .. d1 // 2`` and ``(-1)^k / sqrt(3)`` last if d1 is odd."""
    n = d1 + 1
    k = np.arange(1, n + 1)[:, None]
    cols = []
    for r in range(1, d1 // 2 + 1):
        ang = 2 * r * k * np.pi / n
        cols += [np.sqrt(2 / 3) * np.cos(ang), np.sqrt(2 / 3) * np.sin(ang)]
    if d1 % 2:
        cols.append((-1.0) ** k / np.sqrt(3))
    return np.hstack(cols)


@lru_cache(maxsize=8)
def collocation_points(d1: int) -> np.ndarray:
    """:func:`simplex` rotated to push its vertices away from the cell edges (smallest max
    coordinate; any rotation keeps the degree-2 exactness): seeded BFGS on a smoothed max over
    rotations ``expm(skew)``, ~1 s at the first call per dimension (d1 = 3 reaches the optimum
    1/sqrt(3): a tetrahedron of cube vertices; d1 = 4, 5: 0.745, 0.725). Read-only."""
    v = simplex(d1)
    iu = np.triu_indices(d1, 1)

    def rot(z: np.ndarray) -> np.ndarray:
        a = np.zeros((d1, d1))
        a[iu] = z
        return scipy.linalg.expm(a - a.T)

    def smooth_max(z: np.ndarray, beta: float) -> float:
        c = np.abs(v @ rot(z)).ravel()
        return float(np.log(np.sum(np.exp(beta * (c - c.max())))) / beta + c.max())

    rng = np.random.default_rng(ROTATION_SEED)
    best, best_z = np.abs(v).max(), np.zeros(len(iu[0]))
    for _ in range(ROTATION_STARTS):
        z = rng.normal(size=len(iu[0]))
        for beta in (20.0, 60.0, 200.0):  # sharpen the max gradually
            z = scipy.optimize.minimize(smooth_max, z, args=(beta,), method="BFGS").x
        top = np.abs(v @ rot(z)).max()
        if top < best:
            best, best_z = top, z
    out = v @ rot(best_z)
    out.flags.writeable = False
    return out


def lagrange(apex: np.ndarray) -> np.ndarray:
    """Coefficients ``C (n, n)``: ``L_j(t) = C[j, 0] + C[j, 1:] . t``, ``L_j(apex_a) = delta``."""
    v = np.hstack([np.ones((len(apex), 1)), apex])
    return np.linalg.inv(v).T


def basis_values(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``L_j(t)`` at local points ``t (..., N-1)``: shape ``(..., n)``."""
    return c[:, 0] + t @ c[:, 1:].T


def slabs(apex: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cell minus the box ``|t - a|_inf <= delta`` as at most ``2 d1`` boxes, per apex ``a``.

    Returns local centres and half sizes ``(A, 2 d1, d1)`` and the count per apex ``(A,)``:
    along axis i the parts ``t_i < a_i - delta`` and ``t_i > a_i + delta`` of the region that is
    already within ``delta`` of ``a`` on axes ``< i``.
    """
    na, d1 = apex.shape
    cen, hal = np.zeros((na, 2 * d1, d1)), np.zeros((na, 2 * d1, d1))
    cnt = np.zeros(na, dtype=np.int64)
    for a in range(na):
        lo, hi = -np.ones(d1), np.ones(d1)
        for i in range(d1):
            for s_lo, s_hi in ((-1.0, apex[a, i] - delta), (apex[a, i] + delta, 1.0)):
                if s_hi - s_lo <= 1e-12:
                    continue
                blo, bhi = lo.copy(), hi.copy()
                blo[i], bhi[i] = s_lo, s_hi
                cen[a, cnt[a]], hal[a, cnt[a]] = (blo + bhi) / 2, (bhi - blo) / 2
                cnt[a] += 1
            lo[i], hi[i] = apex[a, i] - delta, apex[a, i] + delta
    return cen, hal, cnt


def to_cube(geom: PatchGeometry, local: np.ndarray) -> np.ndarray:
    """Local offsets ``(..., d1)`` -> cube offsets ``(..., N)`` per facet axis: ``(N, ..., N)``."""
    dim = geom.centre.shape[1]
    return np.stack([np.insert(local, k, 0.0, axis=-1) for k in range(dim)])


@dataclass(frozen=True, eq=False)
class P1Boundary(Boundary):
    """A patch boundary with a linear density per patch (see the module doc).

    Extra attributes: ``base`` (the P0 patch boundary it refines), ``apex`` (collocation points
    in local coordinates ``(N, N-1)``), ``coef`` (Lagrange coefficients ``(N, N)``).
    """

    base: Boundary | None = None
    apex: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    coef: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))

    @property
    def per_patch(self) -> int:
        """Unknowns per patch (N)."""
        return int(self.apex.shape[0])


def p1_boundary(b: Boundary) -> P1Boundary:
    """The P1 refinement of a patch boundary ``b`` (N unknowns per patch).

    Raises:
        InputError: ``b`` is not an N >= 4 patch boundary with an exact geometry.
    """
    geom = getattr(b, "geometry", None)
    if b.kind != "patches" or not isinstance(geom, PatchGeometry):
        raise InputError(
            f"order=1 needs N >= 4 patch boundaries (sphere, ellipsoid, box), got {b!r}: "
            "use order=0"
        )
    dim = b.dim
    apex = np.array(collocation_points(dim - 1))
    coef = lagrange(apex)
    off = to_cube(geom, apex)[geom.axis]  # (n, N, N): per patch and apex
    u = geom.centre[:, None, :] + off * geom.half[:, None, :]
    k = np.repeat(geom.axis[:, None], dim, axis=1)
    nodes, _, normals = geom.surface(u, k)
    gp, _ = tensor_gauss(dim - 1, 3)  # the near rule of _patches (3 points per axis)
    lw = basis_values(coef, gp)  # (q, N)
    weights = b.near_weights @ lw  # (n, N): int L_j dS
    nn = weights.size
    none = {"quad_points": np.empty((nn, 0, dim)), "quad_weights": np.empty((nn, 0)),
            "near_points": np.empty((nn, 0, dim)), "near_weights": np.empty((nn, 0))}  # fmt: skip
    return P1Boundary(
        kind="patches", nodes=nodes.reshape(-1, dim), normals=normals.reshape(-1, dim),
        weights=weights.ravel(), region=b.region, h=b.h, geometry=geom, base=b, apex=apex,
        coef=coef, **none,
    )  # fmt: skip
