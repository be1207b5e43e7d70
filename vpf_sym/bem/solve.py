"""Front door: :func:`solve` a Laplace problem on a :class:`~vpf_sym.bem.Domain`.

Direct formulation (MATH.md §8): collocation of the BIE [17] at every boundary node gives one
equation per node; the unknown is ``dV/dnu`` where V is given and V where ``dV/dnu`` is given.
Both boundary data then feed the representation formula [15] for interior values.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg
import scipy.sparse.linalg as spla

from vpf_sym.bem import _assembly, _p1solve
from vpf_sym.bem._p1patch import p1_boundary
from vpf_sym.bem.bc import node_data
from vpf_sym.bem.domain import Domain
from vpf_sym.bem.solution import Diagnostics, Solution
from vpf_sym.exceptions import BemError, InputError

__all__ = ["solve"]

LU_MAX = 12_000  # dense LU up to this many unknowns (OpenBLAS LU is unsafe near 29,000 here)
GMRES_RTOL = 1e-11
GMRES_RESTART = 300
COMPAT_TOL = 1e-2  # pure Neumann: |int dV/dnu| must be below this fraction of int |dV/dnu|


def dense_solve(a_mat: np.ndarray, rhs: np.ndarray, method: str) -> tuple[np.ndarray, int, str]:
    """Solve the dense BEM system: LU up to ``LU_MAX`` unknowns (``method = "auto"``), else
    GMRES. Returns ``(x, GMRES iterations, method used)``; a singular system is a BemError."""
    use = method if method != "auto" else ("lu" if len(rhs) <= LU_MAX else "gmres")
    if use != "lu":
        x, iters = _gmres(a_mat, rhs)
        return x, iters, use
    try:
        return scipy.linalg.solve(a_mat, rhs, check_finite=False), 0, use
    except (np.linalg.LinAlgError, ValueError) as e:
        raise BemError(f"the boundary-element system is singular: {e}") from e


def _gmres(a: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, int]:
    inv_diag = 1.0 / np.where(np.abs(np.diag(a)) > 0, np.diag(a), 1.0)
    op = spla.LinearOperator(a.shape, matvec=lambda v: a @ (inv_diag * v), dtype=float)
    count = [0]

    def cb(_):
        count[0] += 1

    y, info = spla.gmres(
        op, rhs, rtol=GMRES_RTOL, restart=GMRES_RESTART, maxiter=20,
        callback=cb, callback_type="pr_norm",
    )  # fmt: skip
    if info < 0:
        raise BemError(f"GMRES failed (info={info}): the system is ill-posed")
    return inv_diag * y, count[0]


def solve(
    domain: Domain, dirichlet=None, neumann=None, method: str = "auto", order: int = 0
) -> Solution:
    """Solve Laplace's equation in ``domain`` with the given boundary conditions.

    Args:
        domain: the region (outer boundary and holes).
        dirichlet: V on the boundary: a callable ``fn(points (m, N)) -> (m,)`` for all
            boundaries, or a dict by boundary (see :mod:`vpf_sym.bem.bc`, also for per-element
            masks of mixed problems).
        neumann: ``dV/dnu`` with nu the outward normal of the domain, same forms.
        method: ``"lu"``, ``"gmres"`` or ``"auto"`` (LU up to 12,000 unknowns).
        order: density degree on N >= 4 patch boundaries: 0 (piecewise constant, one unknown
            per patch, the default) or 1 (discontinuous linear, N unknowns per patch, compiled
            kernels only; see :mod:`._p1patch`). The solution's nodes are then the N
            collocation points of every patch (``sol.domain`` is the refined domain).

    Returns:
        A :class:`~vpf_sym.bem.Solution`. With Neumann data only, V is fixed by a zero
        weighted mean over the boundary nodes.

    Raises:
        InputError: missing or conflicting conditions, bad data (see ``bc.node_data``).
        BemError: pure Neumann data that violate ``int dV/dnu = 0``, or a failed solve.
    """
    if not isinstance(domain, Domain):
        raise InputError(f"domain must be a bem.Domain, got {type(domain).__name__}")
    if method not in ("auto", "lu", "gmres"):
        raise InputError(f"method must be 'auto', 'lu' or 'gmres', got {method!r}")
    if order not in (0, 1) or isinstance(order, bool):
        raise InputError(f"order must be 0 (P0) or 1 (P1 patches), got {order!r}")
    if order == 1:
        domain = Domain(
            outer=p1_boundary(domain.outer), holes=[p1_boundary(h) for h in domain.holes]
        )
    data = node_data(domain, dirichlet, neumann)
    weights = np.concatenate([b.weights for b in domain.boundaries])
    pure_neumann = not data.dirichlet.any()
    if pure_neumann:
        total = abs(float(weights @ data.fluxes))
        if total > COMPAT_TOL * float(weights @ np.abs(data.fluxes)) + 1e-300:
            raise BemError(
                f"pure Neumann data violate int dV/dnu = 0 (got {total:.3g}): "
                "the fluxes must balance, or give V somewhere (dirichlet=)"
            )
    t0 = time.perf_counter()
    if order == 1:
        a_mat, rhs = _p1solve.assemble(domain, data.dirichlet, data.values, data.fluxes)
    else:
        a_mat, rhs = _assembly.assemble(
            domain, data.dirichlet, data.values, data.fluxes, data.excess
        )
    if pure_neumann:
        a_mat += weights[None, :]  # rank-one fix of the constant: sum_j w_j V_j = 0
    t1 = time.perf_counter()
    x, iters, use = dense_solve(a_mat, rhs, method)
    t2 = time.perf_counter()
    norm = float(np.linalg.norm(rhs)) or 1.0
    residual = float(np.linalg.norm(a_mat @ x - rhs)) / norm
    if not np.all(np.isfinite(x)):
        raise BemError("the boundary-element solve produced non-finite values")
    values = np.where(data.dirichlet, data.values, x)
    flux = np.where(data.dirichlet, x, data.fluxes)
    diag = Diagnostics(len(rhs), t1 - t0, t2 - t1, use, iters, residual)
    scale = _assembly.log_scale(domain)
    excess = () if order == 1 else data.excess  # P1: known data enter by their node values
    return Solution(domain, values, flux, data.dirichlet, diag, scale, excess)
