"""Rigorous capacity bounds of a box band and the flux of a band field through a level (private).

For the harmonic ``V1n`` of a band (``C`` on Gamma = box + rho ball, 0 on Gamma_delta) the
flux ``-int grad V1n . e_n dS`` through every level ``q_n = t delta`` equals ``C cap`` (Gauss),
where ``cap = int |grad V|^2`` is the capacity of the condenser with ``V = 1`` on Gamma.
Thomson's principle (any unit-flux field bounds ``1/cap`` from above) and Dirichlet's principle
(any admissible potential bounds ``cap`` from above) bracket it with explicit trial fields, so a
tabulated field whose flux leaves the bracket is not the harmonic field: a check of a BEM build
that needs no reference solve (it caught a 25 % weak 5-D box solution, session 4).

* lower (Thomson): the flux carried along the normals of Gamma, face by face; a face with
  ``m`` curved axes has area factor ``J(q) = ((rho + q)/rho)^(m-1)``, so
  ``cap >= sum_faces area_face / int_0^delta dq / J``;
* upper (Dirichlet): ``V = phi(q_n)``, optimal ``phi``: ``cap <= 1 / int_0^delta dq / A(q)``
  with ``A(q)`` the Steiner area of the level ``q``.
Both are exact for a ball (a box of zero sides).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad

from vpf_sym.control._gamma_samples import _box_samples, box_face_weights


def _inv_area_factor(m: int, rho: float, delta: float) -> float:
    """``int_0^delta dq / J(q)`` for a face with ``m`` curved axes (``J`` above)."""
    if m == 1:
        return delta
    if m == 2:
        return rho * math.log1p(delta / rho)
    return rho / (m - 2) * (1.0 - (rho / (rho + delta)) ** (m - 2))


def box_capacity_bounds(lower, upper, rho: float, delta: float) -> tuple[float, float]:
    """Rigorous ``(lower, upper)`` bounds on the capacity of the band of a box.

    Args:
        lower, upper: box corners, shape (N,).
        rho: rounding radius of Gamma (> 0); delta: band width (> 0), same units.
    Returns:
        Bounds on ``int |grad V|^2`` for ``V = 1`` on Gamma, 0 on Gamma_delta (units^(N-2)).
    """
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    n = lo.size
    sets, w = box_face_weights(lo, hi, rho)
    low = sum(wk / _inv_area_factor(n - len(K), rho, delta) for K, wk in zip(sets, w, strict=True))
    up = 1.0 / quad(lambda q: 1.0 / box_face_weights(lo, hi, rho + q)[1].sum(), 0.0, delta,
                    epsabs=0.0, epsrel=1e-12)[0]
    return float(low), float(up)


def box_level_flux(grad, lower, upper, rho: float, level: float, samples: int,
                   rng: np.random.Generator) -> tuple[float, float]:
    """Monte Carlo flux ``-int grad . e_n dS`` through the level ``q_n = level`` of a box band.

    Args:
        grad: callable, points (k, N) -> gradients (k, N) (e.g. ``field.grad_V1n``).
        lower, upper: box corners (N,); rho: rounding radius; level: ``q_n`` of the surface.
        samples: number of area-uniform points; rng: the generator.
    Returns:
        ``(flux, standard error)``.
    """
    p, nrm = _box_samples(lower, upper, rho + level, samples, rng)
    area = float(box_face_weights(lower, upper, rho + level)[1].sum())
    f = -np.sum(np.asarray(grad(p)) * nrm, axis=1) * area
    return float(f.mean()), float(f.std() / math.sqrt(samples))
