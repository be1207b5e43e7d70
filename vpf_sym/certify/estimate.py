"""Lower estimates of a sup (upper estimates of an inf): dense sampling and multi-start IPOPT.

Both return the value at a feasible point they found, so they can only under-estimate a sup; the
rigorous side is :mod:`vpf_sym.certify.bnb`. The gap between the two brackets the truth.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.stats import qmc

from vpf_sym._validate import as_vector
from vpf_sym.certify.sx_interval import as_interval_function
from vpf_sym.exceptions import InputError

__all__ = ["Estimate", "optimize_sup", "sample_sup"]

# A local solution counts as feasible when it violates the constraints or bounds by at most this
# (IPOPT's default constraint tolerance is 1e-8 on scaled problems).
_FEAS_TOL = 1e-7


@dataclass(frozen=True)
class Estimate:
    """A value attained at a feasible point: a lower estimate of a sup (``sense="max"``).

    Attributes:
        sense: ``"max"`` or ``"min"``.
        value: the best value found (``-inf``/``inf`` when no feasible point was found).
        point: its argument (n,), or None.
        evaluations: points evaluated (samples or IPOPT starts).
        feasible: how many of those were feasible.
        time: wall time [s].
        method: ``"sampling"`` or ``"ipopt"``.
    """

    sense: str
    value: float
    point: np.ndarray | None
    evaluations: int
    feasible: int
    time: float
    method: str


def _setup(f, lower, upper, constraints):
    F = as_interval_function(f)
    if F.m != 1:
        raise InputError(f"f must have a scalar output, has {F.m} outputs")
    lower = as_vector("lower", lower, F.n)
    upper = as_vector("upper", upper, F.n)
    if np.any(lower > upper):
        raise InputError(f"lower must be <= upper, got lower={lower}, upper={upper}")
    cons = []
    for k, item in enumerate(constraints):
        try:
            g, lo, hi = item
        except (TypeError, ValueError) as e:
            raise InputError(f"constraint {k} must be a tuple (g, lo, hi), got {item!r}") from e
        G = as_interval_function(g)
        cons.append((G, np.broadcast_to(np.asarray(lo, float), (G.m,)),
                     np.broadcast_to(np.asarray(hi, float), (G.m,))))
    return F, lower, upper, cons


def _feasible(cons, points: np.ndarray, tol: float = 0.0) -> np.ndarray:
    ok = np.ones(points.shape[0], dtype=bool)
    for G, lo, hi in cons:
        v = G.evaluate(points)
        ok &= np.all((v >= lo - tol) & (v <= hi + tol), axis=1)
    return ok


def _sobol(lower, upper, n: int, seed: int) -> np.ndarray:
    d = lower.shape[0]
    sampler = qmc.Sobol(d, scramble=True, seed=np.random.default_rng(seed))
    u = sampler.random_base2(max(0, math.ceil(math.log2(max(n, 1)))))[:n]
    return lower + u * (upper - lower)


def sample_sup(f, lower, upper, constraints: Sequence = (), n: int = 65536, seed: int = 0,
               sense: str = "max") -> Estimate:
    """Best value of ``f`` over ``n`` scrambled-Sobol points of the box that satisfy the
    constraints (see :func:`vpf_sym.certify.bnb.maximize` for the arguments).

    ``sense="min"`` gives the smallest value instead (an upper estimate of the inf).
    """
    t0 = time.perf_counter()
    F, lower, upper, cons = _setup(f, lower, upper, constraints)
    sign = _sign(sense)
    pts = _sobol(lower, upper, n, seed)
    ok = _feasible(cons, pts)
    value, point = -np.inf, None
    if np.any(ok):
        vals = sign * F.evaluate(pts[ok])[:, 0]
        vals = np.where(np.isnan(vals), -np.inf, vals)
        i = int(np.argmax(vals))
        value, point = float(vals[i]), pts[ok][i].copy()
    return Estimate(sense, sign * value, point, pts.shape[0], int(ok.sum()),
                    time.perf_counter() - t0, "sampling")


def _sign(sense: str) -> float:
    if sense not in ("max", "min"):
        raise InputError(f"sense must be 'max' or 'min', got {sense!r}")
    return 1.0 if sense == "max" else -1.0


def optimize_sup(f, lower, upper, constraints: Sequence = (), n_starts: int = 8, seed: int = 0,
                 starts=None, sense: str = "max", max_iter: int = 200) -> Estimate:
    """Multi-start local maximisation with CasADi ``nlpsol`` (IPOPT, quiet).

    Starting points: ``starts`` (k, n) if given, plus the best feasible points of a 1024-point
    Sobol sample (up to ``n_starts`` in all). A local solution within ``_FEAS_TOL`` of the set
    but outside it (IPOPT stops at tolerance) is pulled back onto the segment to its feasible
    start, so the value reported, ``f`` at a point of the set, never exceeds the sup.

    Returns:
        :class:`Estimate` with ``method="ipopt"``: the worst-case state found.
    """
    t0 = time.perf_counter()
    F, lower, upper, cons = _setup(f, lower, upper, constraints)
    sign = _sign(sense)
    x = ca.SX.sym("x", F.n)
    g = ca.vertcat(*[G.function(x) for G, _, _ in cons]) if cons else ca.SX(0, 1)
    lbg = np.concatenate([lo for _, lo, _ in cons]) if cons else np.zeros(0)
    ubg = np.concatenate([hi for _, _, hi in cons]) if cons else np.zeros(0)
    opts: dict = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter}
    solver = ca.nlpsol("sup", "ipopt", {"x": x, "f": -sign * F.function(x), "g": g}, opts)

    cand = _sobol(lower, upper, 1024, seed)
    ok = _feasible(cons, cand)
    pool = cand[ok] if np.any(ok) else cand
    order = np.argsort(-sign * F.evaluate(pool)[:, 0])
    x0s = [] if starts is None else list(np.atleast_2d(np.asarray(starts, dtype=float)))
    x0s += list(pool[order[: max(0, n_starts - len(x0s))]])

    value, point, n_ok = -np.inf, None, 0
    for x0 in x0s:
        try:
            sol = solver(x0=np.clip(x0, lower, upper), lbx=lower, ubx=upper, lbg=lbg, ubg=ubg)
        except RuntimeError:
            continue  # a failed local solve is just a start that gave nothing
        xs = np.asarray(sol["x"]).ravel()
        tol = _FEAS_TOL * np.maximum(1.0, np.abs(upper - lower))
        if np.any(xs < lower - tol) or np.any(xs > upper + tol):
            continue
        xs = np.clip(xs, lower, upper)
        if not _feasible(cons, xs[None, :], _FEAS_TOL)[0]:
            continue
        if not _feasible(cons, xs[None, :])[0]:
            fixed = _repair(cons, xs, np.clip(x0, lower, upper))
            if fixed is None:
                continue
            xs = fixed
        n_ok += 1
        v = float(sign * F.evaluate(xs[None, :])[0, 0])
        if v > value:
            value, point = v, xs
    return Estimate(sense, sign * value, point, len(x0s), n_ok, time.perf_counter() - t0, "ipopt")


def _repair(cons, x: np.ndarray, x_in: np.ndarray) -> np.ndarray | None:
    """The point nearest ``x`` on the segment ``[x_in, x]`` that is feasible (bisection), or
    None when ``x_in`` itself is not feasible."""
    if not _feasible(cons, x_in[None, :])[0]:
        return None
    good, bad = 0.0, 1.0  # fractions of the way from x_in to x
    for _ in range(60):
        t = 0.5 * (good + bad)
        if _feasible(cons, (x_in + t * (x - x_in))[None, :])[0]:
            good = t
        else:
            bad = t
    return x_in + good * (x - x_in)
