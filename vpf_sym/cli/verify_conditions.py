"""``vpf verify-conditions [SCENARIO]``: certify a scenario's gains and print the conditions.

Exit 0 when every condition passes (and the declared speed held in simulation), 1 when any
fails (the table says which and by how much) or the certificate is void, 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_SCENARIO = "paper-fig7"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "verify-conditions",
        help="certify the BPPC/BLAC gains of a scenario (rigorous interval bounds)",
        description="Bound the conditions of MATH.md [8a], [8b], [11], [12] (and the BLAC's "
        "force form [12F], rest-level check [11r], switch-off region [GT]) three ways "
        "(sampling, IPOPT, interval branch-and-bound) and check the gains.",
    )
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                   help=f"built-in name or .toml path (default: {DEFAULT_SCENARIO}, the polar "
                   "arm around the slab)")
    p.add_argument("--json", metavar="OUT", default=None, help="write the certificate as JSON")
    p.add_argument("--margin", type=float, default=None, help="relative gain margin")
    p.add_argument("--rel-gap", type=float, default=0.1,
                   help="relative gap at which branch-and-bound stops (default 0.1)")
    p.add_argument("--max-time", type=float, default=60.0,
                   help="time limit of each branch-and-bound [s] (default 60)")
    p.add_argument("--no-sim", action="store_true",
                   help="skip the simulation check of the declared speed bound")
    p.set_defaults(run=run)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _margin(c) -> str:
    """Relative margin, or the absolute one for sign conditions (required 0)."""
    return f"{c.margin:+.1%}" if c.required > 0 else f"{c.margin:+.3g} (abs)"


def run(args: argparse.Namespace) -> int:
    from vpf_sym.certify import certify
    from vpf_sym.exceptions import InputError
    from vpf_sym.scenario import load_scenario

    if not args.rel_gap > 0 or not args.max_time > 0:
        raise InputError("--rel-gap and --max-time must be > 0")
    scenario = load_scenario(args.scenario)
    cert = certify(scenario, margin=args.margin, rel_gap=args.rel_gap, max_time=args.max_time,
                   simulate_check=not args.no_sim, use_cache=False)
    out = sys.stdout
    print(f"scenario {cert.scenario}: margin {cert.margin:g}, {cert.time:.1f} s", file=out)
    print("\n| obstacle | quantity | sampled | IPOPT | rigorous | gap | converged | boxes |",
          file=out)
    print("|---|---|---|---|---|---|---|---|", file=out)
    for name, bs in cert.bounds.items():
        for b in bs.values():
            print(f"| {name} | {b.quantity} | {_fmt(b.sampled)} | {_fmt(b.optimized)} | "
                  f"{_fmt(b.rigorous)} | {b.gap:.1%} | {'yes' if b.converged else 'no'} | "
                  f"{b.boxes} |", file=out)
    print("\n| obstacle | condition | required | value | margin | result |", file=out)
    print("|---|---|---|---|---|---|", file=out)
    for c in cert.conditions:
        print(f"| {c.obstacle} | {c.name} | {_fmt(c.required)} | {_fmt(c.value)} | "
              f"{_margin(c)} | {'PASS' if c.passed else 'FAIL'} |", file=out)
    for name, d in cert.declared_speed.items():
        print(f"\ndeclared speed ({name}): v_bar = {_fmt(d['v_bar'])} ({d['source']})", file=out)
    if cert.speed_check is not None:
        seen = ", ".join(f"{k} {_fmt(v)}" for k, v in cert.speed_check["max_speed_seen"].items())
        state = "holds" if cert.speed_check["ok"] else "VIOLATED: certificate VOID"
        print(f"simulation: largest speed in the band {seen}: {state}", file=out)
    for note in cert.notes:
        print(f"note: {note}", file=out)
    gains = "; ".join(f"{o}: " + ", ".join(f"{k}={_fmt(v)}" for k, v in g.items())
                      for o, g in cert.gains.items())
    print(f"gains: {gains}", file=out)
    if args.json:
        Path(args.json).write_text(cert.to_json())
        print(f"certificate written to {args.json}", file=out)
    if cert.passed:
        print("all conditions PASS", file=out)
        return 0
    for c in cert.failures:
        print(f"FAIL {c.obstacle}: {c.name}: {_fmt(c.value)} vs required {_fmt(c.required)} "
              f"({_margin(c)})", file=sys.stderr)
    if cert.void:
        print("certificate VOID: the declared speed bound was exceeded in simulation",
              file=sys.stderr)
    return 1
