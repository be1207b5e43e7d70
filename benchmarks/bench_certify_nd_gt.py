"""Benchmark of the rigorous N-D [GT] check (``vpf_sym.certify._nd_gt``); prints a Markdown table.

Run: ``python benchmarks/bench_certify_nd_gt.py [--max-time S]`` (run by hand, not a timed test).

ur5-ball (a ball in ur5's 6-D joint space) with the certified gains of the session-2
certificate: the [GT] bound of :func:`vpf_sym.certify._nd_blac._bound` (region ``"off"``): the
sampled and IPOPT estimates, then the search in the polar chart about ``g``. Target: converged
(bound > 0) in <= ~90 s on an unloaded 2-core machine. A per-face table shows where the boxes go.
The machine is shared: the load average is printed with the table (timings scale with it).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import casadi as ca
import numpy as np

GAINS = {"alpha1": 6003.0, "c_qdot": 46.5, "alpha2": 13.1, "v_sat": 2.4, "d_c": 46.5,
         "alpha1_eps": 0.081}  # the certified ur5-ball gains (README, session 2)


def _machine() -> str:
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
            f"{platform.python_version()}, numpy {np.__version__}, casadi {ca.__version__}, "
            f"load {os.getloadavg()[0]:.1f}")


def _problem():
    from vpf_sym.certify import _nd_blac as nb
    from vpf_sym.certify import blac
    from vpf_sym.certify.conditions import build_conditions
    from vpf_sym.scenario import load_scenario
    from vpf_sym.scenario.check import load_robot

    sc = load_scenario("ur5-ball")
    robot = load_robot(sc)
    o = sc.obstacles[0]
    fld, _, _ = blac.lac_setup(sc, robot, o, GAINS)
    oc = build_conditions(sc, robot, o, 1.2)
    return nb.nd_rest_problem(sc, robot, oc, fld, GAINS)


def main(argv=None) -> int:
    from vpf_sym.certify import _nd_blac as nb
    from vpf_sym.certify import _nd_gt as gt

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-time", type=float, default=200.0, help="[s] limit of the search")
    ap.add_argument("--faces", action="store_true", help="also the per-face table")
    args = ap.parse_args(argv)
    prob = _problem()
    t0 = time.perf_counter()
    b = nb._bound(prob, "off", {"rel_gap": 0.1, "max_time": args.max_time, "progress": None})
    total = time.perf_counter() - t0
    print(f"machine: {_machine()}\n")
    print("| check | rigorous | IPOPT | sampled | converged | boxes | time [s] |")
    print("|---|---|---|---|---|---|---|")
    print(f"| [GT] ur5-ball | {b.rigorous:.4g} | {b.optimized:.4g} | {b.sampled:.4g} | "
          f"{'yes' if b.converged else 'no'} | {b.boxes} | {total:.1f} |")
    if args.faces:
        pp = prob.polar
        target = gt.GT_TARGET * min(b.optimized, b.sampled)
        print("\n| root box (face of v) | bound | boxes | time [s] |")
        print("|---|---|---|---|")
        for k in range(pp.lower.shape[0]):
            fa, fh, fP = (gt.IntervalFunction(f, continuous=True) for f in (pp.a, pp.h, pp.P))
            r = gt.gt_search(fa, fh, fP, None, pp.kernel, pp.lower[k:k + 1], pp.upper[k:k + 1],
                             pp.tau, 1.0, target, args.max_time, progress=False,
                             t_monotone=pp.t_monotone)
            print(f"| {k} | {r.bound:.4g} | {r.boxes} | {r.time:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
