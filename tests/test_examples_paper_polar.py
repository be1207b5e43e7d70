"""examples/paper_polar.py: a short run of its computation, and its figure."""

from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper_polar.py"
SHORT = 12.0  # [s]: the free path reaches the slab at t ~ 5.5 s (Fig. 5), the others the band


def load_example():
    spec = importlib.util.spec_from_file_location("paper_polar_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_short_run_outcome_and_figure(tmp_path, capsys):
    example = load_example()
    results = example.compute(duration=SHORT)
    assert set(results) == {"paper-fig5", "paper-fig6", "paper-fig7"}
    assert all(r.metrics.t_end == SHORT for r in results.values())
    assert results["paper-fig5"].metrics.penetrated  # free space: crosses the slab
    for name in ("paper-fig6", "paper-fig7"):
        assert not results[name].metrics.penetrated, name
        assert results[name].metrics.min_clearance[0] > 0, name
    out = tmp_path / "polar.png"
    example.visualize(results, str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "paper-fig7: mode vpf" in capsys.readouterr().out
