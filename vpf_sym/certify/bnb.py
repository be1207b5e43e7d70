"""Interval branch-and-bound: rigorous bounds on the sup (or inf) of a function over a set.

The set is a box ``lower <= x <= upper`` intersected with constraints ``lo_j <= g_j(x) <= hi_j``.
Boxes are kept in a priority list ordered by their upper bound of ``f``; each step takes a batch of
the most promising boxes, bisects each one, and bounds ``f`` and the constraints over the children
with :class:`~vpf_sym.certify.sx_interval.IntervalFunction` (natural extension intersected with
the centred form), all children of the batch in one vectorised pass. A child is discarded when a
constraint enclosure misses ``[lo_j, hi_j]`` (no point of it is in the set) or when its upper
bound is below a value already attained at a feasible point. The centre of every child is
evaluated in floats; feasible centres give the lower estimate ``best_value`` (a centre counts as
feasible when its box was proven inside every constraint, or when the float constraint values
are inside). The split coordinate maximises ``width_i x |df/dx_i|`` over the box (Jacobian
enclosure; undecided constraints add their own normalised contributions), with a small
relative-width term that breaks ties. On a box proven feasible where ``df/dx_i > 0`` (``< 0``)
throughout, the sup lies on the face ``x_i = hi_i`` (``lo_i``), and the box is reduced to that
face and bounded again (continuous functions only). Boxes with no representable midpoint left
are final: they stay in the bound but are not split.

Soundness: the reported bound is ``max(best_value, max upper bound over pending boxes)``; every
discarded box had either no feasible point or an upper bound below ``best_value``. So the bound
holds for every point of the set whenever the loop stops, converged or not.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vpf_sym._validate import as_vector
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import IntervalFunction, as_interval_function
from vpf_sym.exceptions import InputError

__all__ = ["BoundResult", "maximize", "minimize"]

# Relative weight of the plain (relative-width) criterion in the split score: breaks ties and
# eventually splits coordinates the enclosures say little about.
_WIDTH_WEIGHT = 1e-3
_BATCH = 1024  # default boxes bisected per step


@dataclass(frozen=True)
class BoundResult:
    """Outcome of :func:`maximize` / :func:`minimize`.

    Attributes:
        sense: ``"max"`` or ``"min"``.
        bound: the rigorous bound: ``>= sup`` (max) or ``<= inf`` (min) over the whole set.
        best_value: ``f`` at ``best_point``, a feasible point found (float evaluation): a lower
            estimate of the sup (max) or an upper estimate of the inf (min); ``-inf``/``inf``
            when no feasible point was found.
        best_point: that point (n,), or None.
        gap: ``|bound - best_value| / max(|bound|, |best_value|)`` (0 when both are 0).
        boxes_explored: boxes bounded in total.
        boxes_pending: boxes still open when the search stopped.
        time: wall time [s].
        converged: the requested gap was reached (else a limit stopped the search; ``bound`` is
            still valid).
    """

    sense: str
    bound: float
    best_value: float
    best_point: np.ndarray | None
    gap: float
    boxes_explored: int
    boxes_pending: int
    time: float
    converged: bool

    @property
    def upper_bound(self) -> float:
        """Upper end of the bracket of the optimum: ``bound`` (max) or ``best_value`` (min)."""
        return self.bound if self.sense == "max" else self.best_value

    @property
    def lower_bound(self) -> float:
        """Lower end of the bracket of the optimum: ``best_value`` (max) or ``bound`` (min)."""
        return self.best_value if self.sense == "max" else self.bound


@dataclass(frozen=True)
class _Constraint:
    g: IntervalFunction
    lo: np.ndarray
    hi: np.ndarray


def _constraints(constraints: Sequence, n: int) -> list[_Constraint]:
    out = []
    for k, item in enumerate(constraints):
        try:
            g, lo, hi = item
        except (TypeError, ValueError) as e:
            raise InputError(f"constraint {k} must be a tuple (g, lo, hi), got {item!r}") from e
        gf = as_interval_function(g)
        if gf.n != n:
            raise InputError(f"constraint {k} takes a vector of size {gf.n}, the box has {n}")
        lo_a = np.broadcast_to(np.asarray(lo, dtype=float), (gf.m,)).copy()
        hi_a = np.broadcast_to(np.asarray(hi, dtype=float), (gf.m,)).copy()
        if np.any(np.isnan(lo_a)) or np.any(np.isnan(hi_a)) or np.any(lo_a > hi_a):
            raise InputError(f"constraint {k} needs lo <= hi, got lo={lo_a}, hi={hi_a}")
        out.append(_Constraint(gf, lo_a, hi_a))
    return out


def _gap(upper: float, lower: float) -> float:
    if upper == lower:
        return 0.0
    if not (np.isfinite(upper) and np.isfinite(lower)):
        return np.inf
    return (upper - lower) / max(abs(upper), abs(lower))


class _Search:
    """State of one maximisation (kept apart from the driver loop for readability)."""

    def __init__(self, f: IntervalFunction, cons: list[_Constraint], lower, upper):
        self.f, self.cons = f, cons
        self.width0 = np.where(upper > lower, upper - lower, 1.0)
        self.best_value = -np.inf
        self.best_point: np.ndarray | None = None
        self.explored = 0

    def offer(self, points: np.ndarray, known: np.ndarray | None = None) -> None:
        """Update ``best_value`` with the feasible points among ``points`` (k, n).

        ``known`` marks points proven feasible already (their box is inside every constraint
        by interval arithmetic); the others are checked by float evaluation.
        """
        if points.shape[0] == 0:
            return
        ok = np.ones(points.shape[0], dtype=bool)
        todo = np.ones(points.shape[0], dtype=bool) if known is None else ~known
        for c in self.cons:
            if not np.any(todo):
                break
            v = c.g.evaluate(points[todo])
            ok[todo] &= np.all((v >= c.lo) & (v <= c.hi), axis=1)
        if not np.any(ok):
            return
        vals = self.f.evaluate(points[ok])[:, 0]
        vals = np.where(np.isnan(vals), -np.inf, vals)
        i = int(np.argmax(vals))
        if vals[i] > self.best_value:
            self.best_value = float(vals[i])
            self.best_point = points[ok][i].copy()

    def bound(self, lo: np.ndarray, hi: np.ndarray, feasible: np.ndarray):
        """Bound ``f`` over boxes; drop infeasible ones.

        Returns the kept boxes' ``lo, hi, ub, split_dim, fully_feasible``.
        """
        self.explored += lo.shape[0]
        keep = np.ones(lo.shape[0], dtype=bool)
        todo = ~feasible  # boxes whose parent was not proven inside every constraint
        inside = feasible.copy()
        inside[todo] = True  # becomes False at the first constraint not proven satisfied
        score = np.zeros(lo.shape)
        width = hi - lo
        idx = np.flatnonzero(todo)
        for c in self.cons:
            if idx.size == 0:
                break
            enc, jac = c.g.enclose(Interval(lo[idx], hi[idx]), with_jacobian=True)
            miss = np.any((enc.hi < c.lo) | (enc.lo > c.hi), axis=1)
            within = np.all((enc.lo >= c.lo) & (enc.hi <= c.hi), axis=1)
            keep[idx[miss]] = False
            inside[idx[~within]] = False
            # constraints still undecided steer the split too
            undecided = ~within & ~miss
            mag = np.max(np.maximum(np.abs(jac.lo), np.abs(jac.hi)), axis=1)
            with np.errstate(invalid="ignore"):
                contrib = _normalise(width[idx] * mag)
            score[idx[undecided]] += contrib[undecided]
            idx = idx[~miss]
        inside &= keep
        lo, hi, inside, score, width = lo[keep], hi[keep], inside[keep], score[keep], width[keep]
        if lo.shape[0] == 0:
            return lo, hi, np.zeros(0), np.zeros(0, dtype=int), inside
        enc, jac = self.f.enclose(Interval(lo, hi), with_jacobian=True)
        ub = enc.hi[:, 0].copy()
        jlo, jhi = jac.lo[:, 0, :].copy(), jac.hi[:, 0, :].copy()
        # Monotone in x_i on a box of feasible points: the sup is on the face x_i = hi_i (or lo_i).
        # (Needs continuity: across a jump the derivative says nothing.)
        if self.f.centred and (not self.cons or np.any(inside)):
            mono = inside if self.cons else np.ones(lo.shape[0], dtype=bool)
            inc = (jlo > 0.0) & mono[:, None]
            dec = (jhi < 0.0) & mono[:, None]
            lo = np.where(inc, hi, lo)
            hi = np.where(dec, lo, hi)
            width = hi - lo
            score = np.where(inc | dec, 0.0, score)
            moved = np.flatnonzero(np.any(inc | dec, axis=1))
            if moved.size:  # bound the reduced boxes again: their old bound is loose
                enc2, jac2 = self.f.enclose(Interval(lo[moved], hi[moved]), with_jacobian=True)
                ub[moved] = np.minimum(ub[moved], enc2.hi[:, 0])
                jlo[moved], jhi[moved] = jac2.lo[:, 0, :], jac2.hi[:, 0, :]
        score[inside] = 0.0
        with np.errstate(invalid="ignore"):  # 0 width x inf slope
            score += _normalise(width * np.maximum(np.abs(jlo), np.abs(jhi)))
        hint = getattr(self.f, "split_weights", None)
        blind = ~np.all(np.isfinite(jlo) & np.isfinite(jhi), axis=1)
        if hint is not None and np.any(blind):  # e.g. D^-1 not enclosed yet: the function's
            score[blind] = hint(lo[blind], hi[blind])  # own hint of where to split
        rel = width / self.width0
        score += _WIDTH_WEIGHT * rel / np.maximum(rel.max(axis=1, keepdims=True), 1e-300)
        mid = 0.5 * lo + 0.5 * hi
        splittable = (mid > lo) & (mid < hi)  # a representable midpoint exists
        score = np.where(splittable, score, -1.0)
        dim = np.argmax(score, axis=1)
        dim = np.where(splittable.any(axis=1), dim, -1)  # nothing left to split: final
        self.offer(np.clip(0.5 * lo + 0.5 * hi, lo, hi), inside)
        return lo, hi, ub, dim, inside


def _normalise(contrib: np.ndarray) -> np.ndarray:
    """Rows scaled to sum 1; rows with non-finite or all-zero entries fall back to uniform 0."""
    contrib = np.where(np.isnan(contrib), np.inf, contrib)
    bad = ~np.all(np.isfinite(contrib), axis=1)
    s = contrib.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(s > 0.0, contrib / s, 0.0)
    return np.where(bad[:, None], np.where(np.isinf(contrib), 1.0, 0.0), out)


def maximize(
    f,
    lower,
    upper,
    constraints: Sequence = (),
    rel_gap: float = 0.05,
    abs_gap: float = 0.0,
    max_boxes: int = 2_000_000,
    max_time: float = 60.0,
    batch: int | None = None,
    initial_points=None,
    progress: bool | None = None,
    desc: str = "branch-and-bound",
) -> BoundResult:
    """Rigorous upper bound of ``sup f(x)`` over ``{lower <= x <= upper, lo_j <= g_j(x) <= hi_j}``.

    Args:
        f: scalar-output ``casadi.Function`` of one vector input (n,) (SX, or MX that expands),
            or an :class:`IntervalFunction`.
        lower, upper: the box (n,), finite, ``lower <= upper``; or (k, n): the set is the union
            of k boxes (e.g. the 2N faces of a cube that parametrise a ball, see
            :func:`vpf_sym.certify.sets.ball_faces`).
        constraints: tuples ``(g, lo, hi)``: ``g`` a Function of the same input with output (m,),
            ``lo``/``hi`` scalars or (m,) (``-inf``/``inf`` for one-sided).
        rel_gap: stop when ``(bound - best_value) / max(|bound|, |best_value|) <= rel_gap``.
        abs_gap: or when ``bound - best_value <= abs_gap`` (useful when the sup is near 0).
        max_boxes: stop after bounding this many boxes.
        max_time: stop after this wall time [s].
        batch: boxes bisected per vectorised step (None: the function's ``bnb_batch``
            attribute if it has one, else 1024; the ``D^-1`` forms ask for more, their
            per-step overhead is larger).
        initial_points: (k, n) candidate points (e.g. from local optimisation) to seed
            ``best_value``.
        progress: show a tqdm bar (None: only on a terminal).
        desc: label of the progress bar.

    Returns:
        :class:`BoundResult` with ``sense="max"``.

    Raises:
        InputError: malformed box, constraints or limits.
    """
    t0 = time.perf_counter()
    F = as_interval_function(f)
    if F.m != 1:
        raise InputError(f"f must have a scalar output, has {F.m} outputs")
    lower, upper = _roots(lower, upper, F.n)
    if batch is None:
        batch = int(getattr(F, "bnb_batch", _BATCH))
    if rel_gap < 0.0 or abs_gap < 0.0 or batch < 1 or max_boxes < 1:
        raise InputError("rel_gap and abs_gap must be >= 0, batch and max_boxes >= 1")
    search = _Search(F, _constraints(constraints, F.n), lower.min(axis=0), upper.max(axis=0))
    if initial_points is not None:
        search.offer(np.atleast_2d(np.asarray(initial_points, dtype=float)))

    lo, hi, ub, dim, feas = search.bound(lower, upper, np.zeros(lower.shape[0], dtype=bool))
    bar = _progress_bar(progress, desc)
    converged = False
    try:
        while True:
            top = ub.max() if ub.size else -np.inf
            bound = max(search.best_value, top)
            gap = _gap(bound, search.best_value)
            if ub.size == 0 or gap <= rel_gap or bound - search.best_value <= abs_gap:
                converged = True
                break
            if search.explored >= max_boxes or time.perf_counter() - t0 > max_time:
                break
            key = np.where(dim >= 0, ub, -np.inf)  # points (dim -1) are final
            n_split = int(np.count_nonzero(dim >= 0))
            if n_split == 0:
                break
            k = min(batch, n_split)
            pick = np.argpartition(-key, k - 1)[:k] if k < ub.size else np.flatnonzero(dim >= 0)
            rest = np.ones(ub.size, dtype=bool)
            rest[pick] = False
            c_lo, c_hi = _bisect(lo[pick], hi[pick], dim[pick])
            c_feas = np.repeat(feas[pick], 2)
            n_lo, n_hi, n_ub, n_dim, n_feas = search.bound(c_lo, c_hi, c_feas)
            alive = n_ub >= search.best_value
            lo = np.concatenate([lo[rest], n_lo[alive]])
            hi = np.concatenate([hi[rest], n_hi[alive]])
            ub = np.concatenate([ub[rest], n_ub[alive]])
            dim = np.concatenate([dim[rest], n_dim[alive]])
            feas = np.concatenate([feas[rest], n_feas[alive]])
            if bar is not None:
                bar.update(c_lo.shape[0])
                bar.set_postfix(bound=f"{bound:.6g}", best=f"{search.best_value:.6g}",
                                gap=f"{gap:.3g}", pending=ub.size, refresh=False)
    finally:
        if bar is not None:
            bar.close()
    top = ub.max() if ub.size else -np.inf
    bound = float(max(search.best_value, top))
    return BoundResult(
        sense="max",
        bound=bound,
        best_value=float(search.best_value),
        best_point=search.best_point,
        gap=0.0 if bound == search.best_value else _gap(bound, search.best_value),
        boxes_explored=search.explored,
        boxes_pending=int(ub.size),
        time=time.perf_counter() - t0,
        converged=converged,
    )


def _roots(lower, upper, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate the root box(es): (n,) or (k, n) finite bounds with lower <= upper."""
    lo = np.asarray(lower, dtype=float)
    if lo.ndim == 2:
        from vpf_sym._validate import as_points

        lo = as_points("lower", lower, n)
        hi = as_points("upper", upper, n)
        if hi.shape != lo.shape:
            raise InputError(f"lower and upper must have one shape, got {lo.shape} and {hi.shape}")
    else:
        lo = as_vector("lower", lower, n)[None, :]
        hi = as_vector("upper", upper, n)[None, :]
    if np.any(lo > hi):
        raise InputError(f"lower must be <= upper, got lower={lo.tolist()}, upper={hi.tolist()}")
    return lo, hi


def _bisect(lo: np.ndarray, hi: np.ndarray, dim: np.ndarray):
    """Split each box in two at the midpoint of coordinate ``dim``; children interleaved."""
    rows = np.arange(lo.shape[0])
    mid = 0.5 * lo[rows, dim] + 0.5 * hi[rows, dim]
    left_hi = hi.copy()
    left_hi[rows, dim] = mid
    right_lo = lo.copy()
    right_lo[rows, dim] = mid
    c_lo = np.stack([lo, right_lo], axis=1).reshape(-1, lo.shape[1])
    c_hi = np.stack([left_hi, hi], axis=1).reshape(-1, lo.shape[1])
    return c_lo, c_hi


def minimize(f, lower, upper, constraints: Sequence = (), **kwargs) -> BoundResult:
    """Rigorous lower bound of ``inf f(x)`` over the set (the mirror of :func:`maximize`).

    Same arguments as :func:`maximize`; returns a :class:`BoundResult` with ``sense="min"``,
    ``bound <= inf f`` and ``best_value`` the smallest value found at a feasible point.
    """
    F = as_interval_function(f)
    neg = F.negated()  # D^-1 forms keep their own enclosures
    r = maximize(neg, lower, upper, constraints, **kwargs)
    return BoundResult(
        sense="min",
        bound=-r.bound,
        best_value=-r.best_value,
        best_point=r.best_point,
        gap=r.gap,
        boxes_explored=r.boxes_explored,
        boxes_pending=r.boxes_pending,
        time=r.time,
        converged=r.converged,
    )


def _progress_bar(progress: bool | None, desc: str):
    if progress is False or (progress is None and not sys.stderr.isatty()):
        return None
    from tqdm.auto import tqdm

    return tqdm(desc=desc, unit="box", leave=False, disable=None if progress is None else False)
