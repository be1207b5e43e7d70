"""``vpf plot-field SCENARIO --out OUT.png``: equipotentials of V_1n, streamlines of u_l and u."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers) -> None:
    """Register ``plot-field``."""
    p = subparsers.add_parser(
        "plot-field",
        help="plot V_1n equipotentials and streamlines of u_l and u for a scenario",
        description="Plot the steering fields of a scenario at rest (dq = 0): equipotentials "
        "of V_1n with streamlines of u_l, and streamlines of the total control u. 2-D task "
        "spaces are drawn in their x-y plane; N-D fields on the plane through the start, the "
        "target and the first obstacle's centre (in-plane components).",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file or built-in name")
    p.add_argument("--out", metavar="OUT.png", type=Path, required=True, help="PNG to write")
    p.add_argument("--grid", type=int, default=81, help="grid points per side (default 81)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compute the field slice, plot it, write the PNG. Returns 0."""
    from vpf_sym.cli.simulate import _check_output
    from vpf_sym.exceptions import InputError
    from vpf_sym.plots import field_figure, save_figure
    from vpf_sym.scenario import load_scenario
    from vpf_sym.scenario.check import check_scenario
    from vpf_sym.sim.field_slice import field_slice

    _check_output(args.out, ".png")
    if not 5 <= args.grid <= 1000:
        raise InputError(f"--grid must be between 5 and 1000, got {args.grid}")
    scenario = load_scenario(args.scenario, check=False)
    robot = check_scenario(scenario, where=args.scenario)
    if not scenario.obstacles:
        raise InputError(f"scenario '{args.scenario}' has no obstacles: no field to plot")
    fs = field_slice(scenario, robot, n=args.grid)
    save_figure(field_figure(fs), args.out)
    print(f"wrote {args.out}")
    return 0
