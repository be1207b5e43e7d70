"""Time per evaluation of the control ``u(q, dq)`` (one obstacle).

Cases: the paper's polar arm with the slab (2-D task-space BEM field, mode vpf), and ur5 with a
ball in its 6-D joint space (exact radial field, mode vpf, projected-goal LAC). Points inside the
band (the expensive branch) and outside it. Prints a Markdown table.

Run: ``python benchmarks/bench_control.py`` (``--quick`` for a smoke run).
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few repetitions (smoke run)")
    args = ap.parse_args(argv)
    n = 20 if args.quick else 2000
    print(f"machine: {platform.machine()} {platform.processor() or ''} "
          f"python {platform.python_version()}\n")
    print("| case | in band [us] | outside band [us] |")
    print("|---|---|---|")
    for name, ctrl, q_in, q_out in _cases(args.quick):
        print(f"| {name} | {_time(ctrl, q_in, n):.1f} | {_time(ctrl, q_out, n):.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
