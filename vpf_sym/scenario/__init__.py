"""Scenario schema, strict TOML loading and built-in scenarios.

>>> from vpf_sym.scenario import load_scenario
>>> s = load_scenario("paper-fig7")        # or a path to a .toml file
>>> s.steering.mode, s.field_dim
"""

from vpf_sym.scenario.check import check_scenario
from vpf_sym.scenario.load import builtin_names, load_scenario
from vpf_sym.scenario.schema import PD, Certify, Obstacle, Scenario, Sim, Steering

__all__ = [
    "PD",
    "Certify",
    "Obstacle",
    "Scenario",
    "Sim",
    "Steering",
    "builtin_names",
    "check_scenario",
    "load_scenario",
]
