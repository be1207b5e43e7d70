"""3-D box and ellipsoid band tables: ``Q_n`` continuous across the chart's piece breaks,
stencil-switching nodes and face seams (issue #4; ``_band_seams`` piece-break blend for boxes,
``_grid.switch`` node blend for both, an ellipsoid's ray-chart breaks being such nodes;
``_band_faces`` face-seam blend for both, edges and corners).

Independent answers: the one-sided limits of ``Q_n`` at a seam (a continuous field gives the
same direction on both sides up to the step), the unblended table away from the layers (the
blends switched off), the direct BEM solution the table was filled from (the blends must not
move ``Q_n`` away from it), Hopf's ``Q_n = e_n`` on Gamma and Gamma_delta, and the three
evaluation paths (batch, one point, CasADi twin) against each other inside the layers.
"""

import contextlib
import math

import casadi as ca
import numpy as np
import pytest

from vpf_sym.control import _band_faces, _band_seams, _grid, _spatial
from vpf_sym.control._band_chart import FACE_AXES, BoxChart
from vpf_sym.control._sx_spatial import spatial_sample

DELTA, DELTA_D = 0.1, 0.04
STEP = 1e-9  # one-sided step: x_j = seam -+ STEP * (axis span or delta)
# Continuous field: |Q_n(x+) - Q_n(x-)| ~ |grad Q_n| * 2 STEP * span ~ (1/rho) 2e-9 * 0.5 rad
# ~ 1e-7 rad = 6e-6 deg at most (measured <= 3.3e-6 deg); the unblended table jumps by
# up to 0.7-6 deg (medians 0.008-0.7 deg, printed by the test) at the seams.
JUMP_DEG = 2e-5
OLD_JUMP_DEG = 100 * JUMP_DEG  # the unblended tables jump more at some seam (the test fails)
EXACT = 1e-9  # Hopf at the end levels (as test_control_spatial.py)
PATHS = 1e-12  # batch vs one point vs SX twin: same formulas, operation order only
AWAY = 1e-14  # away from the layers: blended vs unblended batch (the 5-weight padding adds
# exact zeros; only BLAS summation order differs). The one-point path is bit for bit.
N_SEAM = 60
# Q_n against the direct BEM in the layers, blended vs unblended (coarse tables): medians
# 0.614 -> 0.568 deg (box), 0.047 -> 0.038 (ellipsoid); means 0.834 -> 0.781 (box), 0.0917 ->
# 0.0920 (ellipsoid: its few large errors, at the outer mesh's chords, move either way). The
# median must not rise; the mean by at most 1 % (3x the ellipsoid's measured rise).
MEAN_SLACK = 1.01


@pytest.fixture(scope="module")
def box(coarse_spatial_field):
    return coarse_spatial_field("box", DELTA, DELTA_D)


@pytest.fixture(scope="module")
def ellipsoid(coarse_spatial_field):
    """Ray chart: one smooth map, so its breaks are ordinary (blended) switching nodes."""
    return coarse_spatial_field("ellipsoid", DELTA, DELTA_D)


@pytest.fixture(params=["box", "ellipsoid"])
def field(request):
    return request.getfixturevalue(request.param)


def _switch_node(a, rng) -> float:
    """A tangential switching node of axis ``a``: interior node 2 .. c - 2 of the flat piece
    (box) or of the whole axis (a smooth ray-chart axis, whose breaks are such nodes too)."""
    if a.smooth:
        c = int(a.cells.sum())
        return a.breaks[0] + (a.breaks[3] - a.breaks[0]) * int(rng.integers(2, c - 1)) / c
    c = int(a.cells[1])
    return a.breaks[1] + (a.breaks[2] - a.breaks[1]) * int(rng.integers(2, c - 1)) / c


def _spacing(a) -> float:
    return a.pieces[1][1]


@contextlib.contextmanager
def _old_table(f, smooth: bool = False):
    """The blends off (the unblended arithmetic bit for bit); unless ``smooth``, a ray chart's
    axes also back on the piecewise stencils that do not cross its breaks (the old table)."""
    mp = pytest.MonkeyPatch()
    mp.setattr(_band_seams, "PIECE", 0.0)
    mp.setattr(_grid, "SWITCH", 0.0)
    mp.setattr(_band_faces, "FACE", 0.0)
    mp.setattr(_band_faces, "FACE_RAY", 0.0)
    axes = [a for a in {id(a): a for a in f.axes}.values() if a.smooth and not smooth]
    try:
        for a in axes:
            object.__setattr__(a, "smooth", False)  # frozen dataclass: a test-only switch
            a.__dict__.pop("_pieces", None)
        yield
    finally:
        for a in axes:
            object.__setattr__(a, "smooth", True)
            a.__dict__.pop("_pieces", None)
        mp.undo()


def _deg(a, b):
    c = np.sum(a * b, axis=-1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _one(f, x):
    return np.array([f.sample(p[None]).Qn[0] for p in x])


def _seam_pairs(f, rng, kind: str, m: int):
    """Points (2, m, 3) just before / after a seam of ``kind``: "piece" (a flat/arc break),
    "node" (a tangential switching node of a flat piece), "level" (a switching level)."""
    nq = f.F1.shape[3]
    lev = _spatial._qlevels(nq, 0.0, f.delta, f.kappa1)
    out = np.empty((2, m, 3))
    for n in range(m):
        face = int(rng.integers(6))
        _, j, k = FACE_AXES[face // 2]
        ax = [f.axes[j], f.axes[k]]
        u = np.array([rng.uniform(a.breaks[0], a.breaks[3]) for a in ax])
        q = rng.uniform(0.1, 0.9) * f.delta
        uu, qq = np.tile(u, (2, 1)), np.full(2, q)
        t = int(rng.integers(2))
        a = ax[t]
        h = STEP * (a.breaks[3] - a.breaks[0])
        if kind == "piece":
            b = a.breaks[1 + int(rng.integers(2))]
            uu[:, t] = b - h, b + h
        elif kind == "node":
            node = _switch_node(a, rng)
            uu[:, t] = node - h, node + h
        else:
            lq = lev[int(rng.integers(2, nq - 2))]
            qq[:] = lq - STEP * f.delta, lq + STEP * f.delta
        for side in range(2):
            out[side, n] = f.chart.points(face, uu[side : side + 1], qq[side])[0]
    return out


@pytest.mark.parametrize("kind", ["piece", "node", "level"])
def test_one_sided_limits_agree(field, kind):
    f = field
    pairs = _seam_pairs(f, np.random.default_rng({"piece": 1, "node": 2, "level": 3}[kind]),
                        kind, N_SEAM)
    one = _deg(_one(f, pairs[0]), _one(f, pairs[1]))
    batch = _deg(f.sample(pairs[0]).Qn, f.sample(pairs[1]).Qn)
    assert one.max() < JUMP_DEG, f"{kind}: one-point Q_n jumps {one.max():.2e} deg"
    assert batch.max() < JUMP_DEG, f"{kind}: batch Q_n jumps {batch.max():.2e} deg"
    with _old_table(f):  # the same seams on the unblended table: they jump
        old = _deg(_one(f, pairs[0]), _one(f, pairs[1]))
    print(f"{kind}: unblended jumps median {np.median(old):.3g} max {old.max():.3g} deg; "
          f"blended max {one.max():.2e} deg")
    assert old.max() > OLD_JUMP_DEG


def _away_points(f, rng, m: int):
    """Band points outside every layer: both chart coordinates and the level coordinate in
    the middle (0.3-0.7) of a cell that touches no piece break."""
    nq = f.F1.shape[3]
    x = np.empty((m, 3))
    for n in range(m):
        face = int(rng.integers(6))
        _, j, k = FACE_AXES[face // 2]
        u = []
        for a in (f.axes[j], f.axes[k]):
            p = int(rng.integers(3))
            c = int(a.cells[p])
            h = (a.breaks[p + 1] - a.breaks[p]) / c
            u.append(a.breaks[p] + (int(rng.integers(1, c - 1)) + rng.uniform(0.3, 0.7)) * h)
        s = (int(rng.integers(nq - 1)) + rng.uniform(0.3, 0.7)) / (nq - 1)
        q = f.kappa1 * math.expm1(s * math.log1p(f.delta / f.kappa1))
        x[n] = f.chart.points(face, np.array([u]), q)[0]
    return x


def test_unchanged_away_from_the_layers(field):
    f = field
    x = _away_points(f, np.random.default_rng(4), 200)
    new_one, new_batch = _one(f, x), f.sample(x)
    with _old_table(f, smooth=True):  # ray charts: the smooth axis is the change itself
        old_one, old_batch = _one(f, x), f.sample(x)
    np.testing.assert_array_equal(new_one, old_one)  # one point: bit for bit
    for name in ("Qn", "V2n", "V2t", "q"):
        np.testing.assert_allclose(getattr(new_batch, name), getattr(old_batch, name),
                                   rtol=0, atol=AWAY, err_msg=name)


def _layer_points(f, rng, m: int, q_lo: float, q_hi: float):
    """Points in piece-break layers (|d| < PIECE r, one third) and in switching-node layers
    of the tangential (one third) and level (one third) coordinates."""
    nq = f.F1.shape[3]
    x = np.empty((m, 3))
    for n in range(m):
        face = int(rng.integers(6))
        _, j, k = FACE_AXES[face // 2]
        ax = [f.axes[j], f.axes[k]]
        u = np.array([rng.uniform(a.breaks[0], a.breaks[3]) for a in ax])
        q = rng.uniform(q_lo, q_hi) * f.delta
        t = int(rng.integers(2))
        a, kind = ax[t], n % 3
        if kind == 1:
            u[t] = _switch_node(a, rng) + rng.uniform(-0.25, 0.25) * _spacing(a)
        elif kind == 2 and q_lo < q_hi:
            us = int(rng.integers(2, nq - 2)) + rng.uniform(-0.25, 0.25)
            q = f.kappa1 * math.expm1(us / (nq - 1) * math.log1p(f.delta / f.kappa1))
        if kind == 0:  # at a break (a smooth axis: in its switching layer)
            u[t] = a.breaks[1 + int(rng.integers(2))]
            if a.smooth:
                u[t] += rng.uniform(-0.25, 0.25) * _spacing(a)
        x[n] = f.chart.points(face, u[None], q)[0]
        if kind == 0 and not a.smooth:  # off the break by ~d, |d| < PIECE (q + rho), back
            # onto the level q
            x[n, (j, k)[t]] += rng.uniform(-1.0, 1.0) * _band_seams.PIECE * (q + f.rho)
            y = np.clip(x[n], f.chart.lo, f.chart.hi)
            x[n] = y + (q + f.rho) * (x[n] - y) / np.linalg.norm(x[n] - y)
    return x


def test_paths_agree_inside_the_layers(field):
    f = field
    x = _layer_points(f, np.random.default_rng(5), 120, 0.0, 1.0)
    xs = ca.SX.sym("x", 3)
    smp = spatial_sample(f, xs, "seams")
    fn = ca.Function("seams", [xs], [smp.Qn, smp.V2n, smp.V2t])
    batch = f.sample(x)
    for n in range(len(x)):
        one = f.sample(x[n : n + 1])
        sx = [np.array(v).ravel() for v in fn(x[n])]
        for name, k in (("Qn", 0), ("V2n", 1), ("V2t", 2)):
            a, b = getattr(one, name)[0], getattr(batch, name)[n]
            np.testing.assert_allclose(b, a, rtol=0, atol=PATHS, err_msg=f"batch {name}")
            np.testing.assert_allclose(sx[k] if k == 0 else sx[k][0], a, rtol=0, atol=PATHS,
                                       err_msg=f"SX {name}")


def test_hopf_holds_in_the_layers(box):
    """``Q_n = e_n`` on Gamma and Gamma_delta also where the piece blend is active (its normal
    correction fades out at both end levels)."""
    _assert_hopf(box, lambda lev: _layer_points(box, np.random.default_rng(6), 90, lev, lev))


def _assert_hopf(f, points):
    """``Q_n = e_n`` (batch and one point) at ``points(level)`` on Gamma and Gamma_delta."""
    for level in (0.0, 1.0):
        x = points(level)
        e = f.region.closest(x)[2]
        np.testing.assert_allclose(f.Qn(x), e, atol=EXACT, err_msg=f"batch, q = {level} delta")
        np.testing.assert_allclose(_one(f, x), e, atol=EXACT, err_msg=f"one point, {level}")


def test_blends_do_not_move_qn_away_from_the_bem(field):
    """Where the blends move ``Q_n``, it is no further from the direct BEM solution the table
    was filled from (median and mean over the layer points; MEAN_SLACK)."""
    f = field
    x = _layer_points(f, np.random.default_rng(7), 300, 0.15, 0.85)
    G = f.sol_v1n.evaluate(x)[1]
    new = _deg(f.Qn(x), -G)
    with _old_table(f):
        old = _deg(f.Qn(x), -G)
    print(f"Q_n vs direct BEM in the layers, median / mean [deg]: unblended "
          f"{np.median(old):.4g} / {old.mean():.4g}, blended {np.median(new):.4g} / "
          f"{new.mean():.4g}")
    assert np.median(new) <= np.median(old) and new.mean() <= MEAN_SLACK * old.mean()


# Face seams (_band_faces). The unblended tables jump there by median 0.5-1.4 deg (box edges /
# corners) and 0.04-0.06 deg (ellipsoid), at least 2e-3 deg at some seam of the sample
# (printed by the test): OLD_JUMP_DEG fails the old code at every such seam sample.
N_FACE = 40
# Q_n against the direct BEM in the face layers (coarse tables), unblended -> blended, median
# / mean: printed by the test; the median must not rise, the mean by at most MEAN_SLACK.


def _vec(f, x):
    """The chart-independent vector whose largest component picks the face."""
    ch = f.chart
    return x - np.clip(x, ch.lo, ch.hi) if isinstance(ch, BoxChart) else (x - ch.c) / ch.s


def _seam_point(f, rng, corner: bool, q: float):
    """A point of the level ``q`` on a face seam (``corner``: where three faces meet), its
    face, chart coordinates and the slot ``t`` that ends there."""
    face = int(rng.integers(6))
    _, j, k = FACE_AXES[face // 2]
    ax = [f.axes[j], f.axes[k]]
    u = np.array([rng.uniform(a.breaks[0], a.breaks[3]) for a in ax])
    t = int(rng.integers(2))
    u[t] = ax[t].breaks[3] if rng.integers(2) else ax[t].breaks[0]
    if corner:
        u[1 - t] = ax[1 - t].breaks[3] if rng.integers(2) else ax[1 - t].breaks[0]
    return f.chart.points(face, u[None], q)[0], face, u, t


def _face_pairs(f, rng, corner: bool, m: int):
    """Points (2, m, 3) just either side of a face seam (edges or corners): from the seam
    point, -+ STEP * delta along the chart direction that leaves the face across the seam."""
    out = np.empty((2, m, 3))
    for n in range(m):
        q = rng.uniform(0.1, 0.9) * f.delta
        x0, face, u, t = _seam_point(f, rng, corner, q)
        ax = f.axes[FACE_AXES[face // 2][1 + t]]
        u2 = u.copy()
        u2[t] += 1e-6 * (-1.0 if u[t] > ax.breaks[1] else 1.0)  # into the face
        d = x0 - f.chart.points(face, u2[None], q)[0]
        d /= np.linalg.norm(d)
        out[:, n] = x0 - STEP * f.delta * d, x0 + STEP * f.delta * d
    return out


def _face_points(f, rng, m: int, q_lo: float, q_hi: float):
    """Points in face-seam layers on levels in ``[q_lo, q_hi] delta`` (half near corners):
    seam points moved off the seam by up to the layer width and back onto their level."""
    wd = _band_faces.width(f.chart)
    out: list = []
    for _ in range(50 * m):  # about half the candidates land in a layer
        if len(out) == m:
            break
        q = rng.uniform(q_lo, q_hi) * f.delta
        x, _, _, _ = _seam_point(f, rng, len(out) % 2 == 1, q)
        x = x + rng.uniform(-1.0, 1.0, 3) * wd * np.linalg.norm(x - f.chart.center)
        for _ in range(4):  # Newton along e_n back onto the level q (q_n is a distance)
            d, _, e = f.region.closest(x[None])
            x = x - (d[0] - f.rho - q) * e[0]
        v = np.sort(np.abs(_vec(f, x[None])[0]))
        if v[2] - v[1] < wd * np.linalg.norm(v):
            out.append(x)
    assert len(out) == m, "too few candidates in the face-seam layers (FACE = 0?)"
    return np.array(out)


@pytest.mark.parametrize("corner", [False, True], ids=["edges", "corners"])
def test_face_seam_limits_agree(field, corner):
    f = field
    pairs = _face_pairs(f, np.random.default_rng(11 + corner), corner, N_FACE)
    one = _deg(_one(f, pairs[0]), _one(f, pairs[1]))
    batch = _deg(f.sample(pairs[0]).Qn, f.sample(pairs[1]).Qn)
    assert one.max() < JUMP_DEG, f"one-point Q_n jumps {one.max():.2e} deg"
    assert batch.max() < JUMP_DEG, f"batch Q_n jumps {batch.max():.2e} deg"
    with _old_table(f, smooth=True):  # the face blend (and the others) off
        old = _deg(_one(f, pairs[0]), _one(f, pairs[1]))
    print(f"face seams ({'corners' if corner else 'edges'}): unblended jumps median "
          f"{np.median(old):.3g} max {old.max():.3g} deg; blended max {one.max():.2e} deg")
    assert old.max() > OLD_JUMP_DEG


def test_face_blend_paths_agree(field):
    f = field
    x = _face_points(f, np.random.default_rng(12), 40, 0.0, 1.0)
    xs = ca.SX.sym("x", 3)
    smp = spatial_sample(f, xs, "faces")
    fn = ca.Function("faces", [xs], [smp.Qn])
    batch = f.sample(x).Qn
    for n in range(len(x)):
        one = f.sample(x[n : n + 1]).Qn[0]
        np.testing.assert_allclose(batch[n], one, rtol=0, atol=PATHS, err_msg="batch")
        np.testing.assert_allclose(np.array(fn(x[n])).ravel(), one, rtol=0, atol=PATHS,
                                   err_msg="SX")


def test_face_blend_keeps_hopf(field):
    _assert_hopf(field, lambda lev: _face_points(field, np.random.default_rng(13), 40, lev, lev))


def test_face_blend_does_not_move_qn_away_from_the_bem(field):
    f = field
    x = _face_points(f, np.random.default_rng(14), 200, 0.15, 0.85)
    G = f.sol_v1n.evaluate(x)[1]
    new = _deg(f.Qn(x), -G)
    with _old_table(f, smooth=True):
        old = _deg(f.Qn(x), -G)
    print(f"Q_n vs direct BEM in the face layers, median / mean [deg]: unblended "
          f"{np.median(old):.4g} / {old.mean():.4g}, blended {np.median(new):.4g} / "
          f"{new.mean():.4g}")
    assert np.median(new) <= np.median(old) and new.mean() <= MEAN_SLACK * old.mean()
