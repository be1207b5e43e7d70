"""``vpf simulate SCENARIO``: run one closed-loop simulation and print its metrics."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers) -> None:
    """Register ``simulate``."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate a scenario (TOML file or built-in name) and print the metrics",
        description="Simulate a scenario and print the metrics table. SCENARIO is a .toml file "
        "or a built-in name (paper-fig5, paper-fig6, paper-fig7, paper-fig8, ur5-ball, ...).",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file or built-in name")
    p.add_argument("--seed", type=int, default=0, help="seed for [sim] start_noise (default 0)")
    p.add_argument("--json", metavar="OUT", type=Path, help="write the metrics as JSON")
    p.add_argument("--trajectory", action="store_true",
                   help="include the sampled trajectory in the JSON")
    p.add_argument("--plot", metavar="OUT.png", type=Path, help="save the path figure")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Load, check, simulate; print the table; write JSON / plot if asked. Returns 0."""
    from vpf_sym.scenario import load_scenario
    from vpf_sym.scenario.check import check_scenario
    from vpf_sym.sim import simulate

    _check_output(args.json, ".json")
    _check_output(args.plot, ".png")
    scenario = load_scenario(args.scenario, check=False)
    robot = check_scenario(scenario, where=args.scenario)
    result = simulate(scenario, args.seed, robot=robot)
    print(format_metrics(result))
    if args.json is not None:
        args.json.write_text(result.to_json(trajectory=args.trajectory) + "\n")
        print(f"wrote {args.json}")
    if args.plot is not None:
        from vpf_sym.plots import path_figure, save_figure

        save_figure(path_figure([result]), args.plot)
        print(f"wrote {args.plot}")
    return 0


def _check_output(path: Path | None, suffix: str) -> None:
    from vpf_sym.exceptions import InputError

    if path is None:
        return
    if path.suffix.lower() != suffix:
        raise InputError(f"output file '{path}' must end in {suffix}")
    if not path.parent.exists():
        raise InputError(f"output folder '{path.parent}' does not exist")


def format_metrics(result) -> str:
    """The metrics of a :class:`~vpf_sym.sim.SimResult` as an aligned two-column table."""
    m = result.metrics
    s = result.scenario

    def num(x, unit=""):
        return "-" if x is None else f"{x:.4g}{unit}"

    unit = " m" if s.space == "task" else ""
    rows = [
        ("scenario", s.name or "(unnamed)"),
        ("robot / space / mode", f"{s.robot} / {s.space} / {s.steering.mode}"),
        ("status", result.status),
        ("reached", f"{m.reached} (tolerance {s.sim.target_tolerance:g}{unit})"),
        ("final error", num(m.final_error, unit)),
        ("time to target", num(m.time_to_target, " s")),
        ("penetrated", str(m.penetrated)),
        ("stalled", str(m.stalled)),
    ]
    rows += [(f"min clearance [{n}]", num(c)) for n, c in
             zip(m.obstacle_names, m.min_clearance, strict=True)]
    rows += [
        ("peak |u|", num(m.peak_effort)),
        ("final speed |dq|", num(m.final_speed)),
        ("simulated time", num(m.t_end, " s")),
        ("rhs evaluations", str(m.n_rhs)),
        ("wall time", num(m.wall_time, " s")),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
