"""The :class:`Solution` of a boundary-element problem: boundary data and interior evaluation."""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from vpf_sym._validate import as_points
from vpf_sym.bem import _collocation, _nystrom2d, _p1solve, _panels2d
from vpf_sym.bem._p1patch import P1Boundary
from vpf_sym.bem.domain import Domain
from vpf_sym.exceptions import InputError

__all__ = ["Diagnostics", "Solution"]

POINT_CHUNK = 5000  # points per evaluation pass
BOUNDARY_TOL = 1e-10  # points with |level| below this times the domain size count as on Gamma
# per-solution kernel arguments of the compiled evaluation (kept out of the pickled state)
_KERNEL_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Diagnostics:
    """How a solve went.

    Attributes:
        unknowns: size of the linear system.
        assembly_seconds, solve_seconds: wall times [s].
        method: ``"lu"`` (dense LAPACK) or ``"gmres"``.
        iterations: GMRES iterations (0 for LU).
        residual: relative residual ``|A x - b| / |b|`` of the linear system.
    """

    unknowns: int
    assembly_seconds: float
    solve_seconds: float
    method: str
    iterations: int
    residual: float


class _PointValues:
    """``potential`` and ``gradient`` from a class's ``evaluate(points, gradient, check)``."""

    def evaluate(self, points, gradient: bool = True,
                 check: bool = True) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
        raise NotImplementedError

    def potential(self, points, check: bool = True) -> np.ndarray:
        """V at interior ``points (m, N)``, shape ``(m,)``; see :meth:`evaluate`."""
        return self.evaluate(points, gradient=False, check=check)[0]

    def gradient(self, points, check: bool = True) -> np.ndarray:
        """grad V at interior ``points (m, N)``, shape ``(m, N)``; see :meth:`evaluate`."""
        g = self.evaluate(points, gradient=True, check=check)[1]
        assert g is not None
        return g


@dataclass(frozen=True, eq=False)
class Solution(_PointValues):
    """Boundary values and fluxes of a harmonic function, and its representation formula [15].

    Attributes:
        domain: the domain solved on.
        boundary_values: V at all boundary nodes, shape ``(n,)``, in the order of
            ``domain.boundaries`` (outer first).
        boundary_flux: dV/dnu at the nodes (nu outward of the domain), shape ``(n,)``.
        dirichlet: True where V was given, shape ``(n,)``.
        diagnostics: see :class:`Diagnostics`.
        log_scale: the length L of the 2-D kernel (see ``_kernels``).
        excess: known boundary data at quadrature points (see :class:`~vpf_sym.bem.bc.NodeData`).
    """

    domain: Domain
    boundary_values: np.ndarray
    boundary_flux: np.ndarray
    dirichlet: np.ndarray
    diagnostics: Diagnostics
    log_scale: float
    excess: tuple = ()

    @property
    def offsets(self) -> np.ndarray:
        """Start index of each boundary's nodes in the node arrays, plus the total."""
        sizes = [b.size for b in self.domain.boundaries]
        return np.concatenate([[0], np.cumsum(sizes)]).astype(int)

    def _checked(self, points) -> np.ndarray:
        p = as_points("points", points, self.domain.dim)
        lv = self.domain.level(p)
        scale = float(np.linalg.norm(np.ptp(self.domain.outer.nodes, axis=0)))
        bad = lv >= -BOUNDARY_TOL * scale
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(
                f"{int(bad.sum())} of {len(p)} points are outside the domain or on its boundary "
                f"(first: index {k}, {p[k].tolist()}): evaluate strictly inside"
            )
        return p

    def evaluate(
        self, points, gradient: bool = True, check: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """``V (m,)`` and, if ``gradient``, ``grad V (m, N)`` at interior ``points (m, N)``.

        ``check=False`` skips the inside-the-domain test (about 3x faster for cheap fields):
        for callers that guarantee every point lies strictly inside; outside points then give
        meaningless values (~0 outside the closure, see :meth:`represent`) instead of an error.

        Representation formula [15] and its gradient [16], summed over all boundaries.
        Accuracy near the boundary: 2-D smooth curves resample the curve (see ``_nystrom2d``),
        2-D panels integrate exactly, 3-D triangles integrate exactly within two element sizes;
        N >= 4 patches use a refined rule within one patch size (accuracy degrades closer).

        Speed: with ``numba`` installed the sums run in compiled kernels (:mod:`._fareval`),
        about 10-20 us of CPU per point for V and grad V with 1,000 elements in 2-D and 3-D
        (10,000 points at once; the first call in a fresh environment compiles for a few
        seconds, then numba's disk cache is used); without it, the NumPy path (10-50x slower).
        N >= 4 patches: the adaptive near rule is compiled too (:mod:`._jitpatch`), 10-40x
        faster than NumPy (see ``benchmarks/bench_bem.py --nd``); cost grows with the number
        of patches near a point, ms per point at N = 5, 6.
        ``VPF_SYM_JIT=0`` forces the NumPy path, ``VPF_SYM_THREADS`` caps the threads.

        Inside/outside is judged on the exact shapes (circle, sphere, ellipsoid, box, rounded
        rectangle; polygons and meshes as given). Flat facets of a discretised sphere lie up to
        O(h^2) inside it: points in that thin gap pass the check but lie outside the discrete
        boundary, where the values are meaningless.

        Raises:
            InputError: wrong shape, non-finite, or a point outside the domain or on its
                boundary (within ``1e-10`` of the domain size); nothing is evaluated then.
        """
        return self.represent(self._checked(points) if check else points, gradient)

    def represent(self, points, gradient: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """The sums of [15]-[16] at any ``points (m, N)`` off the boundary, unchecked.

        Inside the domain this is V (and grad V); outside its closure it is ~0 (MATH.md §8 (iv)).
        Use :meth:`evaluate` for checked interior evaluation.
        """
        p = as_points("points", points, self.domain.dim)
        if len(p) > POINT_CHUNK:  # bounds the memory of the near-field work arrays
            parts = [self.represent(p[s : s + POINT_CHUNK], gradient)
                     for s in range(0, len(p), POINT_CHUNK)]  # fmt: skip
            grads = [g for _, g in parts]
            return (np.concatenate([v for v, _ in parts]),
                    np.concatenate(grads) if gradient else None)  # type: ignore[arg-type]  # fmt: skip
        origin = np.mean(self.domain.outer.nodes, axis=0)
        val = np.zeros(len(p))
        grad = np.zeros(p.shape) if gradient else None
        off = self.offsets
        for k, b in enumerate(self.domain.boundaries):
            sign = 1.0 if k == 0 else -1.0
            flux = self.boundary_flux[off[k] : off[k + 1]]
            value = self.boundary_values[off[k] : off[k + 1]]
            if b.kind == "nystrom":
                v, g = _nystrom2d.evaluate(
                    b, sign, p, flux, value, self.log_scale, gradient, k == 0, origin
                )
            elif isinstance(b, P1Boundary):
                v, g = _p1solve.evaluate(b, sign, p, flux, value, gradient)
            elif b.kind == "panel2d":
                v, g = _panels2d.evaluate(b, sign, p, flux, value, self.log_scale, gradient, origin)
            else:
                ex = self.excess[k] if self.excess else None
                cache = _KERNEL_CACHE.setdefault(self, {})
                v, g = _collocation.evaluate(
                    b, sign, p, flux, value, gradient, origin, ex, cache=cache
                )
            val += v
            if grad is not None and g is not None:
                grad += g
        return val, grad

