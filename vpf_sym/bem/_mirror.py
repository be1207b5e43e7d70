"""Mirror-symmetric solves: axis-aligned N-D patch boundaries with even data (private).

A domain symmetric under the ``2^N`` reflections ``R: x_j -> 2 c_j - x_j`` about a centre ``c``
(axis-aligned boxes, ellipsoids and their parallel surfaces, :mod:`._levelmaps`), with boundary
data even under them, has an even solution: ``V(R x) = V(x)``, ``dV/dnu(R y) = dV/dnu(y)``.
Split every boundary into the images ``R Gamma_+`` of its positive-orthant part ``Gamma_+``
(``y >= c``). ``R`` is an isometry with ``R = R^-1`` and maps normals as ``nu(R y) = R nu(y)``,
so ``Phi(x - R y) = Phi(R x - y)`` and ``(x - R y) . R nu(y) = (R x - y) . nu(y)``; the BIE [17]
at a node ``x_i`` of ``Gamma_+`` becomes (MATH.md §8)

    1/2 V_i + sum_R int_{Gamma_+} d_nu Phi(R x_i - y) V(y) - Phi(R x_i - y) dV/dnu(y) dS_y = 0,

with the unknowns of ``Gamma_+`` only (``2^N`` fewer): each column is the sum of the ordinary
columns of ``Gamma_+`` at the ``2^N`` mirror images of the targets. The patches of ``Gamma_+``
must not straddle the symmetry planes (even facet counts, ``_patches.cells(orthant=True)``):
then no image ``R x_i``, ``R != I``, lies on ``Gamma_+`` and the self terms are those of the
ordinary assembly. The diagonal fixes act on the summed rows: ``(1/2 + K) 1 = 0`` and, on
spheres, ``S 1 = R / (N - 2)`` hold for the whole boundary and the constant is even. The
representation formula [15]-[16] sums the ``Gamma_+`` contributions at the images of the target:
``V(x) = sum_R v(R x)``, ``grad V(x) = sum_R R grad v(R x)`` (``R`` diagonal).

P0 (one unknown per patch) reproduces the full-boundary solve of the same mesh (measured flux
differences 1e-11 relative on spheres, 2e-7 on rounded boxes: the adaptive rule measures a
piece by its main diagonal, which a reflection maps to another diagonal of a curved cell); P1
(order 1) places the collocation points of ``R P`` at the reflected points of ``P``, an
equally accurate P1 mesh (the full P1 solve puts the same rotated simplex on every patch, so the
two differ at the discretisation error). Cost: rows x images x columns = the columns of the
full boundary at the orthant nodes (``1/2^N`` of the full assembly) and a ``2^N`` times smaller
system. Measured (loaded 2-core machine): N = 4 rounded-box band, 4 cells per facet axis:
full P1 (4,096 unknowns) 131 s, mirror P1 (256) 5 s; the 6-D ur5 box band, P0, 384 unknowns
(2 x 12,288 patches in full): assembly 4-100 s depending on the load. Values alone
(``represent(gradient=False)``, the band-field tables) go through :mod:`._mirror_eval`: the
same sums by value-only compiled kernels, ~7x faster (ur5 box band: 5.5 ms of CPU per point
for the 64 images, ``benchmarks/bench_bem.py --mirror-eval``).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from vpf_sym._validate import as_points, as_vector
from vpf_sym.bem import _assembly, _collocation, _mirror_eval, _p1solve
from vpf_sym.bem._p1patch import P1Boundary, p1_boundary
from vpf_sym.bem._regions import Ball
from vpf_sym.bem.bc import node_data
from vpf_sym.bem.domain import Domain
from vpf_sym.bem.solution import Diagnostics, Solution, _PointValues
from vpf_sym.bem.solve import dense_solve
from vpf_sym.exceptions import BemError, GeometryError, InputError

__all__ = ["MirrorSolution", "reflections", "solve_mirror"]

BLOCK_ENTRIES = 12_000_000  # (image targets x unknowns) per assembly block (~200 MB for S, K)


def reflections(dim: int) -> np.ndarray:
    """The ``2^N`` sign vectors ``(2^N, N)`` of the reflections, identity first."""
    return np.array(list(itertools.product((1.0, -1.0), repeat=dim)))


def _images(x: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Mirror images ``(2^N, m, N)`` of points ``x (m, N)`` about ``centre``."""
    sig = reflections(x.shape[1])
    return centre + sig[:, None, :] * (x - centre)[None]


@dataclass(frozen=True, eq=False)
class MirrorSolution(_PointValues):
    """The even solution on the whole domain from its orthant part (see the module doc).

    Attributes:
        base: the :class:`~vpf_sym.bem.Solution` on the orthant boundaries (its nodes,
            values and fluxes; its own ``represent`` is the orthant part's contribution only).
        centre: the symmetry centre ``c (N,)``.
    """

    base: Solution
    centre: np.ndarray

    @property
    def domain(self) -> Domain:
        """The orthant domain solved on."""
        return self.base.domain

    @property
    def diagnostics(self) -> Diagnostics:
        return self.base.diagnostics

    def represent(self, points, gradient: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """[15]-[16] at ``points (m, N)`` off the boundary, unchecked (as
        :meth:`Solution.represent`): the orthant sums at the ``2^N`` images, added."""
        p = as_points("points", points, self.base.domain.dim)
        m, dim = p.shape
        sig = reflections(dim)
        if not gradient:  # the table fill: compiled value-only sums (same rules, _mirror_eval)
            fast = _mirror_eval.values(self.base, self.centre, sig, p)
            if fast is not None:
                return fast, None
        v, g = self.base.represent(_images(p, self.centre).reshape(-1, dim), gradient)
        val = v.reshape(len(sig), m).sum(axis=0)
        if not gradient:
            return val, None
        assert g is not None
        return val, np.einsum("rmi,ri->mi", g.reshape(len(sig), m, dim), sig)

    def evaluate(self, points, gradient: bool = True,
                 check: bool = True) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
        """``V (m,)`` and ``grad V (m, N)`` at interior points (see :meth:`Solution.evaluate`;
        inside/outside is judged on the exact whole shapes)."""
        p = self.base._checked(points) if check else points
        return self.represent(p, gradient)



def _columns(b, sign: float, x: np.ndarray, self_idx: np.ndarray, excess, nim: int, r: int):
    """Summed ``S, K (r, b.size)`` and the known data's excess ``(r,)`` (or None) of
    boundary ``b`` at the stacked image targets ``x (nim * r, N)``."""
    if isinstance(b, P1Boundary):
        sk, kk = _p1solve.columns(b, sign, x, self_idx)
        corr = None
    else:
        sk, kk, corr = _collocation.columns(b, sign, x, self_idx, None, excess)
    s = sk.reshape(nim, r, -1).sum(axis=0)
    k = kk.reshape(nim, r, -1).sum(axis=0)
    return s, k, (None if corr is None else corr.reshape(nim, r).sum(axis=0))


def assemble(domain: Domain, centre: np.ndarray, dirichlet: np.ndarray, values: np.ndarray,
             fluxes: np.ndarray, excess: tuple | None = None):  # fmt: skip
    """System ``A (n, n)`` and right side ``(n,)`` of the orthant unknowns (module doc)."""
    bounds, offsets, nodes, owner, local = _assembly.node_index(domain)
    n, dim = int(offsets[-1]), domain.dim
    nim = 2**dim
    s_all, k_all, extra = np.empty((n, n)), np.empty((n, n)), np.zeros(n)
    step = max(1, BLOCK_ENTRIES // (nim * n))
    for lo in range(0, n, step):
        rows = np.arange(lo, min(n, lo + step))
        x = _images(nodes[rows], centre).reshape(-1, dim)
        for k, b in enumerate(bounds):
            own = np.where(owner[rows] == k, local[rows], -1)
            self_idx = np.concatenate([own, np.full((nim - 1) * len(rows), -1)])
            ex = excess[k] if excess else None
            sk, kk, corr = _columns(b, 1.0 if k == 0 else -1.0, x, self_idx, ex, nim, len(rows))
            s_all[rows, offsets[k] : offsets[k + 1]] = sk
            k_all[rows, offsets[k] : offsets[k + 1]] = kk
            if corr is not None:
                extra[rows] += corr
    for k, b in enumerate(bounds):
        if isinstance(b, P1Boundary):  # the node's own box (pyramid rule), as _p1solve
            own = _p1solve.self_terms(b, 1.0 if k == 0 else -1.0)
            per = b.dim
            r_idx = offsets[k] + np.arange(b.size)
            cols = offsets[k] + (np.arange(b.size) // per)[:, None] * per + np.arange(per)
            s_all[r_idx[:, None], cols] += own[:, :, 0]
            k_all[r_idx[:, None], cols] += own[:, :, 1]
        else:
            _collocation.release(b)
    diag = np.arange(n)
    for k, b in enumerate(bounds):  # S 1 = R / (N - 2) on spheres (see _assembly.assemble)
        if b.kind == "patches" and isinstance(b.region, Ball):
            mine = diag[offsets[k] : offsets[k + 1]]
            own_sum = s_all[mine, offsets[k] : offsets[k + 1]].sum(axis=1)
            s_all[mine, mine] += float(b.region.radius) / (dim - 2) - own_sum
    k_all[diag, diag] += 0.5
    k_all[diag, diag] -= k_all.sum(axis=1)  # (1/2 + K) 1 = 0 (the constant is even)
    neu = ~dirichlet
    a_mat = np.where(dirichlet[None, :], -s_all, k_all)
    rhs = s_all[:, neu] @ fluxes[neu] - k_all[:, dirichlet] @ values[dirichlet] + extra
    return a_mat, rhs


def solve_mirror(domain: Domain, centre, dirichlet=None, neumann=None, order: int = 0,
                 method: str = "auto") -> MirrorSolution:  # fmt: skip
    """Solve Laplace's equation on the mirror-symmetric domain whose orthant part is ``domain``.

    Args:
        domain: the orthant boundaries (patch boundaries built with ``orthant=True``; every
            node must satisfy ``node > centre`` componentwise).
        centre: the symmetry centre ``c (N,)`` of every boundary.
        dirichlet, neumann: data as for :func:`vpf_sym.bem.solve`, evaluated on the orthant
            nodes; they must be the restriction of data even under the reflections (the
            caller's responsibility: constants always are). At least some Dirichlet data.
        order: 0 (P0) or 1 (discontinuous P1, compiled kernels), as :func:`bem.solve`.
        method: ``"lu"``, ``"gmres"`` or ``"auto"``.

    Returns:
        A :class:`MirrorSolution` (``evaluate``/``represent`` on the whole domain).

    Raises:
        InputError: bad order/method/centre, no Dirichlet data.
        GeometryError: a boundary that is not an N >= 4 orthant patch boundary about ``centre``.
        BemError: a failed solve.
    """
    if not isinstance(domain, Domain):
        raise InputError(f"domain must be a bem.Domain, got {type(domain).__name__}")
    c = as_vector("centre", centre, domain.dim)
    if method not in ("auto", "lu", "gmres"):
        raise InputError(f"method must be 'auto', 'lu' or 'gmres', got {method!r}")
    if order not in (0, 1) or isinstance(order, bool):
        raise InputError(f"order must be 0 (P0) or 1 (P1 patches), got {order!r}")
    for name, b in zip(("outer", *[f"hole {i}" for i in range(len(domain.holes))]),
                       domain.boundaries, strict=True):  # fmt: skip
        if b.kind != "patches" or domain.dim < 4 or not np.all(b.nodes > c):
            raise GeometryError(
                f"{name}: a mirror solve needs N >= 4 patch boundaries of the positive orthant "
                f"about centre {c.tolist()} (build them with orthant=True, even cell counts)"
            )
    if order == 1:
        domain = Domain(
            outer=p1_boundary(domain.outer), holes=[p1_boundary(h) for h in domain.holes]
        )
    data = node_data(domain, dirichlet, neumann)
    if not data.dirichlet.any():
        raise InputError("a mirror solve needs Dirichlet data on some boundary (dirichlet=)")
    t0 = time.perf_counter()
    excess = None if order == 1 else data.excess
    a_mat, rhs = assemble(domain, c, data.dirichlet, data.values, data.fluxes, excess)
    t1 = time.perf_counter()
    n = len(rhs)
    x, iters, use = dense_solve(a_mat, rhs, method)
    t2 = time.perf_counter()
    if not np.all(np.isfinite(x)):
        raise BemError("the boundary-element solve produced non-finite values")
    residual = float(np.linalg.norm(a_mat @ x - rhs)) / (float(np.linalg.norm(rhs)) or 1.0)
    values = np.where(data.dirichlet, data.values, x)
    flux = np.where(data.dirichlet, x, data.fluxes)
    diag = Diagnostics(n, t1 - t0, t2 - t1, use, iters, residual)
    base = Solution(domain, values, flux, data.dirichlet, diag, _assembly.log_scale(domain),
                    () if order == 1 else data.excess)  # fmt: skip
    return MirrorSolution(base, c)
