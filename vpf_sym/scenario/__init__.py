"""Scenario schema, strict TOML loading and built-in scenarios."""

from vpf_sym.scenario.schema import PD, Certify, Obstacle, Scenario, Sim, Steering

__all__ = ["PD", "Certify", "Obstacle", "Scenario", "Sim", "Steering"]
