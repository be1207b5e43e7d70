"""Figures are built without pyplot (no global figure state) and write valid PNGs."""

from __future__ import annotations

import sys

import numpy as np

from vpf_sym.plots import field_figure, path_figure, save_figure
from vpf_sym.scenario import Scenario
from vpf_sym.sim.field_slice import FieldSlice
from vpf_sym.sim.plane import slice_plane
from vpf_sym.sim.result import Metrics, SimResult, Trajectory

SCENE = Scenario.from_dict({
    "name": "fig", "robot": "polar", "start": [0.785, 2.83], "target": [0.0, 2.0],
    "obstacles": [{"shape": "box", "lower": [0.6, 0.8], "upper": [3.0, 1.2], "band": 0.3}],
})


def fake_result():
    t = np.linspace(0, 1, 30)
    x = np.stack([2.0 + 0.3 * np.sin(np.pi * t), 2.0 - 2.0 * t], axis=1)
    z = np.zeros((30, 2))
    traj = Trajectory(t=t, q=z, dq=z, u=z, x=x, gripper=np.c_[x, np.zeros(30)],
                      clearance=np.zeros((30, 1)), error=np.linspace(2, 0, 30))
    m = Metrics(reached=True, final_error=0.0, time_to_target=1.0, min_clearance=(0.1,),
                obstacle_names=("slab",), penetrated=False, stalled=False, peak_effort=1.0,
                final_speed=0.0, t_end=1.0, n_rhs=1, n_steps=1)
    return SimResult(scenario=SCENE, seed=0, q0=np.zeros(2), x_target=np.array([2.0, 0.0]),
                     metrics=m, trajectory=traj, status="completed", message="")


def test_path_figure_writes_png_without_pyplot(tmp_path):
    had_pyplot = "matplotlib.pyplot" in sys.modules
    out = save_figure(path_figure([fake_result()]), tmp_path / "p.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if not had_pyplot:
        assert "matplotlib.pyplot" not in sys.modules


def test_field_figure_masks_nan_and_writes_png(tmp_path):
    s = np.linspace(0, 4, 21)
    t = np.linspace(-0.5, 2.5, 17)
    S, T = np.meshgrid(s, t)
    vec = np.stack([np.ones_like(S), np.zeros_like(S)], axis=-1)
    vec[(S > 0.6) & (S < 3) & (T > 0.8) & (T < 1.2)] = np.nan  # inside the obstacle
    v1n = np.where(np.abs(T - 1.0) < 0.5, 1.0 - np.abs(T - 1.0), np.nan)
    fs = FieldSlice(scenario=SCENE, plane=slice_plane([2.0, 2.0], [2.0, 0.0]), s=s, t=t,
                    v1n=v1n, steer=vec, total=vec, total_label="u", start=np.array([2.0, 2.0]),
                    target=np.array([2.0, 0.0]))
    out = save_figure(field_figure(fs), tmp_path / "f.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
