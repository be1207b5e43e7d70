"""Several simulations at once, in this process or in a process pool (``simulate`` is pure)."""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

from vpf_sym.scenario.schema import Scenario
from vpf_sym.sim.engine import simulate
from vpf_sym.sim.result import SimResult

__all__ = ["PAPER_SCENARIOS", "run_many", "run_paper"]

PAPER_SCENARIOS = ("paper-fig5", "paper-fig6", "paper-fig7", "paper-fig8")


def _one(args: tuple[Scenario, int]) -> SimResult:
    scenario, seed = args
    return simulate(scenario, seed)


def run_many(scenarios: Sequence[Scenario], seeds: Sequence[int] | None = None, *,
             jobs: int = 1) -> list[SimResult]:
    """``[simulate(s, seed) for s, seed in zip(scenarios, seeds)]``, on ``jobs`` processes.

    Results are identical whatever ``jobs`` is (each simulation is a pure function).
    """
    seeds = [0] * len(scenarios) if seeds is None else list(seeds)
    work = list(zip(scenarios, seeds, strict=True))
    if jobs <= 1 or len(work) <= 1:
        return [_one(w) for w in work]
    with ProcessPoolExecutor(max_workers=min(jobs, len(work))) as pool:
        return list(pool.map(_one, work))


def run_paper(names: Sequence[str] = PAPER_SCENARIOS, *, jobs: int = 1) -> dict[str, SimResult]:
    """Simulate the paper's built-in scenarios (checked first); ``{name: SimResult}``."""
    from vpf_sym.scenario.load import load_scenario

    scenarios = [load_scenario(n) for n in names]
    return dict(zip(names, run_many(scenarios, jobs=jobs), strict=True))
