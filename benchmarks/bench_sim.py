"""Wall time of the built-in scenarios: controller build (fields, gains, partition) and the
closed-loop simulation, per right-hand side evaluation. Run by hand:

    python benchmarks/bench_sim.py [NAME ...]

Prints a Markdown table naming the machine. Each scenario runs in this process after
``vpf_sym.control.clear_cache()``, so the build column includes the boundary-element solves.
"""

from __future__ import annotations

import os
import platform
import sys
import time


def main(names: list[str]) -> None:
    from vpf_sym.control import build_controller, clear_cache
    from vpf_sym.scenario import builtin_names, load_scenario
    from vpf_sym.scenario.check import check_scenario
    from vpf_sym.sim import simulate

    names = names or builtin_names()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}\n")
    print("| scenario | mode | build [s] | simulate [s] | rhs calls | us / rhs | final error "
          "| min clearance | reached |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in names:
        clear_cache()
        scenario = load_scenario(name, check=False)
        robot = check_scenario(scenario)
        t0 = time.perf_counter()
        ctrl = build_controller(scenario, robot)
        t1 = time.perf_counter()
        res = simulate(scenario, robot=robot, controller=ctrl)
        t2 = time.perf_counter()
        m = res.metrics
        clear = m.min_clearance_overall
        print(f"| {name} | {scenario.steering.mode} | {t1 - t0:.2f} | {t2 - t1:.2f} | {m.n_rhs} "
              f"| {1e6 * (t2 - t1) / max(m.n_rhs, 1):.0f} | {m.final_error:.3g} | "
              f"{'-' if clear is None else f'{clear:.3g}'} | {m.reached} |")


if __name__ == "__main__":
    main(sys.argv[1:])
