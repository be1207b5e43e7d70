"""vpf_sym: vector potential field navigation for robot manipulators.

Subpackages follow the method's pipeline:

- :mod:`vpf_sym.robots`   dynamics ``D, c, g`` from URDF (Pinocchio) and a CasADi symbolic twin;
- :mod:`vpf_sym.bem`      boundary-element Laplace solver in N dimensions;
- :mod:`vpf_sym.control`  PD, PPC, LAC, blind LAC, clamping and scalar-field baseline;
- :mod:`vpf_sym.sim`      closed-loop simulation and metrics;
- :mod:`vpf_sym.scenario` TOML scenario schema and built-in scenarios;
- :mod:`vpf_sym.certify`  symbolic conditions, interval branch-and-bound, certificates;
- :mod:`vpf_sym.cli`      the ``vpf`` command.

Nothing heavy is imported here: import the subpackage you need.
"""

from vpf_sym._version import __version__
from vpf_sym.exceptions import VpfError

__all__ = ["VpfError", "__version__"]
