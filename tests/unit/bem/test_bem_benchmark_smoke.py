"""Smoke run of benchmarks/bench_bem.py at its smallest sizes (no timing assertions, no peers)."""

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parents[3] / "benchmarks" / "bench_bem.py"


def test_benchmark_quick_run(capsys):
    spec = importlib.util.spec_from_file_location("bench_bem", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--quick", "--no-peers"]) == 0
    out = capsys.readouterr().out
    for title in ("3-D shell", "2-D annulus", "Evaluation of V and grad V", "N-D shells"):
        assert title in out
    rows = [line for line in out.splitlines() if line.startswith("| vpf_sym |")]
    assert len(rows) == 3  # one 3-D size, two 2-D sizes
    errors = [float(line.rstrip(" |").split("|")[-1]) for line in rows]
    assert max(errors) < 0.05  # the smallest meshes still solve the problems
