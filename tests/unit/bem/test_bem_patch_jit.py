"""Compiled N-D patch kernels (``_jitpatch``, ``_jitmaps``) against NumPy (``VPF_SYM_JIT=0``).

The compiled path evaluates the same maps, the same subdivision and the same rules as the NumPy
code of ``_patches``, ``_levelmaps`` and ``_patch_quad``; only the order of the floating-point
operations differs (and products by reciprocals). Tolerances (rounding analysis): one map
evaluation is a few dozen flops, relative error <= ~50 eps (``MAP_TOL``); a rule sum over ``n``
terms in another order differs by at most ``n eps sum |t|`` (Higham's gamma_n). S sums positive
terms, so relative to S itself that is ``n eps`` with ``n <= 4096 * 81`` pieces x points per pair
at most (~1e-10); K and the gradients mix signs, so they are compared relative to their largest
value over the pairs, where ``sum |t|`` is within ~10x of that value for these well-separated
targets (``SUM_TOL``). The split decisions agree unless a target sits exactly on an acceptance
boundary (measure zero for the seeded random targets). Solutions: the assembled matrices and the
evaluations agree to ``SOLVE_TOL`` (the NumPy far rule squares distances by BLAS,
``|x|^2 + |y|^2 - 2 x.y``, relative error ~ eps (R / r)^2 <= 1e-13 for nodes >= h/4 apart in a
domain of size R = 4, times the condition number of the ~1,000-unknown system, ~1e2).
"""

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _assembly, _fareval, _levelmaps, _patch_quad, _patches
from vpf_sym.bem.bc import node_data

pytest.importorskip("numba")

EPS = np.finfo(float).eps
MAP_TOL = 50 * EPS  # one map evaluation: a few dozen flops and a tan, sqrt, det
SUM_TOL = 1e-10  # rule sums over <= 3e5 terms in another order (see the module docstring)
SOLVE_TOL = 1e-10  # matrices and evaluations of a solution, NumPy vs compiled


@pytest.fixture(autouse=True)
def _kernels_on(monkeypatch):
    """These tests are about the compiled kernels: on even if the suite runs with VPF_SYM_JIT=0."""
    monkeypatch.delenv(_fareval.ENV_SWITCH, raising=False)


def _maps(dim):
    """One instance of each facet map with a compiled twin, with the counts of its grid."""
    rng = np.random.default_rng(dim)
    lo, hi = -rng.uniform(0.3, 1.0, dim), rng.uniform(0.3, 1.0, dim)
    counts, b = _levelmaps.rounded_box_counts(lo, hi, 0.2, 0.5, 1)
    axes = rng.uniform(0.5, 1.5, dim)
    return {
        "ellipsoid": (_patches.SphereMap(rng.normal(size=dim), axes), np.full(dim, 2)),
        "box": (_patches.BoxMap(lo, hi), np.full(dim, 2)),
        "rounded box": (_levelmaps.RoundedBoxMap(lo, hi, 0.2, b), counts),
        "parallel ellipsoid": (
            _levelmaps.ParallelEllipsoidMap(np.zeros(dim), axes, 0.3),
            np.full(dim, 2),
        ),  # fmt: skip
    }


@pytest.mark.parametrize("dim", [4, 6])
@pytest.mark.parametrize("name", ["ellipsoid", "box", "rounded box", "parallel ellipsoid"])
def test_compiled_maps_match_numpy(dim, name):
    """Points, area densities and normals of ``_jitmaps._surface_at`` = ``fmap.surface``."""
    from vpf_sym.bem import _jitmaps

    fmap, _ = _maps(dim)[name]
    code = _patch_quad._map_code(fmap)
    assert code is not None
    rng = np.random.default_rng(3)
    work = (np.empty(dim), np.empty(dim), np.empty(dim), np.empty((dim - 1, dim)),
            np.empty((dim - 1, dim - 1)))  # fmt: skip
    for _ in range(200):
        k = int(rng.integers(dim))
        u = rng.uniform(-1, 1, dim)
        u[k] = rng.choice([-1.0, 1.0])
        y, ds, nrm = fmap.surface(u[None], np.array([k]))
        t, yy, nn, jj, gg = work
        dd = _jitmaps._surface_at(code[0], code[1], u, k, t, yy, nn, jj, gg)
        scale = np.abs(y[0]).max() + 1.0
        assert np.abs(yy - y[0]).max() <= MAP_TOL * scale, f"{name}: point at {u}, facet {k}"
        assert abs(dd - ds[0]) <= MAP_TOL * abs(ds[0]) * 10, f"{name}: dS/du at {u}, facet {k}"
        assert np.abs(nn - nrm[0]).max() <= MAP_TOL, f"{name}: normal at {u}, facet {k}"


def _pairs(geom, rng, m, lo, hi):
    """Targets at distance lo..hi outside the map's surface, paired with every cell."""
    n = len(geom.axis)
    cells = rng.integers(n, size=m)
    y, _, nrm = geom.surface(geom.centre[cells], geom.axis[cells])
    x = y + rng.uniform(lo, hi, m)[:, None] * nrm
    return np.repeat(x, n, axis=0), np.tile(np.arange(n), m)


NEAR_CASES = [(4, "ellipsoid"), (4, "rounded box"), (5, "box"), (5, "parallel ellipsoid"),
              (6, "ellipsoid")]  # fmt: skip


@pytest.mark.parametrize(("dim", "name"), NEAR_CASES)
def test_near_sums_compiled_equal_numpy(dim, name, monkeypatch):
    """``near_sums`` (S, K and their gradients per pair): compiled = NumPy to rounding, with
    targets close enough that every level of subdivision is used; also the value-only
    compiled path (``gradient=False``: its own vectorised sums, N = 6 specialised)."""
    fmap, counts = _maps(dim)[name]
    geom = _patches.cells(dim, counts, fmap)
    x, cols = _pairs(geom, np.random.default_rng(dim + 7), 4 if dim < 6 else 2, 0.05, 0.3)
    sign = -1.0 if dim % 2 else 1.0
    assert _patch_quad._prepared(geom) is not None
    fast = _patch_quad.near_sums(geom, sign, x, cols, True)
    vals = _patch_quad.near_sums(geom, sign, x, cols, False)  # the value-only kernel path
    monkeypatch.setenv(_fareval.ENV_SWITCH, "0")
    assert _patch_quad._prepared(geom) is None
    ref = _patch_quad.near_sums(geom, sign, x, cols, True)
    assert np.all(np.abs(fast[0] - ref[0]) <= SUM_TOL * ref[0]), f"{name}: S"
    assert np.all(np.abs(vals[0] - ref[0]) <= SUM_TOL * ref[0]), f"{name}: S (values only)"
    dev = np.abs(vals[1] - ref[1]).max()
    assert dev <= SUM_TOL * np.abs(ref[1]).max(), f"N={dim} {name}: K (values only) {dev:.1e}"
    for i, what in [(1, "K"), (2, "grad S"), (3, "grad K")]:
        dev = np.abs(fast[i] - ref[i]).max()
        assert dev <= SUM_TOL * np.abs(ref[i]).max(), f"N={dim} {name}: {what} {dev:.1e}"


def test_near_sums_depend_on_subdivision():
    """The adaptive rule is really used: accepting every piece whole (eta = 0) differs."""
    fmap, counts = _maps(5)["ellipsoid"]
    geom = _patches.cells(5, counts, fmap)
    x, cols = _pairs(geom, np.random.default_rng(1), 3, 0.05, 0.1)
    whole = _patch_quad.near_sums(geom, 1.0, x, cols, False, 0.0)[0]
    split = _patch_quad.near_sums(geom, 1.0, x, cols, False, 1.0)[0]
    assert np.abs(whole - split).max() > 1e-4 * np.abs(split).max()


@pytest.mark.parametrize("dim", [4, 5])
def test_solution_same_with_and_without_kernels_nd(dim, monkeypatch):
    """Shell with a box hole, data ``Phi(x - x0)`` + ``x_1 x_2`` (deviation from the element
    constants is live): assembled system and ``sol.evaluate`` (V, grad V) agree."""
    z = np.zeros(dim)
    x0 = np.full(dim, 0.05)
    f = lambda p: bem.fundamental(p - x0) + p[:, 0] * p[:, 1]  # noqa: E731
    hole = bem.box(-0.5 * np.ones(dim), 0.5 * np.ones(dim), 2)
    dom = bem.Domain(outer=bem.sphere(z, 2.0, 2), holes=[hole])
    data = node_data(dom, f, None)
    rng = np.random.default_rng(dim)
    p = rng.normal(size=(200, dim))
    p *= rng.uniform(0.9, 1.8, (200, 1)) / np.linalg.norm(p, axis=1, keepdims=True)
    p = p[dom.level(p) < -0.05][:40]
    a1, r1 = _assembly.assemble(dom, data.dirichlet, data.values, data.fluxes, data.excess)
    sol = bem.solve(dom, dirichlet=f)
    v1, g1 = sol.evaluate(p)
    monkeypatch.setenv(_fareval.ENV_SWITCH, "0")
    a0, r0 = _assembly.assemble(dom, data.dirichlet, data.values, data.fluxes, data.excess)
    v0, g0 = sol.evaluate(p)
    assert np.abs(a1 - a0).max() <= SOLVE_TOL * np.abs(a0).max()
    assert np.abs(r1 - r0).max() <= SOLVE_TOL * np.abs(r0).max()
    assert np.abs(v1 - v0).max() <= SOLVE_TOL * np.abs(v0).max()
    assert np.abs(g1 - g0).max() <= SOLVE_TOL * np.abs(g0).max()


@pytest.mark.parametrize("dim", [4, 6])
@pytest.mark.parametrize("name", ["ellipsoid", "rounded box"])
def test_self_single_compiled_equals_numpy(dim, name, monkeypatch):
    """The pyramid rule of ``_patches.self_single`` by the compiled maps = NumPy: the same
    rule point by point, summed in another order (positive terms: relative SUM_TOL)."""
    fmap, counts = _maps(dim)[name]
    geom = _patches.cells(dim, counts, fmap)
    idx = np.random.default_rng(dim).choice(len(geom.axis), 12, replace=False)
    fast = _patches.self_single(geom, idx)
    monkeypatch.setenv(_fareval.ENV_SWITCH, "0")
    ref = _patches.self_single(geom, idx)
    assert np.all(ref > 0)
    assert np.all(np.abs(fast - ref) <= SUM_TOL * ref), f"N={dim} {name}"
