"""Closed-loop simulation: ``simulate(scenario, seed) -> SimResult`` (pure, picklable)."""

from vpf_sym.sim.batch import run_many, run_paper
from vpf_sym.sim.engine import simulate
from vpf_sym.sim.result import Metrics, SimResult, Trajectory

__all__ = ["Metrics", "SimResult", "Trajectory", "run_many", "run_paper", "simulate"]
