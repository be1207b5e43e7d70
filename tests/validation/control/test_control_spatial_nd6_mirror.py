"""6-D boxes: the mirror-solve meshes of :mod:`vpf_sym.control._nd_mesh` and the fallback rule.

A full 6-D harmonic box build (two mirror solves and ~31,000 image-summed BEM evaluations,
~3 min) is beyond the test budget; it runs in ``benchmarks/bench_control.py --nd 6`` (accuracy
against a direct evaluation) and ``--nd6-loop`` (controller checks and the ur5 closed loop).
6-D boxes are harmonic by default (``_nd_mesh.MIRROR_DEFAULT[6]``, since their tables' Q_n is
continuous); every test that puts one in a controller must therefore choose explicitly:
``fields = "distance"`` or a stand-in field in the cache (``test_control_spatial_nd6.py`` makes a
build there fail loudly); the routing test below stubs the build. The mirror
solve itself is tested against the full solve and exact answers in ``tests/unit/bem`` and
``tests/validation/bem``. Here: what bands.py decides and what meshes the build gets.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from vpf_sym.bem._levelmaps import RoundedBoxLevel, RoundedBoxMap
from vpf_sym.bem._patches import cells
from vpf_sym.control import _nd_mesh as M
from vpf_sym.control import bands
from vpf_sym.control.obstacles import Box
from vpf_sym.scenario import Obstacle

LOWER = (0.8, -1.2, 0.8, -1.7, -1.7, -0.2)  # the ur5 joint-space box (sides 0.4)
UPPER = (1.2, -0.8, 1.2, -1.3, -1.3, 0.2)
DELTA, RHO = 0.3, 0.03
MAP_TOL = 1e-12  # exact map: nodes on their level to rounding


def test_ur5_box_is_mirrored_with_192_orthant_patches_per_surface():
    """The mesh the build uses (bands.py builds it when MIRROR_DEFAULT[6])."""
    reg = Box(LOWER, UPPER, name="box6")
    assert M.mirrored(reg) and M.mirrored(Box(LOWER[:5], UPPER[:5]))
    assert not M.mirrored(Box(LOWER[:4], UPPER[:4]))  # 4-D: the aligned full mesh
    counts = M.mirror_counts(np.array(LOWER), np.array(UPPER), RHO, DELTA)
    assert np.all(counts == 4)  # (0.2 + 0.33 pi/4) / (0.8 x 0.3) = 1.9 -> 2 per orthant axis
    assert M.patch_count(reg, DELTA, RHO) == 6 * 2**5 <= M.MIRROR_MAX_PATCHES[6]
    assert M.within_budget(reg, DELTA, RHO) == M.MIRROR_DEFAULT[6]


class _Built(Exception):
    pass


def test_ur5_box_gets_the_harmonic_mirror_build_by_default(monkeypatch):
    """With the default ``fields = "harmonic"`` bands.py routes the ur5 box to build_nd_field
    (no fallback warning); the build itself (~2.5 min) is stubbed. Off (``MIRROR_DEFAULT[6] =
    False``) the same obstacle falls back with a warning."""
    calls: list = []

    def fake(region, delta, dd, rho, key=None):
        calls.append((region.dim, delta, dd, rho))
        raise _Built

    monkeypatch.setattr(bands, "build_nd_field", fake)
    obs = Obstacle("box", DELTA, lower=LOWER, upper=UPPER, name="box6")
    bands.clear_cache()
    with warnings.catch_warnings():
        warnings.simplefilter("error", bands.FieldFallbackWarning)
        with pytest.raises(_Built):
            bands.band_field(obs, 6)
    assert calls == [(6, DELTA, bands.INNER * DELTA, bands.ROUNDING * DELTA)]
    monkeypatch.setitem(M.MIRROR_DEFAULT, 6, False)
    with pytest.warns(bands.FieldFallbackWarning, match="box6.*not built"):
        f = bands.band_field(obs, 6)
    assert f.note == bands.NO_HARMONIC_ND and len(calls) == 1
    bands.clear_cache()


def test_mirror_cells_are_orthant_patches_on_their_levels():
    """The cells that ``box_surface`` meshes (``_patches.cells(orthant=True)`` with the
    straddling flat fraction of ``_nd_mesh``): 192 per level, nodes strictly inside the
    positive orthant, on the exact level, with the exact outward normals. (Building the
    boundary itself, P0 self terms in NumPy, takes ~15-30 s per surface: the benchmark.)"""
    lo, hi = np.array(LOWER), np.array(UPPER)
    c, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    counts = M.mirror_counts(lo, hi, RHO, DELTA)
    for q in (0.0, 0.12, DELTA):
        r = RHO + q
        geom = cells(6, counts, RoundedBoxMap(lo, hi, r, half / (half + r * np.pi / 4)), True)
        x, _, nrm = geom.surface(geom.centre, geom.axis)
        assert len(x) == 192 and np.all(x > c)  # no node on a symmetry plane
        assert np.abs(RoundedBoxLevel(lo, hi, r).level(x)).max() < MAP_TOL
        y = np.clip(x, lo, hi)
        e = (x - y) / np.linalg.norm(x - y, axis=1)[:, None]
        assert np.abs(nrm - e).max() < 1e-9


def test_narrow_6d_band_keeps_the_fallback_rule():
    """A band narrow for the box needs many more cells: over MIRROR_MAX_PATCHES, so bands.py
    keeps the distance field (checked with the warning in test_control_spatial_nd.py)."""
    reg = bands.band_region(Obstacle("box", 0.05, lower=LOWER, upper=UPPER, name="n6"), 6)
    assert M.patch_count(reg, 0.05, 0.005) > M.MIRROR_MAX_PATCHES[6]
    assert not M.within_budget(reg, 0.05, 0.005)


class _Exact:
    """An exact field with the ``represent`` interface of a BEM solution."""

    def __init__(self, fn):
        self.fn = fn

    def represent(self, x, gradient=False):
        return self.fn(x), None


def test_sparse_table_repair_replaces_only_max_principle_violations():
    """A decreasing exact field ``C exp(-3 q / delta)`` on the 6-D box chart, sparse-filled;
    columns broken on purpose (a rising step, a negative value) get the exact values back,
    the others are untouched."""
    from vpf_sym.control import _spatial_nd as S
    from vpf_sym.control._spatial import _qlevels

    reg = Box(LOWER, UPPER, name="box6")
    ch, _, kappa = S._chart_and_maps(reg, DELTA, RHO)
    levels = _qlevels(S.NQ, 0.0, DELTA, kappa + S.GRADING * DELTA)
    exact = _Exact(lambda x: np.exp(-3.0 * (reg.closest(x)[0] - RHO) / DELTA))
    stats: dict = {}
    F = S._table(exact, ch, levels, 1.0, S.SPARSE[6], stats)
    assert stats["repaired"] == 0  # a 1-D-like field: the combination is monotone
    live = np.flatnonzero(np.any(F[0, :, 1:-1] != 0, axis=-1))
    broken = F.copy()
    j1, j2 = live[5], live[-1]
    broken[0, j1, 3] = broken[0, j1, 2] + 0.1  # a rising step
    broken[0, j2, 5] = -0.02  # below the minimum 0
    j3 = live[7]
    broken[0, j3, 1] = 0.999  # nearly C at the first level: end slope at Gamma >= 0
    st: dict = {}
    S._repair(broken, exact, ch, levels, 1.0, st)
    assert st["repaired"] == 3 and st["bem_points"] == 3 * (S.NQ - 2)
    cols = [t for t in range(6) if t != 0]
    nmax = int(ch.sizes.max())
    for j in (j1, j2, j3):
        idx = np.unravel_index(j, (nmax,) * 5)
        u = np.array([[ch.nodes(t)[k] for t, k in zip(cols, idx, strict=True)]])
        want = [exact.fn(ch.points(0, u, float(q)))[0] for q in levels[1:-1]]
        np.testing.assert_allclose(broken[0, j, 1:-1], want, rtol=1e-12)
    untouched = np.ones(F.shape[:2], bool)
    untouched[0, [j1, j2, j3]] = False
    assert np.array_equal(broken[untouched], F[untouched])


def test_v2n_style_tables_skip_the_repair():
    """``_table(..., repair=False)`` (V2n in build_nd_field: magnitude only) keeps the
    combination as it is: a field rising off its first level breaks the decrease rule at
    every column, which the default repairs (BEM points spent) and repair=False does not."""
    from vpf_sym.control import _spatial_nd as S
    from vpf_sym.control._spatial import _qlevels

    reg = Box(LOWER[:5], UPPER[:5], name="box5")  # 5-D, sparse level 2: a cheap table
    ch, _, kappa = S._chart_and_maps(reg, DELTA, RHO)
    levels = _qlevels(S.NQ2, 0.4 * DELTA, DELTA, kappa)
    rising = _Exact(lambda x: 0.5 + (reg.closest(x)[0] - RHO) / DELTA)  # 1 at q = delta / 2
    kept: dict = {}
    F = S._table(rising, ch, levels, 1.0, 2, kept, repair=False)
    fixed: dict = {}
    G = S._table(rising, ch, levels, 1.0, 2, fixed)
    assert kept.get("repaired", 0) == 0 and fixed["repaired"] > 0
    assert fixed["bem_points"] > kept["bem_points"]
    assert np.array_equal(F[..., [0, -1]], G[..., [0, -1]])  # the exact end levels
