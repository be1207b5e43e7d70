"""Samples of Gamma uniform in surface measure, and the projection onto Gamma (private).

One sampler for every N-D consumer (the default gains' samples of ``A_delta_d`` and rest
states, the partition of Gamma, the certifier's LAC sizing): each sample is an independent
draw from the normalised area measure of Gamma, exactly, by a construction per shape:

* ball ``|x - c| = R``: ``c + R u``, ``u`` a normalised Gaussian vector;
* box inflated by ``rho`` (``Gamma = box + rho ball``): by Steiner's formula its surface is the
  union over the box's faces ``F`` (free axes ``K``, ``|K| = k``; every other axis at ``lo``
  or ``hi``) of ``F x`` (an orthant of the ``(N-k-1)``-sphere of radius ``rho``), of area
  ``prod_{j in K} L_j * |S^(N-k-1)| rho^(N-k-1) / 2^(N-k)``. Summed over the ``2^(N-k)``
  faces with free axes ``K``, the weight of ``K`` is ``prod L_K |S^(N-k-1)| rho^(N-k-1)``:
  draw ``K`` with that probability, the free coordinates uniform in ``[lo, hi]``, and on the
  fixed axes a normalised Gaussian ``u`` (its signs pick ``lo``/``hi`` uniformly and its
  direction is uniform on the orthant): ``x_j = (hi_j if u_j > 0 else lo_j) + rho u_j``,
  normal ``u``;
* ellipsoid ``sum (x_i/a_i)^2 = 1`` (``rho = 0``): ``x = c + a u`` with ``u`` uniform on the
  unit sphere has density ``prod(a) |u / a|`` times the sphere's, so accepting ``u`` with
  probability ``|u / a| min(a)`` (<= 1) leaves exactly the area measure (rejection).

(Feet of far points ``c + R u`` land on a box's corners and edges only; feet of a thin shell
around Gamma over-weight curved parts by the shell's volume factor ``prod(1 + kappa_i t)``,
2-6x on the rounded edges and corners of radius ``rho = delta/10``.)
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from vpf_sym.control.fields import BandField, RadialBandField
from vpf_sym.control.obstacles import Box, Ellipsoid

MAX_ROUNDS = 200  # ellipsoid rejection rounds (acceptance >= min(a) / max(a) per draw)


def gamma_project(field: BandField, x) -> tuple[np.ndarray, np.ndarray]:
    """Nearest points of Gamma (m, dim) to field points ``x`` (m, dim) and the normals there
    (N-D fields; Gamma = ``A`` inflated by ``rho``)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    if isinstance(field, RadialBandField):
        c = np.asarray(field.region.center)
        u = x - c
        nrm = np.linalg.norm(u, axis=1)
        u = np.where((nrm > 0)[:, None], u / np.maximum(nrm, 1e-300)[:, None], np.eye(len(c))[0])
        return c + field.region.radius * u, u
    _, p, n = field.region.closest(x)
    rho = float(getattr(field, "rho", 0.0))
    return p + rho * n, n


def _sphere_area(m: int) -> float:
    """``|S^m|``, the area of the unit ``m``-sphere in ``R^(m+1)`` (``|S^0| = 2``)."""
    return 2.0 * math.pi ** ((m + 1) / 2) / math.gamma((m + 1) / 2)


def _unit(rng: np.random.Generator, k: int, n: int) -> np.ndarray:
    u = rng.normal(size=(k, n))
    return u / np.linalg.norm(u, axis=1)[:, None]


def box_face_weights(lower, upper, rho: float) -> tuple[list[tuple[int, ...]], np.ndarray]:
    """Free-axis sets ``K`` of the faces of a box and the area of ``box + rho ball`` over all
    faces with free axes ``K`` (module docstring); ``sum`` = the area of Gamma."""
    L = np.asarray(upper, dtype=float) - np.asarray(lower, dtype=float)
    n = len(L)
    sets: list[tuple[int, ...]] = []
    w = []
    for k in range(n):  # |K| = n would be the interior: no surface
        for K in itertools.combinations(range(n), k):
            sets.append(K)
            w.append(float(np.prod(L[list(K)])) * _sphere_area(n - k - 1) * rho ** (n - k - 1))
    return sets, np.array(w)


def _box_samples(lower, upper, rho: float, k: int, rng: np.random.Generator):
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    n = len(lo)
    sets, w = box_face_weights(lo, hi, rho)
    pick = rng.choice(len(sets), size=k, p=w / w.sum())
    p, nrm = np.empty((k, n)), np.zeros((k, n))
    for s in range(k):
        K = list(sets[pick[s]])
        fixed = [j for j in range(n) if j not in K]
        u = _unit(rng, 1, len(fixed))[0]
        p[s, K] = lo[K] + (hi[K] - lo[K]) * rng.random(len(K))
        p[s, fixed] = np.where(u > 0, hi[fixed], lo[fixed]) + rho * u
        nrm[s, fixed] = u
    return p, nrm


def _ellipsoid_samples(center, axes, k: int, rng: np.random.Generator):
    c, a = np.asarray(center, dtype=float), np.asarray(axes, dtype=float)
    got: list[np.ndarray] = []
    total = 0
    for _ in range(MAX_ROUNDS):
        u = _unit(rng, 2 * k, len(a))
        keep = rng.random(len(u)) < np.linalg.norm(u / a, axis=1) * a.min()
        got.append(u[keep])
        total += int(keep.sum())
        if total >= k:
            break
    u = np.concatenate(got)[:k]
    x = c + a * u
    g = u / a
    return x, g / np.linalg.norm(g, axis=1)[:, None]


def area_samples(field: BandField, k: int, rng: np.random.Generator,
                 include=None) -> tuple[np.ndarray, np.ndarray, None]:
    """``k`` points of Gamma (k, dim) drawn from its area measure, their normals (k, dim), and
    None; after the feet on Gamma of the field points ``include`` (j, dim), if given.

    Balls, boxes (Gamma = box inflated by ``rho``) and ellipsoids (``rho = 0``) are sampled
    exactly (module docstring); other regions fall back to the feet of far points
    ``c + 1e3 u`` (not area-uniform; no such N-D field is built today).
    """
    reg = field.region
    dim = field.dim
    rho = float(getattr(field, "rho", 0.0))
    if isinstance(field, RadialBandField):
        u = _unit(rng, k, dim)
        p, n = np.asarray(reg.center) + reg.radius * u, u  # type: ignore[attr-defined]
    elif isinstance(reg, Box):
        p, n = _box_samples(reg.lower, reg.upper, rho, k, rng)
    elif isinstance(reg, Ellipsoid) and rho == 0.0:
        p, n = _ellipsoid_samples(reg.center, reg.semi_axes, k, rng)
    else:
        c = np.asarray(getattr(reg, "center", None) or np.zeros(dim))
        p, n = gamma_project(field, c + 1e3 * _unit(rng, k, dim))
    if include is not None and len(include):
        pi, ni = gamma_project(field, include)
        p, n = np.concatenate([pi, p]), np.concatenate([ni, n])
    return p, n, None
