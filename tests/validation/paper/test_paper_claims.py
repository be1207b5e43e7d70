"""The paper's claims (Sec. VI, Figs 5-8) and the 6-D joint-space case, on the built-in
scenarios, simulated once per module; plus determinism and the ``vpf paper`` outputs.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from vpf_sym.cli import main
from vpf_sym.scenario import load_scenario
from vpf_sym.sim import simulate
from vpf_sym.sim.batch import run_paper

STALL_ERROR = 0.5  # issue 4: an SPF stall leaves the gripper more than 0.5 m from the target
REACH_ERROR = 0.05  # issue 4: the VPF ends within 0.05 m of the target
SLAB = ((0.6, 3.0), (0.8, 1.2))  # Sec. VI: 0.6 <= x <= 3, 0.8 <= y <= 1.2


@pytest.fixture(scope="module")
def paper():
    return run_paper()


@pytest.fixture(scope="module")
def ur5():
    base = load_scenario("ur5-ball")
    out = {}
    for mode in ("spf", "vpf"):
        s = dataclasses.replace(base, steering=dataclasses.replace(base.steering, mode=mode))
        out[mode] = simulate(s)
    return out


def test_fig5_free_path_crosses_the_slab(paper):
    res = paper["paper-fig5"]
    x = res.trajectory.x
    inside = ((x[:, 0] > SLAB[0][0]) & (x[:, 0] < SLAB[0][1]) & (x[:, 1] > SLAB[1][0])
              & (x[:, 1] < SLAB[1][1]))
    assert inside.sum() >= 5, "the free path must pass through the slab's region"
    assert res.metrics.penetrated and res.metrics.min_clearance[0] < -0.1
    assert res.metrics.reached  # in free space the PD reaches the target


def test_fig6_spf_stalls_without_penetrating(paper):
    m = paper["paper-fig6"].metrics
    assert not m.penetrated and m.min_clearance[0] > 0
    assert m.stalled and not m.reached
    assert m.final_error > STALL_ERROR, m.final_error


def test_fig7_vpf_reaches_without_penetrating(paper):
    res = paper["paper-fig7"]
    m = res.metrics
    assert not m.penetrated and m.min_clearance[0] > 0
    assert m.final_error < REACH_ERROR and m.reached
    assert m.time_to_target is not None and m.time_to_target < res.scenario.sim.duration


def test_fig8_blind_lac_several_obstacles(paper):
    res = paper["paper-fig8"]
    m = res.metrics
    assert len(res.scenario.obstacles) >= 3 and res.scenario.steering.mode == "blind"
    assert not m.penetrated and min(m.min_clearance) > 0
    assert m.reached and m.final_error < REACH_ERROR


def test_ur5_joint_space_spf_stalls_vpf_reaches(ur5):
    spf, vpf = ur5["spf"].metrics, ur5["vpf"].metrics
    assert ur5["vpf"].scenario.field_dim == 6
    assert not spf.penetrated and not vpf.penetrated
    assert spf.stalled and spf.final_error > STALL_ERROR, spf
    assert vpf.reached and vpf.final_error < REACH_ERROR, vpf


def test_simulation_is_deterministic_in_process_and_in_a_worker(paper):
    ref = paper["paper-fig7"]
    again = simulate(ref.scenario, ref.seed)
    assert again.equals(ref)
    # a fresh interpreter ("spawn"): no field cache inherited, the worker rebuilds everything
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=spawn) as pool:
        remote = pool.submit(simulate, ref.scenario, ref.seed).result()
    assert remote.equals(ref)
    assert pickle.loads(pickle.dumps(ref)).equals(ref)
    assert pickle.loads(pickle.dumps(ref.scenario)) == ref.scenario


def test_vpf_paper_writes_figures_and_metrics(paper, tmp_path, monkeypatch, capsys):
    import vpf_sym.sim.batch as batch

    monkeypatch.setattr(batch, "run_paper", lambda jobs=1: paper)  # reuse the simulations
    assert main(["paper", "--out", str(tmp_path / "out")]) == 0
    out = tmp_path / "out"
    for name in ("fig5", "fig6", "fig7", "fig8", "fig6-vs-fig7"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"paper-fig5", "paper-fig6", "paper-fig7", "paper-fig8"}
    assert metrics["paper-fig7"]["reached"] and metrics["paper-fig6"]["stalled"]
    np.testing.assert_allclose(metrics["paper-fig7"]["final_error"],
                               paper["paper-fig7"].metrics.final_error, rtol=1e-15)
    assert "wrote" in capsys.readouterr().out
