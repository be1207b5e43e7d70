"""Benchmark of vpf_sym.bem against bempp-cl (3-D) and panel-bie (2-D); prints Markdown tables.

Run: ``python benchmarks/bench_bem.py [--quick] [--no-peers]``. Peers are optional
(``pip install bempp-cl panel-bie``) and skipped when absent. bempp-cl's numba compilation (~50 s
in a fresh process) is excluded by a warm-up solve on the smallest mesh.

Problems (issue 3): 3-D shell 1 < r < 2 with ``u = 1/|x - x0| + x1 x2``, ``x0 = (0.3, 0.2, 0.1)``,
Dirichlet data on the same flat-triangle icospheres for both codes; 2-D annulus 1 < r < 2 with
``Re z^3``; evaluation speed with 1,000 boundary elements and 10,000 interior points; N-D shells.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from vpf_sym import bem

X0 = np.array([0.3, 0.2, 0.1])


def shell_u(p: np.ndarray) -> np.ndarray:
    return 1 / np.linalg.norm(p - X0, axis=1) + p[:, 0] * p[:, 1]


def z3(p: np.ndarray) -> np.ndarray:
    return p[:, 0] ** 3 - 3 * p[:, 0] * p[:, 1] ** 2


def shell_points(dim: int, m: int, lo: float, hi: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(m, dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u * rng.uniform(lo, hi, m)[:, None]


def _rel(v: np.ndarray, exact: np.ndarray) -> float:
    return float(np.abs(v - exact).max() / np.abs(exact).max())


def vpf_shell(freq: int, points: np.ndarray) -> dict:
    t0 = time.perf_counter()
    dom = bem.Domain(
        outer=bem.sphere([0, 0, 0], 2.0, freq), holes=[bem.sphere([0, 0, 0], 1.0, freq)]
    )
    sol = bem.solve(dom, dirichlet=shell_u)
    t1 = time.perf_counter()
    v = sol.potential(points)
    t2 = time.perf_counter()
    return {"elements": dom.size, "unknowns": dom.size, "setup": t1 - t0, "eval": t2 - t1,
            "error": _rel(v, shell_u(points))}  # fmt: skip


def _bempp_data(bpp):
    @bpp.real_callable
    def data(x, n, domain_index, result):
        r = np.sqrt((x[0] - 0.3) ** 2 + (x[1] - 0.2) ** 2 + (x[2] - 0.1) ** 2)
        result[0] = 1 / r + x[0] * x[1]

    return data


def bempp_shell(freq: int, points: np.ndarray) -> dict | None:
    """bempp-cl, P1 Dirichlet / P0 Neumann Galerkin, on the same meshes (hole faces reversed)."""
    try:
        import bempp_cl.api as bpp
    except ImportError:
        return None
    outer = bem.sphere([0, 0, 0], 2.0, freq)
    hole = bem.sphere([0, 0, 0], 1.0, freq)
    verts = np.concatenate([outer.vertices, hole.vertices])
    faces = np.concatenate([outer.elements, hole.elements[:, ::-1] + len(outer.vertices)])
    t0 = time.perf_counter()
    grid = bpp.Grid(verts.T, faces.T)
    p1 = bpp.function_space(grid, "P", 1)
    dp0 = bpp.function_space(grid, "DP", 0)
    ident = bpp.operators.boundary.sparse.identity(p1, p1, dp0)
    dlp = bpp.operators.boundary.laplace.double_layer(p1, p1, dp0)
    slp = bpp.operators.boundary.laplace.single_layer(dp0, p1, dp0)
    g = bpp.GridFunction(p1, fun=_bempp_data(bpp))
    rhs = (0.5 * ident + dlp) * g
    phi, _ = bpp.linalg.gmres(slp, rhs, tol=1e-8)
    t1 = time.perf_counter()
    v = (bpp.operators.potential.laplace.single_layer(dp0, points.T) * phi
         - bpp.operators.potential.laplace.double_layer(p1, points.T) * g).ravel()  # fmt: skip
    t2 = time.perf_counter()
    return {"elements": len(faces), "unknowns": p1.global_dof_count + dp0.global_dof_count,
            "setup": t1 - t0, "eval": t2 - t1, "error": _rel(v, shell_u(points))}  # fmt: skip


def vpf_annulus(n: int, points: np.ndarray) -> dict:
    t0 = time.perf_counter()
    dom = bem.Domain(outer=bem.sphere([0, 0], 2.0, n), holes=[bem.sphere([0, 0], 1.0, n)])
    sol = bem.solve(dom, dirichlet=z3)
    t1 = time.perf_counter()
    v = sol.potential(points)
    t2 = time.perf_counter()
    return {"unknowns": dom.size, "setup": t1 - t0, "eval": t2 - t1, "error": _rel(v, z3(points))}


class _Curves:
    """Both circles as one panel-bie geometry (normals out of the annulus)."""

    def __init__(self, n: int):
        t = 2 * np.pi * np.arange(n) / n
        u = np.stack([np.cos(t), np.sin(t)], axis=1)
        self.points = np.concatenate([2 * u, u])
        self.normals = np.concatenate([u, -u])
        self.weights = np.concatenate([np.full(n, 4 * np.pi / n), np.full(n, 2 * np.pi / n)])
        # their diagonal is kappa / (4 pi) with kernel (x - y).n / (2 pi r^2): kappa = nu.x"/|x'|^2
        self.curvature = np.concatenate([np.full(n, -0.5), np.full(n, 1.0)])


def panel_bie_annulus(n: int, points: np.ndarray) -> dict | None:
    """panel-bie's double-layer Nystrom operator on both circles (Re z^3 is a double layer).

    On a doubly connected domain ``-1/2 I + K`` has the null vector "1 on the hole"; the standard
    rank-one completion (add ``1_hole w_hole^T``) makes it invertible without changing V.
    """
    try:
        from panel_bie import DoubleLayerLaplace
        from panel_bie.kernels import laplace_double_layer_matrix
    except ImportError:
        return None
    t0 = time.perf_counter()
    g = _Curves(n)
    solver = DoubleLayerLaplace(g)
    a = solver.assemble().copy()
    hole = np.arange(2 * n) >= n
    a += np.outer(hole, hole * g.weights)
    mu = np.linalg.solve(a, z3(g.points))
    t1 = time.perf_counter()
    v = laplace_double_layer_matrix(points, g.points, g.normals, g.weights, same_points=False) @ mu
    t2 = time.perf_counter()
    return {"unknowns": 2 * n, "setup": t1 - t0, "eval": t2 - t1, "error": _rel(v, z3(points))}


def _eval_domain(kind: str, scale: int):
    """Problem of the evaluation benchmark: ~1,000 elements (``scale`` > 1 divides them)."""
    if kind == "2-D Nystrom":
        n = 500 // scale
        return bem.Domain(outer=bem.sphere([0, 0], 2.0, n), holes=[bem.sphere([0, 0], 1.0, n)]), z3
    if kind == "2-D panels":
        sq = [[-2, -2], [2, -2], [2, 2], [-2, 2]]
        hole = [[-1, -1], [-1, 1], [1, 1], [1, -1]][::-1]
        dom = bem.Domain(outer=bem.polygon(sq, max_panel=16 * scale / 500),
                         holes=[bem.polygon(hole, max_panel=8 * scale / 500)])  # fmt: skip
        return dom, z3
    if kind == "3-D triangles":
        f3 = max(1, 5 // scale)
        z = np.zeros(3)
        return bem.Domain(outer=bem.sphere(z, 2.0, f3), holes=[bem.sphere(z, 1.0, f3)]), shell_u
    dim, res = {"4-D patches": (4, 3), "5-D patches": (5, 2), "6-D patches": (6, 2)}[kind]
    z, x0 = np.zeros(dim), np.zeros(dim)
    x0[:2] = [0.3, -0.2]
    res = max(1, res // scale)
    dom = bem.Domain(outer=bem.sphere(z, 2.0, res), holes=[bem.sphere(z, 1.0, res)])
    return dom, lambda q: bem.fundamental(q - x0)


def _near_fraction(dom, p: np.ndarray) -> float:
    """Fraction of the points that need a near rule for at least one element."""
    from scipy.spatial import cKDTree

    from vpf_sym.bem import _collocation, _nystrom2d, _panels2d

    near = np.zeros(len(p), dtype=bool)
    for b in dom.boundaries:
        if b.kind in ("nystrom", "panel2d"):
            fac = _nystrom2d.NEAR_FACTOR if b.kind == "nystrom" else _panels2d.NEAR_FACTOR
            near |= cKDTree(b.nodes).query(p)[0] <= fac * b.h
        else:
            near[np.unique(_collocation.near_pairs(b, p)[0])] = True
    return float(near.mean())


def _timed(fn, repeats: int) -> tuple[float, float, tuple]:
    """Best wall and CPU seconds of ``repeats`` calls, and the last result."""
    walls, cpus, out = [], [], ()
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus), out


def eval_speed(kind: str, m: int = 10_000, scale: int = 1, repeats: int = 3,
               numpy_m: int | None = None) -> dict:
    """Seconds per point for V and grad V, m points uniform in the band, evaluated at once.

    "after": the compiled kernels (``vpf_sym.bem._fareval``; the first call compiles or loads
    them, excluded by a warm-up); "before": the NumPy path (``VPF_SYM_JIT=0``), timed once on
    the first ``numpy_m`` points (default all). Deviation: max over those points of
    |after - before| / max |before|, for V and for grad V. ``scale`` > 1 divides the element
    counts (smoke runs).
    """
    from vpf_sym.bem import _fareval

    dom, f = _eval_domain(kind, scale)
    sol = bem.solve(dom, dirichlet=f)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-2.0, 2.0, (int(m * 2**dom.dim * 2 / 3) + 100, dom.dim))
    p = pts[dom.level(pts) < -1e-3][:m]
    out: dict = {"elements": dom.size, "n": len(p), "near": _near_fraction(dom, p)}
    sol.evaluate(p[:10])  # compile / load the kernels
    wall, cpu, (v1, g1) = _timed(lambda: sol.evaluate(p), repeats)
    old = os.environ.get(_fareval.ENV_SWITCH)
    os.environ[_fareval.ENV_SWITCH] = "0"
    try:
        k = len(p) if numpy_m is None else min(numpy_m, len(p))
        before, _, (v0, g0) = _timed(lambda: sol.evaluate(p[:k]), 1)
    finally:
        if old is None:
            del os.environ[_fareval.ENV_SWITCH]
        else:
            os.environ[_fareval.ENV_SWITCH] = old
    v1, g1 = v1[:k], g1[:k]
    out.update(after=wall / len(p), after_cpu=cpu / len(p), before=before / k,
               dev_v=float(np.abs(v1 - v0).max() / np.abs(v0).max()),
               dev_g=float(np.abs(g1 - g0).max() / np.abs(g0).max()))  # fmt: skip
    return out


EVAL_KINDS = ["2-D Nystrom", "2-D panels", "3-D triangles", "4-D patches", "5-D patches",
              "6-D patches"]  # fmt: skip


def _print_eval(quick: bool) -> None:
    print("\n## Evaluation of V and grad V, ~1,000 boundary elements (us per point)\n")
    print(f"Load average before: {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores). Points "
          "uniform in the band (level < -1e-3), all at once (N-D: 2,000 points); after = "
          "compiled kernels (best of 3, wall and CPU time), before = NumPy path "
          f"(VPF_SYM_JIT=0, wall, {'first 20 points' if quick else 'all points'}); deviation "
          "= max |after - before| / max |before| there.\n")  # fmt: skip
    print("| boundary | elements | points | near fraction | before us/pt | after us/pt (wall) | "
          "after us/pt (CPU) | max rel. dev. V / grad V |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for kind in EVAL_KINDS:
        m = 200 if quick else (2000 if kind[0] in "456" else 10_000)
        e = eval_speed(kind, m, 5 if quick else 1, 1 if quick else 3, 20 if quick else None)
        print(f"| {kind} | {e['elements']} | {e['n']} | {e['near']:.2f} | "
              f"{e['before'] * 1e6:.1f} | {e['after'] * 1e6:.1f} | {e['after_cpu'] * 1e6:.1f} | "
              f"{e['dev_v']:.1e} / {e['dev_g']:.1e} |")  # fmt: skip
    print(f"\nLoad average after: {os.getloadavg()[0]:.1f}.")


def nd_solve(dim: int, res: int, points: int = 1000, numpy_points: int = 20) -> dict:
    """N-D shell 1 < r < 2: radial ``A + B r^(2-N)`` and ``Phi(x - x0)``, x0 inside the hole.

    Times: assembly + solve of the fundamental-solution problem (data with a live deviation
    from the element constants; the radial one costs the same), and evaluation of V and grad V
    at ``points`` points 1.1 < r < 1.9 at once by the compiled kernels (warm) and at the first
    ``numpy_points`` of them by the NumPy path (``VPF_SYM_JIT=0``). Errors: max relative at
    1.4 < r < 1.6 (200 points, the validation tests' set for N <= 5).
    """
    from vpf_sym.bem import _fareval

    z = np.zeros(dim)
    dom = bem.Domain(outer=bem.sphere(z, 2.0, res), holes=[bem.sphere(z, 1.0, res)])
    sol = bem.solve(dom, dirichlet={"outer": 0.0, 0: 1.0})
    b = 1.0 / (1.0 - 2.0 ** (2 - dim))
    p = shell_points(dim, 200, 1.4, 1.6)
    exact = -b * 2.0 ** (2 - dim) + b * np.linalg.norm(p, axis=1) ** (2 - dim)
    err = _rel(sol.potential(p), exact)
    x0 = np.zeros(dim)
    x0[:2] = [0.3, -0.2]
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    t0 = time.perf_counter()
    fund = bem.solve(dom, dirichlet=f)
    setup = time.perf_counter() - t0
    q = shell_points(dim, points, 1.1, 1.9, seed=3)
    fund.evaluate(q[:5])  # compile / load the kernels
    t0 = time.perf_counter()
    v1, g1 = fund.evaluate(q)
    fast = (time.perf_counter() - t0) / len(q)
    old = os.environ.get(_fareval.ENV_SWITCH)
    os.environ[_fareval.ENV_SWITCH] = "0"
    try:
        t0 = time.perf_counter()
        v0, g0 = fund.evaluate(q[:numpy_points])
        slow = (time.perf_counter() - t0) / numpy_points
    finally:
        if old is None:
            del os.environ[_fareval.ENV_SWITCH]
        else:
            os.environ[_fareval.ENV_SWITCH] = old
    dev = max(_rel(v1[:numpy_points], v0), _rel(g1[:numpy_points], g0))
    return {"unknowns": dom.size, "setup": setup, "fast": fast, "slow": slow, "dev": dev,
            "error": err, "fund_error": _rel(fund.potential(p), f(p))}  # fmt: skip


ND_CASES = [(4, 2), (4, 3), (4, 4), (5, 2), (5, 3), (5, 4), (6, 1), (6, 2), (6, 3)]


def _print_nd(quick: bool) -> None:
    print("\n## N-D shells, Dirichlet (max rel. error at 1.4 < r < 1.6)\n")
    print("Evaluation of V and grad V at 1,000 points 1.1 < r < 1.9 at once: compiled kernels "
          "(warm) and NumPy path (VPF_SYM_JIT=0, first 20 points; N = 6 res 3: 5); deviation = "
          "max rel. difference of V and grad V between the two.\n")  # fmt: skip
    print(
        "| N | res | unknowns | assembly + solve [s] | eval compiled [us/pt] | "
        "eval NumPy [us/pt] | speed-up | deviation | radial error | fundamental error |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for dim, res in [(4, 2)] if quick else ND_CASES:
        r = nd_solve(dim, res, 50 if quick else 1000, 5 if quick or (dim, res) == (6, 3) else 20)
        print(f"| {dim} | {res} | {r['unknowns']} | {r['setup']:.1f} | {r['fast'] * 1e6:.0f} | "
              f"{r['slow'] * 1e6:.0f} | {r['slow'] / r['fast']:.0f}x | {r['dev']:.0e} | "
              f"{r['error']:.1e} | {r['fund_error']:.1e} |")  # fmt: skip
    print(f"\nLoad average after: {os.getloadavg()[0]:.1f}.")


P1_CASES = [(4, 2, 0), (4, 2, 1), (4, 3, 0), (4, 3, 1), (4, 4, 0), (5, 2, 1), (5, 4, 0),
            (6, 2, 0), (6, 2, 1), (6, 3, 0)]  # fmt: skip


def nd_order(dim: int, res: int, order: int) -> dict:
    """Shell fundamental-solution problem with P0 (order 0) or P1 (order 1) patch densities:
    unknowns, assembly + solve time, max rel. error at 1.4 < r < 1.6 (50 points at N = 6, else
    200: the validation tests' sets)."""
    z = np.zeros(dim)
    dom = bem.Domain(outer=bem.sphere(z, 2.0, res), holes=[bem.sphere(z, 1.0, res)])
    x0 = np.zeros(dim)
    x0[:2] = [0.3, -0.2]
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    t0 = time.perf_counter()
    sol = bem.solve(dom, dirichlet=f, order=order)
    setup = time.perf_counter() - t0
    rng = np.random.default_rng(dim)  # as tests/validation/bem/test_bem_nd.py
    m = 50 if dim == 6 else 200
    u = rng.normal(size=(m, dim))
    p = u / np.linalg.norm(u, axis=1, keepdims=True) * rng.uniform(1.4, 1.6, m)[:, None]
    err = _rel(sol.potential(p), f(p))
    return {"unknowns": sol.diagnostics.unknowns, "setup": setup, "error": err}


def _print_order(quick: bool) -> None:
    print("\n## N-D shells, fundamental solution: P0 against P1 patch densities\n")
    print("| N | res | order | unknowns | assembly + solve [s] | max rel. error |")
    print("|---|---|---|---|---|---|")
    for dim, res, order in [(4, 2, 0), (4, 2, 1)] if quick else P1_CASES:
        r = nd_order(dim, res, order)
        print(f"| {dim} | {res} | P{order} | {r['unknowns']} | {r['setup']:.1f} | "
              f"{r['error']:.2e} |")  # fmt: skip


def large_shell(freq: int, method: str = "gmres") -> dict:
    """The 3-D shell at ``40 freq^2`` unknowns (freq 22: 19,360), with peak memory (issue 3).

    Peak resident memory from ``resource.getrusage`` (kB on Linux) covers the whole process.
    """
    import resource

    pts = shell_points(3, 1000, 1.2, 1.8)
    t0 = time.perf_counter()
    dom = bem.Domain(
        outer=bem.sphere([0, 0, 0], 2.0, freq), holes=[bem.sphere([0, 0, 0], 1.0, freq)]
    )
    sol = bem.solve(dom, dirichlet=shell_u, method=method)
    t1 = time.perf_counter()
    v = sol.potential(pts)
    t2 = time.perf_counter()
    d = sol.diagnostics
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # GiB
    return {"unknowns": d.unknowns, "assembly": d.assembly_seconds, "solve": d.solve_seconds,
            "method": d.method, "iterations": d.iterations, "residual": d.residual,
            "total": t1 - t0, "eval": t2 - t1, "error": _rel(v, shell_u(pts)),
            "peak_gib": peak}  # fmt: skip


def _print_large(freq: int) -> None:
    r = large_shell(freq)
    print("## 3-D shell at the largest size (GMRES, chunked assembly)\n")
    print("| unknowns | assembly [s] | solve [s] | GMRES iterations | residual | evaluation of "
          "1,000 points [s] | max error | peak memory [GiB] |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    print(f"| {r['unknowns']} | {r['assembly']:.0f} | {r['solve']:.0f} | {r['iterations']} | "
          f"{r['residual']:.1e} | {r['eval']:.2f} | {r['error']:.1e} | "
          f"{r['peak_gib']:.1f} |")  # fmt: skip


MIRROR_CASES = [(4, "aligned"), (5, "aligned"), (6, "aligned"), (6, "straddling")]


def mirror_box(dim: int, mesh: str) -> dict:
    """Mirror solve (``bem._mirror``) between the rounded boxes of the 6-D band fields (sides
    0.6 / 0.5 / 0.7 / ..., rho = 0.03, band 0.3: ``_levelmaps.RoundedBoxMap``) with the exact
    even harmonic ``u = 1 + sum a_j x_j^2``, ``sum a_j = 0`` as Dirichlet data: inner-boundary
    flux error (max / max exact) and interior error at 200 band points 0.1 <= q/delta <= 0.9
    (max, mean; / max |u|). ``aligned``: 2 flat + 1 arc cells per orthant axis (edges on cell
    boundaries); ``straddling``: 2 uniform cells per orthant axis, patches across the edges
    (``control._nd_mesh``)."""
    from vpf_sym.bem._levelmaps import RoundedBoxLevel, RoundedBoxMap
    from vpf_sym.bem._mirror import solve_mirror
    from vpf_sym.bem.shapes import _patches_boundary

    c = np.zeros(dim)
    half = np.array([0.3, 0.25, 0.35, 0.3, 0.2, 0.3])[:dim]
    lo, hi, rho, delta = c - half, c + half, 0.03, 0.3
    a = np.array([1.0, -0.5, 0.7, -1.2, 0.4, -0.4])[:dim]
    a[-1] -= a.sum()

    def surf(r: float):
        if mesh == "aligned":
            counts = np.full(dim, 4)
            b = np.full(dim, 0.5)
        else:
            counts, b = np.full(dim, 4), half / (half + r * np.pi / 4)
        return _patches_boundary(dim, counts, RoundedBoxMap(lo, hi, r, b),
                                 RoundedBoxLevel(lo, hi, r), orthant=True)

    def u(x):
        return 1.0 + (x**2) @ a

    t0 = time.perf_counter()
    dom = bem.Domain(outer=surf(rho + delta), holes=[surf(rho)])
    sol = solve_mirror(dom, c, dirichlet=u)
    setup = time.perf_counter() - t0
    hole = dom.holes[0]
    nb = dom.outer.size
    exact_flux = np.sum(2 * hole.nodes * a * dom.domain_normals(1), axis=1)
    flux = np.abs(sol.base.boundary_flux[nb:] - exact_flux).max() / np.abs(exact_flux).max()
    rng = np.random.default_rng(1)
    d = rng.normal(size=(200, dim))
    d /= np.linalg.norm(d, axis=1)[:, None]
    qt, t_lo, t_hi = rng.uniform(0.1, 0.9, 200) * delta, np.zeros(200), np.full(200, 5.0)
    lev = RoundedBoxLevel(lo, hi, rho).level
    for _ in range(60):
        tm = 0.5 * (t_lo + t_hi)
        up = lev(d * tm[:, None]) > qt
        t_hi, t_lo = np.where(up, tm, t_hi), np.where(up, t_lo, tm)
    x = d * t_lo[:, None]
    e = np.abs(sol.potential(x) - u(x)) / np.abs(u(x)).max()
    return {"unknowns": sol.diagnostics.unknowns, "setup": setup, "flux": flux,
            "max": e.max(), "mean": e.mean()}


def _print_mirror() -> None:
    print("\n## Mirror solve on rounded-box bands (rho = 0.1 delta), exact harmonic quadratic\n")
    print("| N | mesh | unknowns (orthant) | assembly + solve [s] | hole flux err | "
          "interior err max, mean |")
    print("|---|---|---|---|---|---|")
    for dim, mesh in MIRROR_CASES:
        r = mirror_box(dim, mesh)
        print(f"| {dim} | {mesh} | {r['unknowns']} | {r['setup']:.0f} | {r['flux']:.1e} | "
              f"{r['max']:.1e}, {r['mean']:.1e} |")


def mirror_eval(points: int = 200) -> dict:
    """Table-fill speed of a 6-D mirror solution: the ur5 joint-space box band (sides 0.4,
    band 0.3, rho = 0.03: ``control._nd_mesh``, P0, 2 x 192 orthant patches, V = 1 / 0), values
    at ``points`` chart nodes per level 0.2, 0.4, 0.6, 0.8 delta (64 images each): the value
    path (:mod:`vpf_sym.bem._mirror_eval`) and the generic path (``Solution.represent`` at the
    images, value and gradient kernels), CPU time per point on one thread and their largest
    difference."""
    from vpf_sym.bem import _fareval
    from vpf_sym.bem._mirror import reflections
    from vpf_sym.control import _nd_mesh, _spatial_nd
    from vpf_sym.control.obstacles import Box

    reg = Box((0.8, -1.2, 0.8, -1.7, -1.7, -0.2), (1.2, -0.8, 1.2, -1.3, -1.3, 0.2))
    delta, rho = 0.3, 0.03
    ch, surf, _ = _spatial_nd._chart_and_maps(reg, delta, rho)
    t0 = time.perf_counter()
    sol = _nd_mesh.solve_band(reg, surf(0.0), surf(delta), 1.0)
    setup = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    x = np.concatenate([ch.points(0, np.stack([rng.uniform(ch.breaks[j, 0], ch.breaks[j, 2],
                                                           points) for j in range(1, 6)], 1),
                                  q * delta) for q in (0.2, 0.4, 0.6, 0.8)])  # fmt: skip
    old = os.environ.get(_fareval.THREAD_ENV)
    os.environ[_fareval.THREAD_ENV] = "1"
    try:
        sol.represent(x[:4], gradient=False)  # compile / load the kernels
        t = time.process_time()
        fast = sol.represent(x, gradient=False)[0]
        t_fast = time.process_time() - t
        sig = reflections(6)
        t = time.process_time()
        imgs = (sol.centre + sig[:, None, :] * (x - sol.centre)[None]).reshape(-1, 6)
        slow = sol.base.represent(imgs, gradient=True)[0].reshape(64, -1).sum(axis=0)
        t_slow = time.process_time() - t
    finally:
        if old is None:
            os.environ.pop(_fareval.THREAD_ENV)
        else:
            os.environ[_fareval.THREAD_ENV] = old
    return {"setup": setup, "fast": t_fast / len(x) * 1e3, "slow": t_slow / len(x) * 1e3,
            "diff": float(np.abs(fast - slow).max()), "load": os.getloadavg()[0]}


def _print_mirror_eval() -> None:
    r = mirror_eval()
    print("\n## 6-D mirror solution, table fill (ur5 box band, 800 points x 64 images)\n")
    print("| path | CPU per point, 1 thread [ms] |\n|---|---|")
    print(f"| value path (_mirror_eval) | {r['fast']:.2f} |")
    print(f"| generic (value + gradient kernels) | {r['slow']:.2f} |")
    print(f"\nlargest difference {r['diff']:.1e}; solve {r['setup']:.0f} s; load {r['load']:.1f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smallest sizes only (smoke run)")
    ap.add_argument("--no-peers", action="store_true", help="skip bempp-cl and panel-bie")
    ap.add_argument("--large", type=int, metavar="FREQ", default=0,
                    help="3-D shell only, 40 FREQ^2 unknowns (22: 19,360)")  # fmt: skip
    ap.add_argument("--nd", action="store_true", help="N-D shells only (N = 4, 5, 6)")
    ap.add_argument("--mirror", action="store_true",
                    help="mirror solves on rounded-box bands only (N = 4, 5, 6; minutes)")
    ap.add_argument("--mirror-eval", action="store_true",
                    help="6-D mirror solution: table-fill speed of the value path only")
    args = ap.parse_args(argv)
    print(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}\n")  # fmt: skip
    if args.large:
        _print_large(args.large)
        return 0
    if args.mirror:
        _print_mirror()
        return 0
    if args.mirror_eval:
        _print_mirror_eval()
        return 0
    if args.nd:
        _print_nd(args.quick)
        _print_order(args.quick)
        return 0
    freqs = [3] if args.quick else [4, 8, 11, 14, 18]
    pts3 = shell_points(3, 300 if args.quick else 1000, 1.2, 1.8)
    print("## 3-D shell, Dirichlet, icosphere meshes (time in s, error = max rel. |V - u|)\n")
    print("| code | elements | unknowns | assembly + solve | evaluation | max error |")
    print("|---|---|---|---|---|---|")
    peer = not args.no_peers
    if peer and bempp_shell(2, pts3[:10]) is None:
        peer = False
    for f in freqs:
        r = vpf_shell(f, pts3)
        print(f"| vpf_sym | {r['elements']} | {r['unknowns']} | {r['setup']:.2f} | {r['eval']:.2f} "
              f"| {r['error']:.1e} |")  # fmt: skip
        if peer:
            q = bempp_shell(f, pts3)
            if q is not None:
                print(f"| bempp-cl | {q['elements']} | {q['unknowns']} | {q['setup']:.2f} | "
                      f"{q['eval']:.2f} | {q['error']:.1e} |")  # fmt: skip
    print("\n## 2-D annulus, Dirichlet Re z^3\n")
    print("| code | unknowns | assembly + solve | evaluation | max error |")
    print("|---|---|---|---|---|")
    rng = np.random.default_rng(2)
    rad, ang = rng.uniform(1.1, 1.9, 1000), rng.uniform(0, 2 * np.pi, 1000)
    pts2 = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
    for n in [16, 32] if args.quick else [16, 32, 64, 128, 200]:
        rows = [("vpf_sym", vpf_annulus(n, pts2))]
        if not args.no_peers:
            q = panel_bie_annulus(n, pts2)
            if q is not None:
                rows.append(("panel-bie", q))
        for name, row in rows:
            print(f"| {name} | {row['unknowns']} | {row['setup']:.3f} | {row['eval']:.3f} | "
                  f"{row['error']:.1e} |")  # fmt: skip
    _print_eval(args.quick)
    _print_nd(args.quick)
    _print_order(args.quick)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
