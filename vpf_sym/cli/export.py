"""``vpf export SCENARIO --out DIR``: C code of the scenario's controller ``u(q, dq)``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(subparsers) -> None:
    """Register ``export``."""
    p = subparsers.add_parser(
        "export",
        help="generate C code of a scenario's controller u(q, dq) (CasADi)",
        description="Generate library C code (vpf_controller.c/.h, no main) of the controller "
        "u(q, dq) of SCENARIO, with controller.json and README.md stating the scenario, the "
        "gains and the C signature. SCENARIO is a .toml file or a built-in name. Harmonic "
        "N >= 5 table fields are written as the data file vpf_controller_tables.bin, loaded "
        "by vpf_init(path) in the C code.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file or built-in name")
    p.add_argument("--out", metavar="DIR", type=Path, required=True, help="output folder")
    p.add_argument("--gains", choices=("default", "certified"), default="default",
                   help="default: the scenario's gains; certified: the gains of "
                   "vpf_sym.certify.certify(scenario) (slow)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Build the controller, generate its C code; print the files written. Returns 0."""
    from vpf_sym.control.symbolic import export_controller
    from vpf_sym.exceptions import InputError

    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out '{args.out}' is a file: give a folder")
    gains = None
    if args.gains == "certified":
        try:
            from vpf_sym.certify import certify

            ready = callable(certify)
        except ImportError:
            ready = False
        if not ready:
            print("vpf: error: --gains certified needs vpf_sym.certify.certify, which is not "
                  "available: use --gains default", file=sys.stderr)
            return 2
        gains = "certified"
    path = export_controller(args.scenario, args.out, gains=gains)
    meta = json.loads((path.parent / "controller.json").read_text())
    for name in [*meta["files"], "controller.json", "README.md"]:
        print(f"wrote {path.parent / name}")
    if meta.get("tables"):
        print(f"the N-D field tables are in {meta['tables']['file']}: call "
              "vpf_init(path) once before vpf_u (README.md)")
    return 0
