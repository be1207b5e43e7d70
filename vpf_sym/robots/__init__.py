"""Robot dynamics ``D(q) ddq + c(q, dq) + g(q) = u`` from URDF: Pinocchio and a CasADi twin.

Example::

    from vpf_sym import robots
    robot = robots.load("polar", mass=2.0)     # or "ur5", "panda", "path/to/arm.urdf"
    robot.D([0.3, 1.5])                        # numeric (Pinocchio): diag(M r^2, M)
    robot.symbolic().D                         # CasADi SX Function q -> D

Importing this package loads Pinocchio and CasADi but builds nothing.
"""

from vpf_sym.robots.catalog import RobotInfo, available_robots
from vpf_sym.robots.loader import load
from vpf_sym.robots.robot import Robot
from vpf_sym.robots.sampling import random_states
from vpf_sym.robots.symbolic import SymbolicDynamics

__all__ = [
    "Robot",
    "RobotInfo",
    "SymbolicDynamics",
    "available_robots",
    "load",
    "random_states",
]
