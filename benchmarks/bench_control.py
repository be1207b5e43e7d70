"""Time per evaluation of the control ``u(q, dq)`` (one obstacle), and the harmonic 3-D fields.

Control cases: the paper's polar arm with the slab (2-D task-space BEM field, mode vpf), ur5 with
a ball in its 6-D joint space (exact radial field, mode vpf, projected-goal LAC), ur5 with a box
for its tool position (3-D task space, harmonic BEM field, mode spf with explicit gains) and with
a box in its 6-D joint space (the distance-based N >= 4 fallback, ``fields = "distance"``).
Points inside the band (the expensive branch) and outside it.

Field cases: build time (two BEM solves plus the tables) and time per single-point
``sample`` of the harmonic 3-D box and ellipsoid fields (``vpf_sym.control._spatial``).
Accuracy of the shipped resolution (box 0.3 x 0.4 x 0.2, band 0.1, rho = 0.01; ellipsoid
semi-axes 0.15, 0.1, 0.08, band 0.1) against a direct BEM solve on a 2x finer mesh without the
vertex offset of ``_band_chart.level_mesh`` (box 13,696 unknowns, ellipsoid 7,776), 400 random
band points with 0.05 <= q_n/delta <= 0.95: box |Q_n| max 6.7e-2, median 5.0e-3, |V1n| max
2.0e-2, median 1.7e-3; ellipsoid |Q_n| max 4.1e-2, median 2.9e-3, |V1n| max 1.5e-2 (with
``_spatial.CELLS = 9``, 2.2x the build time: 5.2e-3, 4.0e-4, 2.6e-3) (the
previous ray-chart table with rho = 0.5 delta: ~0.2 at the box's rounded edges, ~3e-2 for the
ellipsoid, against its own solve). The distance-based ``Q_n = e_n`` differs from the harmonic
one by up to 0.45 (median 0.10) for that box, 0.08 (median 0.03) for the ellipsoid.

N-D table fields (N = 5, 6, ``--nd-sample``, also in the full run): time per single-point
``sample`` (the compiled kernel ``_jit_orthant.sample1`` and the Python path
``NdSpatialBandField._sample1`` it replaced) and per ``u(q, dq)`` for a 5-D box (a 5-DOF point
mass, joint space ``R^5``), a 6-D ellipsoid and the 6-D ur5 box (ur5 joint space, the
built-in ``ur5-box`` scenario), mode vpf with the default gains. Their tables are filled from an
exact stand-in field (``C exp(-3 q_n / delta)``; the sparse fill of ``SPARSE[N]`` and the chart of
the real build): the evaluation does not depend on the values, and the real builds take
minutes. Measured (session 5, load 3.0-3.2): sample 12.7 / 16.2 / 26.6 us compiled against
151 / 269 / 191 us in Python; ``u`` in the band 81 / 68 / 75 us (49-57 us at load 2.9 in an
earlier run); outside 11-25 us. With the face blend of ``Q_n`` (issue #4, session 5; helper
script on the same stand-in charts, load 3.0-3.4): the compiled sample costs the same away
from the face layers (5-D box / ellipsoid, 6-D box / ellipsoid: 13 / 7 / 33 / 35 us), 1.3-1.5x
where two faces blend (17 / 9 / 48 / 50 us) and 2-3x where all N do (24 / 24 / 100 / 98 us);
the Python ``_sample1``: 250-556 us, 775-1908 us with all N faces. The piece blend (issue
#4, session 6, last column): one more table contraction per tangent axis in a piece-break
layer; session 6, load 1.1-1.3, compiled sample: 5-D box 12.6 us at the band point (off the
layers; 10.9 on the BEM pickle), 14.2 / 19.7 with one / two piece layers plus a face layer;
6-D ur5 box 21.4 (that band point is in one piece layer; 15.6 off every layer on the BEM
pickle), 21.4 / 39.6; ``u`` in the band 52 / 53 / 64 us (5-D box, 6-D ellipsoid, 6-D box).
The level blend and the fold fade (session 7, last column: the band point moved into a
level-blend layer, and the two-piece-layer point too; load 1.7-2.0): 5-D box 14.6 us at the
band point, 17.5 / 30.1 in a level layer; 6-D box 26.6, 26.8 / 54.0; off every layer on the
BEM pickles 11.2 / 17.4 us (5-D / 6-D box; the code before: 11.0 / 16.8, same load ~1.5).

Prints Markdown tables. Run: ``python benchmarks/bench_control.py`` (``--quick``: a smoke run
at a coarse BEM resolution; ``--nd 5 6``: only the harmonic 5-D / 6-D fields, see
``_nd_table``: ~10 min for N = 5 on the loaded test machine; ``--nd 6``: 6-D ellipsoid and
the ur5 6-D box, 37 s + 114 s at load 1-2.7 (session 5);
``--exact 5 6``: the exact-answer ball check of the N-D tables by bins of q_n/delta,
``_nd_exact``: ~1 min for N = 5, ~3 min for N = 6; ``--nd6-loop [--field-in P]
[--field-out P]``: the harmonic 6-D box in the ur5 controller, its confinement /
orthogonality checks and the vpf / spf closed loops, see ``_nd6_loop``; ``--seams P ...``:
the ``Q_n`` jumps at the chart seams and ``Q_n . e_n`` near Gamma_delta of pickled N-D fields,
issue #4, see ``_seams``).
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

QUICK_GAINS = (("alpha1", 2.0), ("c_qdot", 3.0), ("alpha2", 4.0), ("v_sat", 1.0))


def _cases(quick: bool = False):
    """(name, controller, q in the band, q outside). ``quick``: explicit gains and mode spf
    (no partition, no gain sampling), for the smoke test."""
    import vpf_sym.robots as robots
    from vpf_sym.control import build_controller
    from vpf_sym.scenario import Obstacle, Scenario, Steering

    polar = robots.load("polar")
    slab = Obstacle(shape="box", lower=(0.6, 0.8), upper=(3.0, 1.2), band=0.3, name="slab")
    sc = Scenario(robot="polar", start=(np.pi / 4, np.sqrt(8.0)), target=(0.0, 2.0),
                  obstacles=(slab,),
                  steering=Steering(mode="spf" if quick else "vpf",
                                    gains=QUICK_GAINS if quick else "default"))
    inside = (np.arctan2(1.35, 2.0), np.hypot(2.0, 1.35))  # gripper (2, 1.35): in the band
    yield (f"polar, task 2-D, slab ({sc.steering.mode})", build_controller(sc, polar), inside,
           sc.start)

    ur5 = robots.load("ur5")
    q0 = np.zeros(6)
    qd = np.array([1.2, -0.8, 1.0, -0.5, 0.8, 0.3])
    mid = 0.5 * (q0 + qd)
    ball = Obstacle(shape="ball", center=tuple(mid), radius=0.35, band=0.3, name="ball")
    sc6 = Scenario(robot="ur5", start=tuple(q0), target=tuple(qd), space="joint",
                   obstacles=(ball,),
                   steering=Steering(mode="spf" if quick else "vpf",
                                     gains=QUICK_GAINS if quick else "default"))
    sc6 = Scenario(**{**sc6.__dict__, "pd": type(sc6.pd)(kp=50.0, kd=20.0,
                                                         gravity_compensation=True)})
    e = (qd - q0) / np.linalg.norm(qd - q0)
    inside6 = mid - (0.35 + 0.1) * e
    yield (f"ur5, joint 6-D, ball ({sc6.steering.mode})", build_controller(sc6, ur5), inside6,
           sc6.start)

    # 3-D task space: a box in front of the tool, harmonic BEM fields (the default)
    qt = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])
    tool = ur5.fk(qt)
    box = Obstacle(shape="box", lower=tuple(tool + [0.08, -0.1, -0.1]),
                   upper=tuple(tool + [0.2, 0.1, 0.1]), band=0.06, name="box")
    sc3 = Scenario(robot="ur5", start=tuple(qt), target=tuple(qt), space="task",
                   obstacles=(box,), steering=Steering(mode="spf", gains=QUICK_GAINS))
    q_in = _ik_point(ur5, qt, tool + [0.05, 0.0, 0.0])
    yield ("ur5, task 3-D, box (harmonic BEM, spf)", build_controller(sc3, ur5), q_in, qt)

    box6 = Obstacle(shape="box", lower=tuple(mid - 0.3), upper=tuple(mid + 0.3), band=0.3,
                    name="box6")
    sc6b = Scenario(robot="ur5", start=tuple(q0), target=tuple(qd), space="joint",
                    obstacles=(box6,),
                    steering=Steering(mode="spf", gains=QUICK_GAINS, fields="distance"))
    yield ("ur5, joint 6-D, box (distance, spf)", build_controller(sc6b, ur5),
           mid - (0.3 * np.sqrt(6) + 0.1) * np.ones(6) / np.sqrt(6), sc6b.start)


def _ik_point(robot, q0, x):
    """Joints that put the tool at ``x`` (3,), near ``q0`` (Gauss-Newton)."""
    q = np.array(q0, dtype=float)
    for _ in range(50):
        r = x - robot.fk(q)
        q = q + np.linalg.lstsq(robot.jacobian(q), r, rcond=None)[0]
    return q


def _field_rows(quick: bool):
    """(name, build seconds, unknowns, sample [us]) of the harmonic 3-D fields."""
    from vpf_sym.control import _spatial
    from vpf_sym.control.obstacles import Box, Ellipsoid

    n = 20 if quick else 2000
    for name, reg, rho in (
        ("box 0.3 x 0.4 x 0.2", Box((0.3, -0.2, 0.1), (0.6, 0.2, 0.3)), 0.01),
        ("ellipsoid 0.15, 0.1, 0.08", Ellipsoid((0.4, 0.0, 0.3), (0.15, 0.1, 0.08)), 0.0),
    ):
        t = time.perf_counter()
        f = _spatial.build_spatial_field(reg, 0.1, 0.04, rho)
        build = time.perf_counter() - t
        x = f.chart.points(0, np.array([[0.05, 0.12]]), 0.04)
        best = np.inf
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(n):
                f.sample(x)
            best = min(best, (time.perf_counter() - t) / n * 1e6)
        yield name, build, sum(f.diagnostics["unknowns"]), f.F1[0].size * 6, best


QUICK_BEM = {"MESH_H": 1.5, "MESH_ARC": 2, "CELLS": 6, "NA": 10}  # coarse 3-D BEM fields


def _tables(quick: bool, n: int) -> None:
    print("| case | in band [us] | outside band [us] |")
    print("|---|---|---|")
    for name, ctrl, q_in, q_out in _cases(quick):
        print(f"| {name} | {_time(ctrl, q_in, n):.1f} | {_time(ctrl, q_out, n):.1f} |")
    print("\n| harmonic 3-D field (band 0.1) | build [s] | BEM unknowns (2 solves) | table "
          "entries (V1n) | sample, 1 point [us] |")
    print("|---|---|---|---|---|")
    for name, build, unknowns, entries, us in _field_rows(quick):
        print(f"| {name} | {build:.1f} | {unknowns} | {entries} | {us:.0f} |")


def _time(ctrl, q, n, repeats=5):
    """Best of ``repeats`` batches of ``n`` calls [us per call] (robust to a loaded machine)."""
    q = np.asarray(q, dtype=float)
    dq = np.full(len(q), 0.05)
    ctrl(q, dq)
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            ctrl(q, dq)
        best = min(best, (time.perf_counter() - t) / n * 1e6)
    return best


def _nd_table(dims: list[int]) -> None:
    """Harmonic N-D fields (N = 5, 6; sparse-grid tables): build time, BEM evaluations, time
    per single-point sample, and accuracy against a direct evaluation of the same BEM
    solution at 150 band points with 0.15 <= q_n/delta <= 0.85 (band 0.3, inner 0.12)."""
    from vpf_sym.control import _spatial_nd
    from vpf_sym.control.fields import C_V1N
    from vpf_sym.control.obstacles import Box, Ellipsoid

    print("\n| harmonic N-D field | build [s] | BEM points | sample [us] | V1n err / C mean, "
          "max | Q_n err [deg] mean, max | e_n err [deg] mean |")
    print("|---|---|---|---|---|---|---|")
    ax = (0.5, 0.4, 0.45, 0.35, 0.3, 0.4)
    for n in dims:
        cases = [(f"{n}-D ellipsoid", Ellipsoid((0.0,) * n, ax[:n]), 0.0)]
        if n == 5:
            cases.append((f"{n}-D box", Box((-0.15,) * n, (0.15, 0.2, 0.1, 0.15, 0.25)), 0.03))
        if n == 6:  # the ur5 joint-space box (sides 0.4; mirror solve, bem._mirror)
            cases.append((f"{n}-D box", Box((0.8, -1.2, 0.8, -1.7, -1.7, -0.2),
                                            (1.2, -0.8, 1.2, -1.3, -1.3, 0.2)), 0.03))
        for name, reg, rho in cases:
            t = time.perf_counter()
            f = _spatial_nd.build_nd_field(reg, 0.3, 0.12, rho)
            build = time.perf_counter() - t
            rng = np.random.default_rng(7)
            c = (np.asarray(reg.center) if isinstance(reg, Ellipsoid)
                 else 0.5 * (np.asarray(reg.lower) + np.asarray(reg.upper)))
            d = rng.normal(size=(150, n))
            d /= np.linalg.norm(d, axis=1)[:, None]
            qs, lo, hi = rng.uniform(0.15, 0.85, 150) * 0.3, np.zeros(150), np.full(150, 9.0)
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                up = reg.signed_distance(c + mid[:, None] * d) - rho > qs
                hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
            x = c + (0.5 * (lo + hi))[:, None] * d
            v, g = f.sol_v1n.evaluate(x, gradient=True)
            qb = -g / np.linalg.norm(g, axis=1)[:, None]
            ev = np.abs(f.V1n(x) - v) / C_V1N
            aq = np.degrees(np.arccos(np.clip(np.sum(f.Qn(x) * qb, axis=1), -1, 1)))
            ae = np.degrees(np.arccos(np.clip(np.sum(reg.closest(x)[2] * qb, axis=1), -1, 1)))
            f.sample(x[:1])
            t = time.perf_counter()
            for k in range(100):
                f.sample(x[k : k + 1])
            us = (time.perf_counter() - t) / 100 * 1e6
            print(f"| {name} | {build:.0f} | {f.diagnostics['bem_points']} | {us:.0f} | "
                  f"{ev.mean():.1e}, {ev.max():.1e} | {aq.mean():.2f}, {aq.max():.1f} | "
                  f"{ae.mean():.2f} |")


def _nd6_loop(pickle_in: str | None, pickle_out: str | None) -> None:
    """The harmonic 6-D box field (mirror solve) in the controller: ``u_l`` zero outside the
    band, faded at ``Gamma_delta``, ``Q_n . Q_t``, ``Q_n = e_n`` on Gamma; then the ur5
    closed loop (built-in ``ur5-box``) with modes vpf and spf. ``pickle_in``: reuse a field pickled
    by an earlier ``pickle_out`` run (the build takes minutes)."""
    import dataclasses
    import pickle

    from vpf_sym.control import bands, build_controller
    from vpf_sym.scenario.check import check_scenario
    from vpf_sym.scenario.load import load_scenario
    from vpf_sym.sim import simulate

    sc = load_scenario("ur5-box", check=False)
    robot = check_scenario(sc)
    obs = sc.obstacles[0]
    key = bands._key(obs, 6, "harmonic")
    t = time.perf_counter()
    if pickle_in:
        with open(pickle_in, "rb") as fh:
            fld = pickle.load(fh)
    else:  # built directly (not from the disk cache): the timing of a fresh build
        from vpf_sym.control._spatial_nd import build_nd_field

        delta, dd = bands.band_params(obs)
        fld = build_nd_field(bands.band_region(obs, 6), delta, dd, bands.ROUNDING * delta)
    bands.FIELD_CACHE[key] = dataclasses.replace(fld, key=key)
    fld = bands.band_field(obs, 6)
    print(f"field: {fld!r}, {time.perf_counter() - t:.0f} s, {fld.diagnostics}")
    if pickle_out:
        with open(pickle_out, "wb") as fh:
            pickle.dump(fld, fh)
    ctrl = build_controller(sc, robot)
    steer, f = ctrl.steering[0], ctrl.steering[0].field
    rng = np.random.default_rng(31)
    n = 6
    lo, hi = np.asarray(obs.lower), np.asarray(obs.upper)
    c = 0.5 * (lo + hi)

    def rays(q):  # points at levels q (m,) on random rays from the centre (bisection)
        d = rng.normal(size=(len(q), n))
        d /= np.linalg.norm(d, axis=1)[:, None]
        a, b = np.zeros(len(q)), np.full(len(q), 9.0)
        for _ in range(60):
            m = 0.5 * (a + b)
            up = f.region.closest(c + m[:, None] * d)[0] - f.rho > q
            b, a = np.where(up, m, b), np.where(up, a, m)
        return c + b[:, None] * d

    dq = np.zeros(n)
    out = rays(rng.uniform(1.0, 1.5, 50) * f.delta)
    edge = rays(np.full(50, (1 - 1e-4) * f.delta))
    band = rays(rng.uniform(0.0, 1.0, 400) * f.delta)
    on = rays(np.zeros(50))
    s = f.sample(band)
    umax = max(float(np.linalg.norm(steer.u(q, dq))) for q in band[:50])
    print(f"max |u_l| outside the band: {max(np.abs(steer.u(q, dq)).max() for q in out):.1e}; "
          f"at (1 - 1e-4) delta: {max(np.linalg.norm(steer.u(q, dq)) for q in edge):.2e} "
          f"(max_force {steer.max_force:.3g}, in band up to {umax:.3g}); "
          f"max |Q_n . Q_t| {np.max(np.abs(np.sum(s.Qn * s.Qt, axis=1))):.1e}; "
          f"max |Q_n - e_n| on Gamma "
          f"{np.max(np.linalg.norm(f.Qn(on) - f.region.closest(on)[2], axis=1)):.1e}")
    print("\n| 6-D ur5 box, harmonic | reached | final error | penetrated | min clearance | "
          "stalled | wall [s] |")
    print("|---|---|---|---|---|---|---|")
    for mode in ("vpf", "spf"):
        scm = dataclasses.replace(sc, steering=dataclasses.replace(sc.steering, mode=mode))
        t = time.perf_counter()
        res = simulate(scm, robot=robot, controller=build_controller(scm, robot))
        m = res.metrics
        print(f"| {mode} (rtol {scm.sim.rtol:g}) | {m.reached} | {m.final_error:.3g} | "
              f"{m.penetrated} | "
              f"{m.min_clearance[0]:.3g} | {m.stalled} | {time.perf_counter() - t:.0f} |")


def _seams(paths: list[str], m: int = 300) -> None:
    """Issue #4 defects of pickled N-D table fields (``--seams P ...``; no build).

    Chart seams: points ``X(i, u, q)`` (:meth:`OrthantChart.points`, which continues the chart
    across them) with the tangent coordinate ``u_j`` at the end of its second piece (the face
    seam ``w_i = w_j``) or at the piece break (boxes: flat/arc at ``w_j = 0``; ellipsoids:
    ``u_j = 1/2``), ``m`` random ``(i, j, u, q)``, ``q/delta`` in [0.05, 0.95], random orthant;
    the angle between ``Q_n`` at ``u_j = b -+ 1e-9 (b_2 - b_0)`` (continuous field: ~1e-7 deg).
    Gamma_delta end: 4,000 points per level ``q`` (random rounded corners, order 1..N), the
    count of ``Q_n . e_n <= 0`` and the minimum of ``V1n`` (harmonic, >= 0 in the band).
    Prints two Markdown tables. Face seams, median / 90 % / max [deg], before -> after the
    face blend (session 5, the same pickles: 4-D box, 4-D ellipsoid, 5-D box, 6-D ur5 box):
    0.69 / 1.0 / 1.7, 0.04 / 0.13 / 0.28, 0.76 / 2.5 / 9.9, 4.5 / 15 / 99 -> 0 / 8.5e-7 /
    <= 3.3e-6 for all four (the 1e-9 step); the Gamma_delta end unchanged (6-D box: 39 -> 38
    of 4000 points with ``Q_n . e_n <= 0`` on Gamma_delta, 24 -> 24 at 0.8 delta). Piece
    breaks before -> after the piece blend (session 6, boxes; load 2.5): 4-D 0.58 / 2.9 /
    5.7, 5-D 0.56 / 3.2 / 8.8, 6-D 2.5 / 13 / 64 -> 0 / <= 1.2e-6 / <= 3.8e-6; the 4-D
    ellipsoid's (one chart on both pieces, not blended) 0.015 / 0.05 / 0.25; Gamma_delta:
    6-D box 35 of 4000 with ``Q_n . e_n <= 0``, 24 at 0.8 delta.
    """
    import math
    import pickle

    rows, ends = [], []
    for path in paths:
        with open(path, "rb") as fh:
            fld = pickle.load(fh)
        ch, n = fld.chart, fld.dim
        rng = np.random.default_rng(0)
        res: dict[str, list[float]] = {"face seam": [], "piece break": []}
        for _ in range(m):
            q = rng.uniform(0.05, 0.95) * fld.delta
            i = int(rng.integers(n))
            cols = [k for k in range(n) if k != i]
            t = int(rng.integers(n - 1))
            j = cols[t]
            u = np.array([rng.uniform(ch.breaks[k, 0], ch.breaks[k, 2]) for k in cols])
            flip = rng.random(n) < 0.5
            for name, col in (("face seam", 2), ("piece break", 1)):
                uu = np.tile(u, (2, 1))
                h = 1e-9 * (ch.breaks[j, 2] - ch.breaks[j, 0])
                uu[0, t], uu[1, t] = ch.breaks[j, col] - h, ch.breaks[j, col] + h
                x = ch.points(i, uu, q)
                x = np.where(flip, 2 * ch.c - x, x)
                qa, qb = fld.sample(x[:1]).Qn[0], fld.sample(x[1:]).Qn[0]
                res[name].append(math.degrees(math.acos(min(1.0, max(-1.0, qa @ qb)))))
        for name, a in res.items():
            v = np.array(a)
            rows.append(f"| {n}-D {ch.kind} ({path}) | {name} | {len(v)} | "
                        f"{np.median(v):.3g} | {np.percentile(v, 90):.3g} | {v.max():.3g} |")
        rng = np.random.default_rng(1)
        for frac in (1.0, 0.97, 0.9, 0.8):
            k = 4000
            wdir = np.abs(rng.normal(size=(k, n))) * (rng.random((k, n)) < 0.6)
            wdir[wdir.sum(axis=1) == 0, 0] = 1.0
            wdir /= np.linalg.norm(wdir, axis=1)[:, None]
            if ch.kind == "box":
                y = ch.c + rng.uniform(0, 1, (k, n)) * (ch.hi - ch.c)
                x = np.where(wdir > 0, ch.hi, y) + (fld.rho + frac * fld.delta) * wdir
            else:  # rays: directions with a few dominant axes, bisection onto the level
                x = np.concatenate([ch.points(int(np.argmax(d)), (d[np.arange(n) != np.argmax(d)]
                                    / d.max())[None], frac * fld.delta) for d in wdir / ch.S])
            x = np.where(rng.random((k, n)) < 0.5, 2 * ch.c - x, x)
            s = fld.sample(x)
            e = fld.region.closest(x)[2]
            dot = np.sum(s.Qn * e, axis=1)
            ends.append(f"| {n}-D {ch.kind} | {frac:g} | {int(np.sum(dot <= 0))} / {k} | "
                        f"{dot.min():.3f} | {float(np.min(fld.V1n(x))):.3g} |")
    print("| field | seam | points | median jump [deg] | 90 % | max |\n|---|---|---|---|---|---|")
    print("\n".join(rows))
    print("\n| field | q / delta | Q_n . e_n <= 0 | min Q_n . e_n | min V1n [C] |"
          "\n|---|---|---|---|---|")
    print("\n".join(ends))


def _nd_exact(dims: list[int]) -> None:
    """Exact-answer check of the N-D table pipeline (issue #4): a ball built as an ellipsoid
    with equal semi-axes (R = 0.4, band 0.3, inner 0.12; ``build_nd_field`` directly, not the
    radial shortcut), against the closed form ``V1n = C (r^(2-N) - Rd^(2-N)) / (R^(2-N) -
    Rd^(2-N))``, ``Q_n = e_r``, by bins of q_n/delta from 0 to 1 (60 random points each): the
    table's V1n error / C and Q_n angle, and the same for a direct evaluation of the BEM
    solution (``sol_v1n.evaluate``) that the box/ellipsoid accuracy rows above compare with."""
    from vpf_sym.control import _spatial_nd
    from vpf_sym.control.fields import C_V1N
    from vpf_sym.control.obstacles import Ellipsoid

    R, delta, bins = 0.4, 0.3, np.array([0, 0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7,
                                         0.8, 0.9, 1.0])
    for n in dims:
        t = time.perf_counter()
        f = _spatial_nd.build_nd_field(Ellipsoid((0.0,) * n, (R,) * n), delta, 0.12, 0.0)
        build = time.perf_counter() - t
        rng = np.random.default_rng(41)
        qs = np.concatenate([rng.uniform(a, b, 60)
                             for a, b in zip(bins[:-1], bins[1:], strict=True)])
        d = rng.normal(size=(len(qs), n))
        d /= np.linalg.norm(d, axis=1)[:, None]
        r = R + qs * delta
        x = r[:, None] * d
        rd = R + delta
        exact = C_V1N * (r ** (2 - n) - rd ** (2 - n)) / (R ** (2 - n) - rd ** (2 - n))
        ev = np.abs(f.V1n(x) - exact) / C_V1N
        aq = np.degrees(np.arccos(np.clip(np.sum(f.Qn(x) * d, axis=1), -1, 1)))
        inside = (qs > 1e-6) & (qs < 1 - 1e-6)
        eb, ab = np.full(len(qs), np.nan), np.full(len(qs), np.nan)
        vb, gb = f.sol_v1n.evaluate(x[inside], gradient=True)
        assert gb is not None
        eb[inside] = np.abs(vb - exact[inside]) / C_V1N
        ab[inside] = np.degrees(np.arccos(np.clip(
            np.sum(-gb / np.linalg.norm(gb, axis=1)[:, None] * d[inside], axis=1), -1, 1)))
        print(f"\n{n}-D ball as an ellipsoid (sparse level {f.diagnostics['sparse_level']}, "
              f"{f.diagnostics['bem_points']} BEM points, build {build:.0f} s)\n")
        print("| q_n/delta | table V1n err / C mean, max | table Q_n [deg] mean, max | "
              "direct BEM V1n err / C mean, max | direct BEM Q_n [deg] mean, max |")
        print("|---|---|---|---|---|")
        for a, b in zip(bins[:-1], bins[1:], strict=True):
            k = (qs >= a) & (qs < b)
            print(f"| {a:g}-{b:g} | {ev[k].mean():.1e}, {ev[k].max():.1e} | "
                  f"{aq[k].mean():.2f}, {aq[k].max():.2f} | {np.nanmean(eb[k]):.1e}, "
                  f"{np.nanmax(eb[k]):.1e} | {np.nanmean(ab[k]):.1f}, {np.nanmax(ab[k]):.1f} |")


class _ExactStandIn:
    """``represent`` of a BEM solution replaced by ``top exp(-3 (q_n - q0) / (q1 - q0))``."""

    def __init__(self, region, rho: float, q0: float, q1: float, top: float):
        self.region, self.rho, self.q0, self.q1, self.top = region, rho, q0, q1, top

    def represent(self, x, gradient=False):
        q = self.region.closest(x)[0] - self.rho
        return self.top * np.exp(-3.0 * (q - self.q0) / (self.q1 - self.q0)), None


def _standin_field(region, delta: float, dd: float, rho: float, key: tuple = ()):
    """An ``NdSpatialBandField`` on the production chart and levels with tables filled (sparse
    grid of ``SPARSE[N]``) from :class:`_ExactStandIn` instead of two BEM solves."""
    from vpf_sym.control import _spatial_nd as S
    from vpf_sym.control.fields import C_V1N

    ch, _, kappa = S._chart_and_maps(region, delta, rho)
    kappa += S.GRADING * delta
    sp = S.SPARSE.get(region.dim)
    F1 = S._table(_ExactStandIn(region, rho, 0.0, delta, C_V1N), ch,
                  S._qlevels(S.NQ, 0.0, delta, kappa), C_V1N, sp)
    F2 = S._table(_ExactStandIn(region, rho, dd, delta, 1.0), ch,
                  S._qlevels(S.NQ2, dd, delta, kappa + dd), 1.0, sp)
    return S.NdSpatialBandField(region, delta, dd, rho, ch, F1, F2, kappa, kappa + dd, None,
                                None, key=key)


POINT5 = ('<robot name="point5"><link name="world"/>{links}{joints}</robot>')


def _point5_urdf(folder) -> str:
    """A point mass on x, y, z prismatic joints, then revolute joints about z and x carrying
    unit inertias (joint space ``R^5``, ``D`` constant and positive definite)."""
    from pathlib import Path

    link = ('<link name="{0}"><inertial><mass value="{1}"/><inertia ixx="{2}" ixy="0" '
            'ixz="0" iyy="{2}" iyz="0" izz="{2}"/></inertial></link>')
    joint = ('<joint name="j{0}" type="{4}"><parent link="{1}"/><child link="{2}"/>'
             '<axis xyz="{3}"/><limit lower="-5" upper="5" effort="100" velocity="10"/>'
             '</joint>')
    names = ["s0", "s1", "s2", "s3", "p"]
    axes = ["1 0 0", "0 1 0", "0 0 1", "0 0 1", "1 0 0"]
    kinds = ["prismatic"] * 3 + ["revolute"] * 2
    links = "".join(link.format(nm, 1.0 if nm == "p" else 0.0, 1.0 if k >= 3 else 0.0)
                    for k, nm in enumerate(names))
    joints = "".join(joint.format(k, "world" if k == 0 else names[k - 1], names[k], axes[k],
                                  kinds[k]) for k in range(5))
    path = Path(folder) / "point5.urdf"
    path.write_text(POINT5.format(links=links, joints=joints))
    return str(path)


def _nd_sample_cases(folder):
    """(name, controller, q in the band, q outside) of the N = 5, 6 table fields."""
    from vpf_sym.control import bands, build_controller
    from vpf_sym.scenario.check import check_scenario
    from vpf_sym.scenario.load import load_scenario, scenario_from_dict, scenario_to_dict

    box5 = {"robot": _point5_urdf(folder), "space": "joint", "start": [-0.8, 0.05, 0.0, 0.02, 0.0],
            "target": [0.8, 0.0, 0.0, 0.0, 0.0],
            "pd": {"kp": 1.0, "kd": 2.0, "gravity_compensation": True},
            "steering": {"mode": "vpf", "gains": "default"},
            "obstacles": [{"name": "box5", "shape": "box", "lower": [-0.15] * 5,
                           "upper": [0.15, 0.2, 0.1, 0.15, 0.25], "band": 0.3}]}
    box6 = scenario_to_dict(load_scenario("ur5-box", check=False))
    ell6 = dict(box6, name="ur5-egg6")
    ell6["obstacles"] = [{"name": "egg6", "shape": "ellipsoid",
                          "center": [1.0, -1.0, 1.0, -1.5, -1.5, 0.0],
                          "semi_axes": [0.3, 0.35, 0.3, 0.32, 0.33, 0.35], "band": 0.3}]
    for name, d in (("5-D box, point mass, joint R^5", box5),
                    ("6-D ellipsoid, ur5 joint", ell6), ("6-D box, ur5 joint", box6)):
        sc = scenario_from_dict(d)
        robot = check_scenario(sc)
        obs = sc.obstacles[0]
        key = bands._key(obs, len(sc.start), "harmonic")
        delta, dd = bands.band_params(obs)
        rho = bands.ROUNDING * delta if obs.shape == "box" else 0.0
        bands.FIELD_CACHE[key] = _standin_field(bands.band_region(obs, len(sc.start)), delta,
                                                dd, rho, key=key)
        try:
            ctrl = build_controller(sc, robot)
        finally:
            del bands.FIELD_CACHE[key]
        fld = ctrl.steering[0].field
        c = fld.chart.c
        e = np.linspace(-1.0, 1.0, len(c)) + 0.3
        e /= np.linalg.norm(e)
        lo, hi = 0.0, 4.0
        for _ in range(60):  # q in the band at q_n = 0.5 delta (0.3 delta for the LAC-free
            mid = 0.5 * (lo + hi)  # part would be the same cost)
            if fld.signed_distance((c + mid * e)[None])[0] > 0.5 * delta:
                hi = mid
            else:
                lo = mid
        yield name, ctrl, c + hi * e, np.asarray(sc.start, dtype=float)


def _nd_sample(n: int) -> None:
    import tempfile

    print("\n| N-D table field (stand-in table, mode vpf) | sample compiled [us] | sample "
          "Python [us] | u in band [us] | u outside band [us] | compiled, 1 / 2 piece layers "
          "+ a face layer [us] | compiled, level layer / + 2 piece layers + a face layer [us] |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, ctrl, q_in, q_out in _nd_sample_cases(tmp):
            fld = ctrl.steering[0].field
            x = q_in[None]
            fast = _best(lambda: fld.sample(x), n)  # noqa: B023 (called inside the loop)
            slow = _best(lambda: fld._sample1(x), max(n // 10, 20))  # noqa: B023
            lay, lev = "-", "-"
            if fld.chart.kind == "box":  # the piece blend (issue #4): points in its layers
                pts = _layer_points(fld, q_in)
                lay = " / ".join(f"{_best(lambda: fld.sample(p), n):.1f}"  # noqa: B023
                                 for p in pts)
                lev = " / ".join(f"{_best(lambda: fld.sample(p), n):.1f}"  # noqa: B023
                                 for p in (_level_point(fld, x), _level_point(fld, pts[1])))
            print(f"| {name} | {fast:.1f} | {slow:.0f} | {_time(ctrl, q_in, n):.1f} | "
                  f"{_time(ctrl, q_out, n):.1f} | {lay} | {lev} |")


def _layer_points(fld, x: np.ndarray) -> list[np.ndarray]:
    """Two (1, N) points at the level of ``x`` on its face: one tangent axis in its
    piece-break layer; two of them and a third tangent coordinate in a face-seam layer."""
    from vpf_sym.control import _orthant_blends as OB

    ch = fld.chart
    z = ch.c + np.abs(x - ch.c)
    i, u, _, cols = ch.coords(z[None])
    q = float(np.linalg.norm(ch.weights(z[None]))) - fld.rho
    out = []
    for nb in (1, 2):
        uu = u.copy()
        for t in range(nb):  # just off the break: |d_j| ~ 0.3 PIECE rho < PIECE |w|
            uu[0, t] = ch.breaks[cols[0, t], 1] + 0.3 * OB.PIECE * fld.rho
        if nb == 2:
            uu[0, 2] = ch.breaks[cols[0, 2], 2] * (1.0 - 1e-3)
        out.append(ch.points(int(i[0]), uu, q))
    return out


def _level_point(fld, x: np.ndarray) -> np.ndarray:
    """(1, N): ``x`` (1, N, a box band point) moved along its normal into the level-blend
    layer of the first switching level node above it (``us = l + LAM / 2``)."""
    from vpf_sym.control import _orthant_blends as OB

    nq = fld.F1.shape[-1]
    d, _, e = fld.region.closest(x)
    lam = np.log1p(fld.delta / fld.kappa1)
    us = np.log1p((d[0] - fld.rho) / fld.kappa1) / lam * (nq - 1)
    sw = [lv for lv in range(1, nq - 1)
          if OB.level_start1(lv - 0.5, nq) != OB.level_start1(lv + 0.5, nq)]
    lv = next((v for v in sw if v >= us), sw[-1]) + 0.5 * OB.LAM
    q = fld.kappa1 * np.expm1(lv / (nq - 1) * lam)
    return x + (q - (d[0] - fld.rho)) * e


def _best(fn, n: int, repeats: int = 5) -> float:
    """Best of ``repeats`` batches of ``n`` calls of ``fn()`` [us per call]."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n * 1e6)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few repetitions (smoke run)")
    ap.add_argument("--nd", type=int, nargs="*", default=None, metavar="N",
                    help="only the harmonic N-D field table for these N (5, 6; minutes each)")
    ap.add_argument("--exact", type=int, nargs="*", default=None, metavar="N",
                    help="only the exact-answer ball check of the N-D tables (5, 6)")
    ap.add_argument("--nd-sample", action="store_true",
                    help="only the N = 5, 6 table fields: sample and u(q, dq) timings")
    ap.add_argument("--nd6-loop", action="store_true",
                    help="only the harmonic 6-D box in the ur5 controller and closed loop")
    ap.add_argument("--field-in", default=None, help="--nd6-loop: a pickled field to reuse")
    ap.add_argument("--field-out", default=None, help="--nd6-loop: pickle the field here")
    ap.add_argument("--seams", nargs="+", default=None, metavar="PKL",
                    help="only the issue #4 seam / Gamma_delta checks of pickled N-D fields")
    args = ap.parse_args(argv)
    if args.seams:
        _seams(args.seams)
        return 0
    if args.nd6_loop:
        _nd6_loop(args.field_in, args.field_out)
        return 0
    if args.nd_sample:
        _nd_sample(2000)
        return 0
    if args.exact is not None:
        _nd_exact(args.exact or [5])
        return 0
    if args.nd is not None:
        _nd_table(args.nd or [5])
        return 0
    n = 20 if args.quick else 2000
    print(f"machine: {platform.machine()} {platform.processor() or ''} "
          f"python {platform.python_version()}\n")
    from vpf_sym.control import _spatial
    from vpf_sym.control.bands import FIELD_CACHE

    saved = {k: getattr(_spatial, k) for k in QUICK_BEM}
    before = set(FIELD_CACHE)
    if args.quick:
        for k, v in QUICK_BEM.items():
            setattr(_spatial, k, v)
    try:
        _tables(args.quick, n)
        if not args.quick:
            _nd_sample(n)
    finally:
        for k, v in saved.items():
            setattr(_spatial, k, v)
        if args.quick:  # fields built at the coarse resolution must not be reused later
            for key in set(FIELD_CACHE) - before:
                del FIELD_CACHE[key]
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
