"""``Q_n`` of the N-D orthant table fields across the face seams and piece breaks (issue #4).

Two faces' tangential interpolants meet at ``w_i = w_j`` (the end ``b2`` of the tangent
axis's second piece); their slopes along ``e_i - e_j`` differ, so the one-face gradient jumps
there (6-D box: up to ~100 deg). The gradient is now the face partition of unity of
:func:`vpf_sym.control._orthant_blends.blend_weights`. Checked on 4-, 5- and 6-D boxes and
ellipsoids on the production charts (``_spatial_nd._chart_and_maps``) with tables filled per
face from a function of that face's chart coordinates (the faces' tables disagree at the seams
by ~10 % of ``C``, far more than a BEM table's, so an unblended seam shows a jump of degrees):

* one-sided limits at random face-seam points (``X(i, u, q)`` with one tangent coordinate at
  ``b2 -+ h``) agree in all three numeric paths (batch, ``_sample1``, compiled kernel), and
  the one-face gradient (the old code) does not;
* away from the layers (``w_k / w_max <= 1 - BLEND`` for every ``k != i``) the gradient is
  the one-face one bit for bit; inside them it is ``sum_k a_k grad_k / sum_k a_k`` with
  ``grad_k`` recomputed here from ``OrthantChart.coords`` and ``_interp`` per face;
* on Gamma the blend keeps ``Q_n = e_n`` (every face's gradient is along ``e_n`` there).

Piece breaks (boxes): each tangent axis has a flat piece (``u_j = z_j``) and an arc piece
(``u_j = hi_j + L atan2(z_j - hi_j, w_i)``); at ``z_j = hi_j`` the interpolant is C0 but its
slope and the chart gradient change. Each slot's term of the gradient is blended over the two
pieces in the layer ``|z_j - hi_j| < PIECE |w|`` (:func:`~vpf_sym.control._orthant_chart.
piece_weights`, :func:`~vpf_sym.control._orthant_chart.face_grad`): one-sided limits at random
break points agree in all paths (and not for the one-piece gradient); away from both kinds of
layer the gradient is the old one bit for bit; inside, it equals a reference rebuilt here from
both pieces' forced stencils (``_interp(force=...)``) and their continued charts, composed with
the face partition of unity; the twin gives the same at points in both layers at once.

Level switches: along the level axis each point uses the 4-level stencil of
:func:`~vpf_sym.control._orthant_blends.level_start`; at the interior level nodes where it
switches the interpolant is C0 only, so ``F_s`` and ``Q_n`` jumped there. Within ``|us - l| <
LAM`` of such a node ``F_s`` is the smoothstep blend of the two stencils' slopes (then floored):
one-sided limits at random switching-level points agree in all paths (and not with ``LAM =
0``, the old code); away from the level layers the gradient is the ``LAM = 0`` one bit for bit;
inside, ``F_s`` equals a reference rebuilt here from both stencils (``level_start`` forced);
the twin gives the same at points in the level, piece and face layers at once.

Centre planes (the fold ``z = c + |x - c|``): the table is even, but its slot cubic's slope
on the plane (``u_j = b0``) is not 0, so the unfolded gradient's ``j`` component flipped sign
there (6-D ur5 box: ``Q_n`` jumps median 3.1, max 17 deg). Within ``FOLD`` first-piece cells of
the plane the slot slope fades to 0 (``_orthant_blends.fold_weights``): one-sided limits across
the planes agree in all paths (and not with ``FOLD = 0``).
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.control import _orthant_blends as OB
from vpf_sym.control import _orthant_chart as O
from vpf_sym.control import _orthant_kernel as KN
from vpf_sym.control import _spatial_nd as S
from vpf_sym.control.fields import C_V1N
from vpf_sym.control.obstacles import Box, Ellipsoid

# Seam step h = 1e-9 of the axis range: the blended gradient is Lipschitz (cubic stencils,
# chart gradients ~1 / delta, smoothstep slope 1.5 / BLEND), so the one-sided limits differ
# by ~1e3 h |grad| ~ 1e-6 relative = ~6e-5 deg; the one-face jumps here are >= 0.1 deg.
SEAM_H = 1e-9
# Level switch: the same step h = 1e-9 delta in q; the blended F_s is Lipschitz in us (cubic
# rows, smoothstep slope 1.5 / (2 LAM) = 3), so the limits differ by ~1e-6 relative as above.
LEVEL_H = 1e-9
# The stand-in's level profile (1 - t, sin(pi t)) is smooth: a stencil switch changes F_s by the
# cubics' slope error only (old code, 40 points per field: median 0.04-0.07, max 0.26-0.61 deg)
OLD_LEVEL_JUMP_DEG = 0.01
SEAM_TOL_DEG = 1e-3
OLD_JUMP_DEG = 0.1  # the one-face gradient's median jump must exceed this (the test can fail)
# Same formulas in the same order, summation order aside (test_control_sample_fast): 5e-13.
PATH_TOL = 5e-13
# On Gamma every face's tangential slopes vanish (constant end level): Q_n = e_n to rounding.
HOPF_TOL = 1e-12
DELTA, INNER = 0.3, 0.12
FIELDS = {
    "box4": Box((-0.2, -0.1, -0.15, -0.1), (0.2, 0.1, 0.15, 0.25), name="box4"),
    "ellipsoid4": Ellipsoid((0.0, 0.1, 0.0, -0.1), (0.5, 0.4, 0.3, 0.45), name="e4"),
    "box5": Box((-0.15,) * 5, (0.15, 0.2, 0.1, 0.15, 0.25), name="box5"),
    "ellipsoid5": Ellipsoid((0.1, 0.0, -0.1, 0.2, 0.0), (0.5, 0.4, 0.45, 0.35, 0.3), name="e5"),
    "box6": Box((-0.2,) * 6, (0.2, 0.2, 0.15, 0.2, 0.2, 0.25), name="box6"),
}


def _table(ch, nq: int, top: float, rng) -> np.ndarray:
    """(N, nmax^(N-1), nq): ``top (1 - t) + 0.1 top sin(pi t) (sum_j p_j cos(3 u_j) + i)``
    at face ``i``'s chart nodes and level ``t``; ends exact (``top``, 0)."""
    n = ch.dim
    nmax = int(ch.sizes.max())
    t = np.linspace(0.0, 1.0, nq)
    out = np.zeros((n, nmax ** (n - 1), nq))
    p = rng.uniform(-1.0, 1.0, n)
    for i in range(n):
        cols = [j for j in range(n) if j != i]
        blk = out[i].reshape((nmax,) * (n - 1) + (nq,))
        grids = np.meshgrid(*[ch.nodes(j) for j in cols], indexing="ij")
        bump = sum(p[k] * np.cos(3.0 * g) for k, g in enumerate(grids)) + 0.3 * i
        sub = tuple(slice(0, int(ch.sizes[j])) for j in cols)
        blk[sub] = top * (1.0 - t) + 0.1 * top * np.sin(np.pi * t) * bump[..., None]
    return out


@pytest.fixture(scope="module", params=sorted(FIELDS))
def field(request) -> S.NdSpatialBandField:
    return _build(request.param)


def _build(name: str) -> S.NdSpatialBandField:
    reg = FIELDS[name]
    rho = 0.1 * DELTA if isinstance(reg, Box) else 0.0
    ch, _, kappa = S._chart_and_maps(reg, DELTA, rho)
    kappa += S.GRADING * DELTA
    rng = np.random.default_rng(7)
    return S.NdSpatialBandField(reg, DELTA, INNER, rho, ch, _table(ch, S.NQ, C_V1N, rng),
                                _table(ch, S.NQ2, 1.0, rng), kappa, kappa + INNER, None, None)


def _switch_q(fld, m: int, rng, span: float = 0.0) -> np.ndarray:
    """(m,) band coordinates ``q`` at random interior level nodes ``l`` where the level stencil
    switches, moved by ``us - l`` uniform in ``(-span, span) LAM`` (graded levels: ``us = s (nq
    - 1)``, ``q = kappa expm1(s log1p(delta / kappa))``, the inverse of ``_qmap``)."""
    nq = fld.F1.shape[-1]
    sw = [lv for lv in range(1, nq - 1)
          if OB.level_start1(lv - 0.5, nq) != OB.level_start1(lv + 0.5, nq)]
    us = rng.choice(sw, m) + span * OB.LAM * rng.uniform(-1.0, 1.0, m)
    q = fld.kappa1 * np.expm1(us / (nq - 1) * np.log1p(fld.delta / fld.kappa1))
    assert np.allclose(S._qmap(q, 0.0, fld.delta, fld.kappa1)[0] * (nq - 1), us, atol=1e-12)
    return q


def _level_pairs(fld, m: int, rng, near_break: int = 0, col: int = 0,
                 span: float = 0.0) -> np.ndarray:
    """(2, m, N): points just below / above a random switching level node (``h = LEVEL_H
    delta`` in ``q``; ``span``: moved as in :func:`_switch_q`) at random chart coordinates
    (``col``: one coordinate also within 0.2 % of the arc piece below its face seam
    ``b2``, 2, or piece break, 1; ``near_break`` as :func:`_seam_pairs`)."""
    ch, n = fld.chart, fld.dim
    q = _switch_q(fld, m, rng, span)
    out = np.empty((2, m, n))
    for r in range(m):
        i = int(rng.integers(n))
        cols = [k for k in range(n) if k != i]
        u = np.array([rng.uniform(ch.breaks[k, 0], ch.breaks[k, 2]) for k in cols])
        t = int(rng.integers(n - 1)) if col else -1
        if col:
            b = ch.breaks[cols[t]]
            u[t] = b[col] - 0.002 * rng.uniform() * (b[2] - b[1])
        for k in rng.permutation([k for k in range(n - 1) if k != t])[:near_break]:
            u[k] = ch.breaks[cols[k], 1] + rng.uniform(-0.3, 0.3) * OB.PIECE * ch.rho
        h = LEVEL_H * fld.delta
        pts = np.concatenate([ch.points(i, u[None], q[r] - h), ch.points(i, u[None], q[r] + h)])
        out[:, r] = ch.c + rng.choice([-1.0, 1.0], n) * (pts - ch.c)
    return out


def _face_grad(fld, x: np.ndarray, face: np.ndarray, pieces: bool = True) -> np.ndarray:
    """Face ``face``'s table gradient (m, N) at ``x`` (m, N): the one-face, one-piece formula
    (``pieces=False``, the old code) or (boxes) the piece blend: slot ``t``'s term
    ``(1 - a) D_F e_j + a D_A (g_j e_j + g_i e_i)``, and in the level term ``F_s s' e`` both
    ``F_s`` and ``e`` with ``sum_t ((1 - a) X_F + a X_A - X)`` added; ``D``, ``F_s`` of the
    flat / arc piece from its forced stencil at its continued chart coordinate (``u = z_j`` /
    ``hi_j + L atan2(z_j - hi_j, w_i)``), ``e`` of the piece the normal of ``w`` with ``w_j``
    set to 0 / ``z_j - hi_j``; ``a`` the arc weight of ``piece_weights``."""
    ch = fld.chart
    d, _, e = fld.region.closest(x)
    c = ch.c
    sg = np.where(x >= c, 1.0, -1.0)
    z = c + np.abs(x - c)
    _, u, gu, cols = ch.coords(z, face)
    s, ds_dq = S._qmap(d - fld.rho, 0.0, fld.delta, fld.kappa1)
    _, du, dsv = O._interp(fld.F1, ch, face, u, cols, s)
    fw = OB.fold_weights(ch, u, cols)  # slot slopes fade to 0 on the centre planes
    if not pieces or ch.kind != "box":
        return (dsv * ds_dq)[:, None] * e + sg * np.einsum("mt,mtk->mk", du * fw, gu)
    m, r = len(x), np.arange(len(x))
    w = ch.weights(z)
    a_all, wi = OB.piece_weights(z, ch.hi, w), w[r, face]
    term, fs, en = np.zeros_like(x), dsv.copy(), e.copy()
    fade = np.array([OB.end_fade1(float(v)) for v in s])
    for t in range(fld.dim - 1):
        j = cols[:, t]
        zj, hj, a = z[r, j], ch.hi[j], a_all[r, j]
        dd = zj - hj
        uf, ua = u.copy(), u.copy()
        uf[:, t], ua[:, t] = zj, hj + ch.L * np.arctan2(dd, wi)
        _, dF, sF = O._interp(fld.F1, ch, face, uf, cols, s, force=(t, np.zeros(m, int)))
        _, dA, sA = O._interp(fld.F1, ch, face, ua, cols, s, force=(t, np.ones(m, int)))
        den = dd * dd + wi * wi
        term[r, j] += ((1.0 - a) * dF[:, t] + a * dA[:, t] * ch.L * wi / den) * fw[:, t]
        term[r, face] += a * dA[:, t] * (-ch.L * dd / den) * fw[:, t]
        fs += (1.0 - a) * sF + a * sA - dsv
        wf, wa = w.copy(), w.copy()
        wf[r, j], wa[r, j] = 0.0, dd
        ef = sg * wf / np.linalg.norm(wf, axis=1)[:, None]
        ea = sg * wa / np.linalg.norm(wa, axis=1)[:, None]
        en += fade[:, None] * (
            (1.0 - a)[:, None] * ef + a[:, None] * ea - e)
    return (fs * ds_dq)[:, None] * en + sg * term


def _piece_layer(fld, x: np.ndarray) -> np.ndarray:
    """(m,): some tangent axis of the chosen face is in its piece-break layer (boxes)."""
    ch = fld.chart
    if ch.kind != "box":
        return np.zeros(len(x), bool)
    z = ch.c + np.abs(x - ch.c)
    w = ch.weights(z)
    a = OB.piece_weights(z, ch.hi, w)
    lay = (a > 0) & (a < 1)
    lay[np.arange(len(x)), np.argmax(w, axis=1)] = False
    return lay.any(axis=1)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _seam_pairs(fld, m: int, rng, q: np.ndarray | None = None, col: int = 2,
                near_break: int = 0) -> np.ndarray:
    """(2, m, N): points just before / after a random face seam (face ``i`` -> ``j``,
    ``col = 2``) or piece break (``col = 1``); ``near_break`` other tangent coordinates put
    within 0.3 PIECE rho of their piece break (in its layer: |w| >= rho)."""
    ch, n = fld.chart, fld.dim
    out = np.empty((2, m, n))
    qs = rng.uniform(0.05, 0.95, m) * DELTA if q is None else q
    for r in range(m):
        i = int(rng.integers(n))
        cols = [k for k in range(n) if k != i]
        t = int(rng.integers(n - 1))
        j = cols[t]
        u = np.array([rng.uniform(ch.breaks[k, 0], ch.breaks[k, 2]) for k in cols])
        others = [k for k in range(n - 1) if k != t]
        for k in rng.permutation(others)[:near_break]:
            u[k] = ch.breaks[cols[k], 1] + rng.uniform(-0.3, 0.3) * OB.PIECE * ch.rho
        uu = np.tile(u, (2, 1))
        h = SEAM_H * (ch.breaks[j, 2] - ch.breaks[j, 0])
        uu[0, t], uu[1, t] = ch.breaks[j, col] - h, ch.breaks[j, col] + h
        pts = ch.points(i, uu, float(qs[r]))
        sgn = rng.choice([-1.0, 1.0], n)  # any orthant
        out[:, r] = ch.c + sgn * (pts - ch.c)
    return out


def _paths(fld, x: np.ndarray) -> dict[str, np.ndarray]:
    """Q_n (m, N) of the batch path, ``_sample1`` and the compiled kernel."""
    single = [fld._sample1(p[None]).Qn[0] for p in x]
    comp = [KN.sample1_compiled(fld, p[None]) for p in x]
    assert all(k is not None for k in comp), "numba kernel unavailable"
    return {"batch": fld.sample(x).Qn, "python": np.array(single),
            "compiled": np.array([k.Qn[0] for k in comp])}


def _assert_paths_continuous(fld, before, after, what: str) -> None:
    """Q_n of every path (:func:`_paths`) agrees across the pairs to ``SEAM_TOL_DEG``."""
    qa, qb = _paths(fld, before), _paths(fld, after)
    for name in qa:
        jump = _angle_deg(qa[name], qb[name])
        assert jump.max() <= SEAM_TOL_DEG, f"{name}: {what} jump {jump.max():.3g} deg"


def test_one_sided_limits_agree_at_face_seams(field):
    rng = np.random.default_rng(1)
    before, after = _seam_pairs(field, 60, rng)
    old = _angle_deg(_one_face(field, before), _one_face(field, after))
    assert np.median(old) > OLD_JUMP_DEG, f"stand-in seams too mild: {np.median(old):.3g}"
    _assert_paths_continuous(field, before, after, "seam")


def _one_face(fld, x: np.ndarray, pieces: bool = True) -> np.ndarray:
    c = fld.chart.c
    w = fld.chart.weights(c + np.abs(x - c))
    return _face_grad(fld, x, np.argmax(w, axis=1), pieces)


def test_one_sided_limits_agree_at_piece_breaks(field):
    if field.chart.kind != "box":  # rays: one chart across u_j = 1/2 (jumps ~0.01 deg, BEM)
        assert not _piece_layer(field, _seam_pairs(field, 10, np.random.default_rng(5),
                                                   col=1)[0]).any()
        return
    rng = np.random.default_rng(5)
    before, after = _seam_pairs(field, 60, rng, col=1)
    old = _angle_deg(_one_face(field, before, False), _one_face(field, after, False))
    assert np.median(old) > OLD_JUMP_DEG, f"stand-in breaks too mild: {np.median(old):.3g}"
    _assert_paths_continuous(field, before, after, "piece-break")


def test_one_sided_limits_agree_at_level_switches(field, monkeypatch):
    rng = np.random.default_rng(8)
    before, after = _level_pairs(field, 40, rng)
    _assert_paths_continuous(field, before, after, "level-switch")
    monkeypatch.setattr(OB, "LAM", 0.0)  # the old code: one stencil per level interval
    old = _angle_deg(field.grad_V1n(before), field.grad_V1n(after))
    assert np.median(old) > OLD_LEVEL_JUMP_DEG, f"stand-in jumps too mild: {np.median(old):.3g}"


def _fold_pairs(fld, m: int, rng, span: float = 0.0) -> np.ndarray:
    """(2, m, N): points just either side (``h = SEAM_H`` of the axis range) of a centre plane
    ``x_j = c_j`` of a random tangent axis ``j`` (``span``: instead at ``u_j - b0`` uniform in
    ``(0, span FOLD h0)``, in the fold layer), random face, coordinates and level."""
    ch, n = fld.chart, fld.dim
    out = np.empty((2, m, n))
    for r in range(m):
        i = int(rng.integers(n))
        cols = [k for k in range(n) if k != i]
        u = np.array([rng.uniform(ch.breaks[k, 0], ch.breaks[k, 2]) for k in cols])
        t = int(rng.integers(n - 1))
        j = cols[t]
        b = ch.breaks[j]
        u[t] = b[0] + span * rng.uniform() * OB.FOLD * (b[1] - b[0]) / ch.cells[j, 0]
        x = ch.points(i, u[None], float(rng.uniform(0.05, 0.95)) * fld.delta)[0]
        x = ch.c + rng.choice([-1.0, 1.0], n) * (x - ch.c)
        h = SEAM_H * (b[2] - b[0])
        out[:, r] = x
        if span == 0.0:
            out[0, r, j], out[1, r, j] = ch.c[j] - h, ch.c[j] + h
    return out


def test_one_sided_limits_agree_at_centre_planes(field, monkeypatch):
    rng = np.random.default_rng(10)
    before, after = _fold_pairs(field, 40, rng)
    _assert_paths_continuous(field, before, after, "centre-plane")
    monkeypatch.setattr(OB, "FOLD", 0.0)  # the old code: the slot cubic's slope on the plane
    old = _angle_deg(field.grad_V1n(before), field.grad_V1n(after))
    # (the stand-in's cos(3 u_j) is nearly even about centres at 0: the max, not the median)
    assert old.max() > OLD_JUMP_DEG, f"stand-in fold jumps too mild: {old.max():.3g}"


def _level_layer(fld, x: np.ndarray) -> np.ndarray:
    """(m,): ``us`` of ``x`` within ``LAM`` of a switching interior level node."""
    q = fld.region.closest(x)[0] - fld.rho
    nq = fld.F1.shape[-1]
    us = S._qmap(q, 0.0, fld.delta, fld.kappa1)[0] * (nq - 1)
    on = np.zeros(len(x), bool)
    on[OB.level_blend(us, nq)[0]] = True
    return on


def test_level_blend_is_the_two_stencils_slopes_and_only_in_its_layers(field, monkeypatch):
    """Batch gradient at points in and next to the level layers (some also in face and piece
    layers): off the level layers it is the ``LAM = 0`` one bit for bit; inside (points off
    the face and piece layers, floor off) ``F_s = (1 - b) F_s^L + b F_s^R`` with both
    stencils' own slopes from ``_interp`` with ``level_start`` forced, ``b = smoothstep((us -
    l + LAM) / (2 LAM))``, and the tangential terms unchanged."""
    rng = np.random.default_rng(9)
    ch = field.chart
    x = np.concatenate([_level_pairs(field, 40, rng)[0], _level_pairs(field, 10, rng, col=2)[0],
                        _level_pairs(field, 10, rng, near_break=1)[0]])
    q = _switch_q(field, len(x), rng, span=2.0)  # in and out of the layers
    d, _, e = field.region.closest(x)
    x = x + (q - (d - field.rho))[:, None] * e  # along the normal to the new level
    lay = _level_layer(field, x)
    assert 10 <= lay.sum() <= len(x) - 10, "need points in and out of the level layers"
    got = field.grad_V1n(x)
    monkeypatch.setattr(OB, "LAM", 0.0)
    assert np.array_equal(got[~lay], field.grad_V1n(x[~lay]))
    monkeypatch.undo()
    c = ch.c
    w = ch.weights(c + np.abs(x - c))
    face = np.argmax(w, axis=1)
    one = lay & (OB.blend_weights(w, face).sum(axis=1) == 1.0) & ~_piece_layer(field, x)
    assert one.sum() >= 10, "need level-layer points off the face and piece layers"
    xl, fl = x[one], face[one]
    nq = field.F1.shape[-1]
    d, _, e = field.region.closest(xl)
    s, ds_dq = S._qmap(d - field.rho, 0.0, field.delta, field.kappa1)
    sg = np.where(xl >= c, 1.0, -1.0)
    _, u, gu, cols = ch.coords(c + np.abs(xl - c), fl)
    us = s * (nq - 1)
    lv = np.floor(us + 0.5)
    t = (us - lv + OB.LAM) / (2.0 * OB.LAM)
    b = t * t * (3.0 - 2.0 * t)
    with monkeypatch.context() as mp:
        mp.setattr(O, "floor_slope", lambda ds, ref: ds)  # raw level slopes
        blended = field.grad_V1n(xl)
        mp.setattr(OB, "LAM", 0.0)
        old = field.grad_V1n(xl)
        # a continued stencil's floor reference would need levels outside it: unused here
        mp.setattr(O, "secant_rows", lambda us_, iq_, nq_: np.zeros((len(us_), 4)))
        du = O._interp(field.F1, ch, fl, u, cols, s)[1]  # tangential: the chosen stencil's
        slopes = []
        starts = [OB.level_start(lv - 0.5, nq), OB.level_start(lv + 0.5, nq)]
        assert np.all(starts[1] == starts[0] + 1)
        for start in starts:  # the stencils left and right of the node, each continued
            mp.setattr(O, "level_start", lambda us_, nq_, st=start: st)
            slopes.append(O._interp(field.F1, ch, fl, u, cols, s)[2])
    fs = (1.0 - b) * slopes[0] + b * slopes[1]
    du = du * OB.fold_weights(ch, u, cols)
    ref = (fs * ds_dq)[:, None] * e + sg * np.einsum("mt,mtk->mk", du, gu)
    scale = np.linalg.norm(ref, axis=1)
    assert np.max(np.linalg.norm(blended - ref, axis=1) / scale) <= PATH_TOL
    moved = _angle_deg(blended, old)
    assert np.median(moved) > 1e-3, f"the blend barely moves Q_n: {np.median(moved):.2g} deg"


def test_blend_is_the_face_partition_of_unity_and_only_in_the_layers(field):
    rng = np.random.default_rng(2)
    n, c = field.dim, field.chart.c
    near = np.concatenate([_seam_pairs(field, 30, rng)[0],  # face seams, piece breaks, both
                           _seam_pairs(field, 20, rng, col=1)[0],
                           _seam_pairs(field, 20, rng, near_break=1)[0]])
    d = rng.normal(size=(200, n))
    d /= np.linalg.norm(d, axis=1)[:, None]
    # random band points: rays from the centre at random levels (bisection on q_n)
    lo, hi = np.zeros(200), np.full(200, 4.0)
    qs = rng.uniform(0.02, 0.98, 200) * DELTA
    for _ in range(70):
        mid = 0.5 * (lo + hi)
        up = field.region.signed_distance(c + mid[:, None] * d) - field.rho > qs
        hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
    x = np.concatenate([c + (0.5 * (lo + hi))[:, None] * d, near])
    w = field.chart.weights(c + np.abs(x - c))
    face = np.argmax(w, axis=1)
    a = OB.blend_weights(w, face)
    inside = a.sum(axis=1) > 1.0
    assert 10 <= inside.sum() <= len(x) - 10, "need points in and out of the layers"
    ref = np.zeros_like(x)
    for k in range(n):
        on = a[:, k] > 0
        ref[on] += a[on, k][:, None] * _face_grad(field, x[on], np.full(on.sum(), k))
    ref /= a.sum(axis=1)[:, None]
    got = field.grad_V1n(x)
    plain = ~inside & ~_piece_layer(field, x)
    assert 10 <= plain.sum() <= len(x) - 20, "need points in and out of the piece layers"
    assert np.array_equal(got[plain], _one_face(field, x[plain], False))
    scale = np.linalg.norm(ref, axis=1)
    assert np.max(np.linalg.norm(got - ref, axis=1) / scale) <= PATH_TOL
    qn = -ref / scale[:, None]
    for name, q in _paths(field, x).items():
        err = np.max(np.abs(q - qn))
        assert err <= PATH_TOL, f"{name}: Q_n off the partition of unity by {err:.2e}"


def test_gamma_keeps_hopf_at_seams(field):
    rng = np.random.default_rng(3)
    x = np.concatenate([_seam_pairs(field, 20, rng, q=np.zeros(20)).reshape(-1, field.dim),
                        _seam_pairs(field, 10, rng, q=np.zeros(10), col=1,
                                    near_break=1).reshape(-1, field.dim)])
    e = field.region.closest(x)[2]
    for name, q in _paths(field, x).items():
        err = np.max(np.abs(np.sum(q * e, axis=1) - 1.0))  # V1n falls outward: Q_n = e_n
        assert err <= HOPF_TOL, f"{name}: Q_n . e_n - 1 = {err:.2e} on Gamma"


@pytest.mark.parametrize("name", ["box4", "ellipsoid4"])
def test_sx_twin_blends_like_the_numeric_paths(name):
    """The CasADi twin (``_sx_spatial_nd``, embedded 4-D tables) at face-seam and layer
    points, also in a level-blend layer (all three blends at once): the same ``Q_n`` as
    ``_sample1`` (the export tests compare it on band states)."""
    import casadi as ca

    from vpf_sym.control._sx_spatial_nd import nd_spatial_sample

    fld = _build(name)
    xs = ca.SX.sym("x", fld.dim)
    f = ca.Function("qn", [xs], [nd_spatial_sample(fld, xs, "t").Qn])
    rng = np.random.default_rng(4)
    x = _seam_pairs(fld, 15, rng, near_break=1).reshape(-1, fld.dim)
    lev = _level_pairs(fld, 10, rng, near_break=1, col=2, span=0.9).reshape(-1, fld.dim)
    assert np.all(_level_layer(fld, lev))
    x = np.concatenate([x, lev])
    folds = _fold_pairs(fld, 10, rng, span=1.0)[0]  # in a fold layer (with no face blend)
    for p in folds:
        got = np.asarray(f(p)).ravel()
        assert np.max(np.abs(got - fld._sample1(p[None]).Qn[0])) <= PATH_TOL, f"fold {p}"
    w = fld.chart.weights(fld.chart.c + np.abs(x - fld.chart.c))
    assert np.all(OB.blend_weights(w, np.argmax(w, axis=1)).sum(axis=1) > 1.0)
    if fld.chart.kind == "box":  # also in a piece-break layer: both blends at once
        assert np.all(_piece_layer(fld, x))
    for p in x:
        got = np.asarray(f(p)).ravel()
        ref = fld._sample1(p[None]).Qn[0]
        assert np.max(np.abs(got - ref)) <= PATH_TOL, f"SX vs Python at {p}"
