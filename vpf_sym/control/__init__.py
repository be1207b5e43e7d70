"""Navigation control ``u = u_g + sum_i u_l,i``: obstacles, band fields, PD, PPC, LAC, modes.

Daily names: :func:`build_controller`, :data:`MODES`, :class:`Controller`,
:class:`ObstacleSteering`, :class:`BandField`, :func:`check_scene`.
"""

from vpf_sym.control.bands import band_field, clear_cache
from vpf_sym.control.check import check_scene
from vpf_sym.control.controller import MODES, Controller, build_controller, register_mode
from vpf_sym.control.fields import BandField
from vpf_sym.control.obstacles import Ball, Box, Ellipsoid, Polygon, Region, region_from_obstacle
from vpf_sym.control.pd import PDController
from vpf_sym.control.steering import ObstacleSteering

__all__ = [
    "MODES",
    "Ball",
    "BandField",
    "Box",
    "Controller",
    "Ellipsoid",
    "ObstacleSteering",
    "PDController",
    "Polygon",
    "Region",
    "band_field",
    "build_controller",
    "check_scene",
    "clear_cache",
    "region_from_obstacle",
    "register_mode",
]
