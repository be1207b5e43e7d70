"""``vpf paper --out DIR``: the paper's Figures 5-8 (PNG) and their metrics (JSON)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_parser(subparsers) -> None:
    """Register ``paper``."""
    p = subparsers.add_parser(
        "paper",
        help="reproduce the paper's Figures 5-8 (PNGs) and write metrics.json",
        description="Simulate the built-in scenarios paper-fig5 .. paper-fig8 and write "
        "fig5.png .. fig8.png, fig6-vs-fig7.png and metrics.json into DIR.",
    )
    p.add_argument("--out", metavar="DIR", type=Path, required=True, help="output folder")
    p.add_argument("--jobs", type=int, default=1, help="parallel processes (default 1)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Simulate, plot, write; print one line per figure. Returns 0."""
    from vpf_sym.exceptions import InputError
    from vpf_sym.sim.batch import run_paper

    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out '{args.out}' exists and is not a folder")
    if args.jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {args.jobs}")
    results = run_paper(jobs=args.jobs)
    args.out.mkdir(parents=True, exist_ok=True)
    for path in write_paper_outputs(results, args.out):
        print(f"wrote {path}")
    return 0


PAPER_TITLES = {
    "paper-fig5": "Fig. 5: robot path in free space",
    "paper-fig6": "Fig. 6: scalar potential (SPF, LAC = 0)",
    "paper-fig7": "Fig. 7: vector potential (VPF)",
    "paper-fig8": "Fig. 8: several obstacles, blind LAC",
}


def write_paper_outputs(results: dict, out: Path) -> list[Path]:
    """Write the figures and ``metrics.json`` of ``{name: SimResult}`` into ``out``."""
    from vpf_sym.plots import comparison_figure, path_figure, save_figure
    from vpf_sym.plots.figures import outcome

    written = []
    for name, res in results.items():
        title = f"{PAPER_TITLES.get(name, name)}\n{outcome(res.metrics, res.scenario)}"
        written.append(save_figure(path_figure([res], title=title),
                                   out / f"{name.removeprefix('paper-')}.png"))
    if "paper-fig6" in results and "paper-fig7" in results:
        pair = [results["paper-fig6"], results["paper-fig7"]]
        titles = [f"{PAPER_TITLES[r.scenario.name]}\n{outcome(r.metrics, r.scenario)}"
                  for r in pair]
        written.append(save_figure(comparison_figure(pair, titles), out / "fig6-vs-fig7.png"))
    metrics = {name: res.to_dict() for name, res in results.items()}
    path = out / "metrics.json"
    path.write_text(json.dumps(metrics, indent=2) + "\n")
    written.append(path)
    return written
