"""Smoke run of benchmarks/bench_control.py so the benchmark cannot rot."""

import importlib.util
from pathlib import Path

import pytest


@pytest.mark.slow
def test_bench_control_quick(capsys):
    path = Path(__file__).resolve().parents[3] / "benchmarks" / "bench_control.py"
    spec = importlib.util.spec_from_file_location("bench_control", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert out.count("| polar") == 1 and out.count("| ur5") == 3
    assert out.count("| box") == 1 and out.count("| ellipsoid") == 1
