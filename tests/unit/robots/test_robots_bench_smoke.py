"""Smoke run of benchmarks/bench_dynamics.py so it cannot rot (no timing assertions).

The compiled variant (d) is not built here (tests compile nothing); its C generation is run.
"""

import importlib.util
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[3] / "benchmarks" / "bench_dynamics.py"
# The benchmark checks every method against Pinocchio; rounding differences only.
REL_TOL = 1e-10


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_dynamics", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_benchmark_runs_and_agrees_with_pinocchio(bench):
    rows = bench.run(robots=("ur5", "polar"), n=3, repeats=1, compiled=False)
    methods = {r["method"][:3] for r in rows}
    assert {"(a)", "(b)", "(c)"} <= methods
    assert all(r["err"] <= REL_TOL for r in rows), rows
    table = bench.markdown(rows, 3)
    assert table.count("\n| ur5") == 4 and "machine:" in table


def test_benchmark_generates_c_code(bench, tmp_path):
    from vpf_sym.robots import load

    sym = load("polar").symbolic()
    source = bench.generate_c({"D": sym.D, "c": sym.c}, tmp_path, "polar_dyn")
    text = source.read_text()
    assert "int D(" in text and "int c(" in text


def test_benchmark_command_line_prints_a_table(bench, capsys):
    assert bench.main(["--robots", "polar", "--n", "2", "--repeats", "1", "--no-compile"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Time per state") and "| polar (nq=2) | (c) SX Function.map(2)" in out
