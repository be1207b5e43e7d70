"""The paper's polar-arm experiment (Sec. VI): free path, SPF stall, VPF success.

Run ``python examples/paper_polar.py [OUT.png]``. :func:`compute` simulates the built-in
scenarios ``paper-fig5`` (free), ``paper-fig6`` (SPF) and ``paper-fig7`` (VPF); :func:`visualize`
draws the three gripper paths around the slab in one figure.
"""

from __future__ import annotations

import dataclasses
import sys

from vpf_sym.scenario import load_scenario
from vpf_sym.sim import SimResult, simulate

NAMES = ("paper-fig5", "paper-fig6", "paper-fig7")


def compute(duration: float | None = None) -> dict[str, SimResult]:
    """Simulate the three scenarios; ``duration`` [s] overrides ``[sim] duration`` (shorter
    runs for tests). Returns ``{name: SimResult}``."""
    out = {}
    for name in NAMES:
        scenario = load_scenario(name)
        if duration is not None:
            sim = dataclasses.replace(scenario.sim, duration=duration)
            scenario = dataclasses.replace(scenario, sim=sim)
        out[name] = simulate(scenario)
    return out


def visualize(results: dict[str, SimResult], path: str = "paper_polar.png") -> None:
    """Plot the paths of :func:`compute`'s results into ``path`` and print their metrics."""
    from vpf_sym.plots import path_figure, save_figure

    for name, res in results.items():
        m = res.metrics
        print(f"{name}: mode {res.scenario.steering.mode}, final error {m.final_error:.3g} m, "
              f"min clearance {m.min_clearance_overall:.3g} m, reached {m.reached}, "
              f"stalled {m.stalled}")
    labels = [f"{r.scenario.steering.mode} ({n})" for n, r in results.items()]
    fig = path_figure(list(results.values()), labels,
                      title="Polar arm around the slab: free, SPF, VPF")
    save_figure(fig, path)
    print(f"wrote {path}")


if __name__ == "__main__":
    visualize(compute(), *(sys.argv[1:2]))
