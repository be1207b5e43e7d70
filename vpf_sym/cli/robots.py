"""``vpf robots list`` and ``vpf robots show NAME``: the built-in robots and their models."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``vpf robots {list,show}``."""
    p = subparsers.add_parser("robots", help="list the built-in robots or show one model")
    sub = p.add_subparsers(dest="robots_command", metavar="{list,show}", required=True)
    ls = sub.add_parser("list", help="built-in robots: name, degrees of freedom, URDF source")
    ls.add_argument("--json", action="store_true", help="print JSON instead of a table")
    show = sub.add_parser("show", help="joints, limits and D(q) at the neutral configuration")
    show.add_argument("name", help="built-in robot name or path to a .urdf file")
    show.add_argument("--json", action="store_true", help="print JSON instead of text")
    show.add_argument("--mass", type=float, default=None, help="point mass [kg] (polar only)")
    p.set_defaults(run=run)
    return p


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])


def _list(args: argparse.Namespace) -> int:
    from vpf_sym.robots import available_robots

    rows = available_robots()
    if args.json:
        print(json.dumps([r._asdict() for r in rows], indent=2))
    else:
        print(_table(["name", "dof", "source"], [[r.name, str(r.dof), r.source] for r in rows]))
    return 0


def describe(robot) -> dict[str, Any]:
    """JSON-ready description of a robot: joints, limits (null = none), D at neutral."""
    q0 = robot.neutral()
    joints = [
        {
            "name": name,
            "type": kind,
            "lower": _finite_or_none(robot.lower[i]),
            "upper": _finite_or_none(robot.upper[i]),
            "velocity_limit": _finite_or_none(robot.velocity_limit[i]),
            "effort_limit": _finite_or_none(robot.effort_limit[i]),
        }
        for i, (name, kind) in enumerate(zip(robot.joint_names, robot.joint_types, strict=True))
    ]
    return {
        "name": robot.name,
        "source": robot.source,
        "urdf": str(robot.urdf_path),
        "nq": robot.nq,
        "ee_frame": robot.ee_frame,
        "joints": joints,
        "neutral": q0.tolist(),
        "D_neutral": robot.D(q0).tolist(),
    }


def _show(args: argparse.Namespace) -> int:
    import numpy as np

    from vpf_sym.robots import load

    options = {} if args.mass is None else {"mass": args.mass}
    info = describe(load(args.name, **options))
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    fmt = lambda x: "-" if x is None else f"{x:.4g}"  # noqa: E731
    print(f"{info['name']}: {info['nq']} dof, end-effector frame '{info['ee_frame']}'")
    print(f"source: {info['source']}")
    rows = [
        [j["name"], j["type"], fmt(j["lower"]), fmt(j["upper"]),
         fmt(j["velocity_limit"]), fmt(j["effort_limit"])]
        for j in info["joints"]
    ]
    print(_table(["joint", "type", "lower", "upper", "velocity", "effort"], rows))
    print("(limits in rad or m, rad/s or m/s, N m or N; '-' = none)")
    print(f"D(q) at the neutral q = {np.array(info['neutral']).round(4).tolist()}:")
    print(np.array2string(np.array(info["D_neutral"]), precision=4, suppress_small=True))
    return 0


def run(args: argparse.Namespace) -> int:
    """Run ``vpf robots list|show``; return the exit code."""
    return _list(args) if args.robots_command == "list" else _show(args)
