"""Benchmark of vpf_sym.certify; prints Markdown tables (run by hand, not a timed test).

Run: ``python benchmarks/bench_certify.py [--quick] [--no-ur5]``.

1. Interval evaluation throughput: boxes per second of the centred form of a 3-link arm's
   Coriolis term (natural extension + Jacobian), batch of 4096 boxes.
2. ``certify`` of the paper scenario (polar arm, slab; target <= 30 s): time, boxes explored,
   final gap between the rigorous bound and the best value found (target <= 10 %).
3. The ``ur5`` joint-space scenario ur5-ball (target <= 10 min): same columns, with a time
   limit per bound (``--ur5-time``, default 200 s; ``inf m`` stops on its gap first). Its
   ``D^-1`` terms use the residual forms of ``quadform.py`` (enclosed in affine arithmetic,
   ``_affine.py``, with the errors of the trigonometric arguments lifted to noise symbols),
   ``sup (-phi_n)`` the closed form over the velocity ball of ``velocity_sup.py``, and the
   coupling the half spread of ``D^-1`` (``normform.py``, vertex bounds of ``_vertex.py``).
4. Tightness of that ``sup (-phi_n)`` enclosure on boxes of half-width ``h`` around the
   worst state IPOPT finds (``--tightness``): the rigorous upper bound over the box, the
   largest of 4000 sampled values in it, and the excess; it shows where branch-and-bound
   spends its boxes (the excess must shrink like ``h^2``).

The machine is shared: the load average is printed with the table (timings scale with it).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import casadi as ca
import numpy as np

from vpf_sym.certify import certify
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import IntervalFunction


def _machine() -> str:
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, " \
           f"Python {platform.python_version()}, numpy {np.__version__}, casadi {ca.__version__}"


def throughput(n_boxes: int = 4096, repeat: int = 5) -> float:
    """Boxes/s of IntervalFunction.enclose (centred form) on a trig-heavy 6-input function."""
    q, dq = ca.SX.sym("q", 3), ca.SX.sym("dq", 3)
    angle, base, D = 0, ca.SX.zeros(2), ca.SX.zeros(3, 3)
    for i, (li, mi) in enumerate(zip((1.0, 0.8, 0.6), (2.0, 1.5, 1.0), strict=True)):
        angle = angle + q[i]
        e = ca.vertcat(ca.cos(angle), ca.sin(angle))
        Jv = ca.jacobian(base + 0.5 * li * e, q)
        D = D + mi * (Jv.T @ Jv)
        base = base + li * e
    c = ca.jtimes(D @ dq, q, dq) - 0.5 * ca.gradient(dq.T @ D @ dq, q)
    F = IntervalFunction(ca.Function("c1", [ca.vertcat(q, dq)], [c[0]]))
    rng = np.random.default_rng(0)
    mid = rng.uniform(-2, 2, (n_boxes, 6))
    box = Interval(mid - 0.01, mid + 0.01)
    F.enclose(box, with_jacobian=True)
    t0 = time.perf_counter()
    for _ in range(repeat):
        F.enclose(box, with_jacobian=True)
    return repeat * n_boxes / (time.perf_counter() - t0)


def bench_scenario(name: str, max_time: float, rel_gap: float, sim: bool):
    t0 = time.perf_counter()
    cert = certify(name, rel_gap=rel_gap, max_time=max_time, simulate_check=sim,
                   use_cache=False, progress=False)
    wall = time.perf_counter() - t0
    rows = []
    for obs, bounds in cert.bounds.items():
        for b in bounds.values():
            rows.append((name, obs, b.quantity, b.rigorous, b.optimized, b.gap, b.boxes, b.time,
                         b.converged))
    return cert, wall, rows


def phi_tightness(half_widths=(0.2, 0.1, 0.05, 0.025, 0.0125)):
    """Markdown rows: the ``sup (-phi_n)`` enclosure of ur5-ball on boxes around its worst
    state (module docstring, item 4)."""
    from vpf_sym.certify.conditions import build_conditions
    from vpf_sym.certify.estimate import optimize_sup
    from vpf_sym.scenario import load_scenario
    from vpf_sym.scenario.check import load_robot

    sc = load_scenario("ur5-ball")
    oc = build_conditions(sc, load_robot(sc), sc.obstacles[0], sc.certify.max_speed)
    f = oc.cells[0].neg_phi.velocity_sup
    lo, hi = oc.cells[0].roots(oc.delta_d)
    runs = [(optimize_sup(f.function, lo[j], hi[j], n_starts=2, seed=j), j)
            for j in range(lo.shape[0])]
    opt, k = max(runs, key=lambda r: r[0].value)
    x = opt.point
    rng = np.random.default_rng(0)
    rows = []
    for h in half_widths:
        blo, bhi = np.clip(x - h, lo[k], hi[k]), np.clip(x + h, lo[k], hi[k])
        blo[0], bhi[0] = max(0.0, x[0] - h * oc.delta_d), min(oc.delta_d, x[0] + h * oc.delta_d)
        t0 = time.perf_counter()
        up = float(f.enclose(Interval(blo[None], bhi[None])).hi[0, 0])
        dt = time.perf_counter() - t0
        sampled = float(f.evaluate(blo + (bhi - blo) * rng.random((4000, blo.size))).max())
        rows.append(f"| {h:g} | {up:.6g} | {sampled:.6g} | {(up - sampled) / up:.2%} "
                    f"| {dt * 1e3:.0f} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="rel gap 0.3, 10 s per bound")
    ap.add_argument("--no-ur5", action="store_true", help="skip the ur5 scenario")
    ap.add_argument("--no-paper", action="store_true", help="skip the paper scenario")
    ap.add_argument("--ur5-time", type=float, default=200.0,
                    help="time limit of each ur5 branch-and-bound [s]")
    ap.add_argument("--tightness", action="store_true",
                    help="only the ur5 sup(-phi_n) enclosure tightness table (item 4)")
    args = ap.parse_args()
    print(f"machine: {_machine()}; load average {os.getloadavg()[0]:.1f}\n")
    if args.tightness:
        print("| half-width h | rigorous bound over the box | sampled max | excess "
              "| enclosure time [ms] |")
        print("|---|---|---|---|---|")
        print("\n".join(phi_tightness()))
        return
    rate = throughput()
    print(f"| interval throughput (centred form + Jacobian, 6 inputs) | {rate:.0f} boxes/s |")
    print("|---|---|\n")
    cases = [] if args.no_paper else [
        ("paper-fig7", 10.0 if args.quick else 60.0, 0.3 if args.quick else 0.1, True)]
    if not args.no_ur5:
        cases.append(("ur5-ball", 10.0 if args.quick else args.ur5_time,
                      0.3 if args.quick else 0.1, True))
    print("| scenario | obstacle | quantity | rigorous | IPOPT | gap | boxes | time [s] "
          "| converged |")
    print("|---|---|---|---|---|---|---|---|---|")
    summary = []
    for name, max_time, gap, sim in cases:
        try:
            cert, wall, rows = bench_scenario(name, max_time, gap, sim)
        except Exception as e:  # noqa: BLE001 - a benchmark reports, it does not stop
            summary.append(f"| {name} | failed: {e} | | |")
            continue
        for r in rows:
            print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.6g} | {r[4]:.6g} | {r[5]:.1%} | {r[6]} "
                  f"| {r[7]:.1f} | {'yes' if r[8] else 'no'} |")
        # the gaps of issue 5's bounds: sup (-phi_n)_+, inf m, the coupling (except where it
        # vanishes, a point mass: it stops on an absolute gap there, not a relative one); the
        # N-D BLAC/[GT] infima are certified by their sign, not by a gap
        gaps = [r[5] for r in rows if r[2].startswith(("sup (-phi_n)", "inf m"))
                or (r[2].startswith("sup norm") and abs(r[4]) > 1e-9)]
        check = cert.speed_check or {}
        seen = max(check.get("max_speed_seen", {"": float("nan")}).values())
        summary.append(f"| {name} | {wall:.1f} | {'PASS' if cert.passed else 'FAIL'} | "
                       f"{max(gaps):.1%} | {seen:.3g} | {os.getloadavg()[0]:.1f} |")
    print("\n| scenario | certify wall time [s] | result | worst gap (phi, m, coupling) "
          "| max speed in band (sim) | load |")
    print("|---|---|---|---|---|---|")
    print("\n".join(summary))


if __name__ == "__main__":
    main()
