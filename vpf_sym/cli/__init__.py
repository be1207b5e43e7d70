"""The ``vpf`` command: a thin shell over the library.

Each subcommand lives in its own module ``vpf_sym/cli/<name>.py`` exposing
``add_parser(subparsers)`` (which sets ``run`` on its parser via ``set_defaults``) and a
``run(args) -> int``. Heavy imports happen inside ``run``. Exit codes: 0 success, 1 a check
failed, 2 bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from vpf_sym._version import __version__

# Subcommand modules, in the order ``vpf --help`` lists them.
COMMAND_MODULES = ("robots", "simulate", "plot_field", "paper", "verify_conditions", "export",
                   "cache")


def get_argument_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="vpf",
        description="Vector potential field navigation for robot manipulators.",
    )
    parser.add_argument("--version", action="version", version=f"vpf_sym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"vpf_sym.cli.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"vpf_sym.cli.{name}":
                continue  # command not built yet
            raise
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``vpf`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    from vpf_sym.exceptions import VpfError

    parser = get_argument_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed one usage line
        return int(e.code) if e.code is not None else 0
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args))
    except VpfError as e:
        print(f"vpf: error: {e}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as e:
        print(f"vpf: error: {e.strerror}: '{e.filename}'", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vpf: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
