"""``vpf simulate`` and ``vpf plot-field``: outputs, and bad input as one line with exit 2."""

from __future__ import annotations

import json
import math

import pytest

from vpf_sym.cli import main

GOOD = """
name = "cli-test"
robot = "polar"
start = [0.7853981633974483, 2.8284271247461903]
target = [0.0, 2.0]
[pd]
kp = 0.5
kd = 5.0
[steering]
mode = "{mode}"
[[obstacles]]
shape = "box"
lower = [0.6, 0.8]
upper = [3.0, 1.2]
band = {band}
[sim]
duration = {duration}
"""


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def good(mode="vpf", band=0.3, duration=100.0):
    return GOOD.format(mode=mode, band=band, duration=duration)


def run_bad(argv, capsys, *expected):
    code = main(argv)
    out = capsys.readouterr()
    err = out.err.strip()
    assert code == 2, (code, out.out, err)
    assert err.startswith("vpf: error:") and "\n" not in err and "Traceback" not in err, err
    for text in expected:
        assert text in err, err
    return err


def test_simulate_free_writes_json_and_plot(tmp_path, capsys):
    out_json, out_png = tmp_path / "m.json", tmp_path / "p.png"
    code = main(["simulate", "paper-fig5", "--json", str(out_json), "--plot", str(out_png),
                 "--trajectory"])
    printed = capsys.readouterr().out
    assert code == 0
    assert "final error" in printed and "min clearance [slab]" in printed
    data = json.loads(out_json.read_text())
    for key in ("reached", "penetrated", "stalled"):
        assert isinstance(data[key], bool), key
    for key in ("final_error", "time_to_target", "min_clearance", "peak_effort"):
        assert isinstance(data[key], float), key
    assert data["penetrated"] and data["min_clearance"] < 0  # the free path crosses the slab
    traj = data["trajectory"]
    assert len(traj["t"]) == len(traj["q"]) > 100 and len(traj["q"][0]) == 2
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_without_trajectory_flag_has_no_trajectory(tmp_path, capsys):
    out_json = tmp_path / "m.json"
    assert main(["simulate", write(tmp_path, good("free", duration=5.0)), "--json",
                 str(out_json)]) == 0
    assert "trajectory" not in json.loads(out_json.read_text())


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (good().replace('mode = "vpf"', 'mode = "vfp"'), "did you mean 'vpf'"),
        (good().replace('shape = "box"', 'shape = "sphere"'), "unknown value 'sphere'"),
        (good().replace("kd = 5.0", "kd = 5.0\nki = 1.0"), "[pd]: unknown key 'ki'"),
        (good(band=0.0), "'band' must be > 0, got 0"),
        (good(band=-0.1), "'band' must be > 0, got -0.1"),
        (good().replace("target = [0.0, 2.0]", "target = [0.0, 2.0, 1.0]"),
         "'target' must have 2 entries, got 3"),
        (good().replace("upper = [3.0, 1.2]", "upper = [3.0, 1.2, 1.0]"),
         "'upper' must have 2 entries, got 3"),
        (good().replace("start = [0.7853981633974483, 2.8284271247461903]",
                        "start = [0.1, 0.2, 0.3]\ntarget2 = 1"), "unknown key 'target2'"),
        ("robot = 'polar'\nstart = [0.0, = 1.0]\n", "malformed TOML"),
    ],
)
def test_simulate_bad_scenario_file_exits_2(tmp_path, capsys, text, expected):
    path = write(tmp_path, text)
    err = run_bad(["simulate", path], capsys, expected)
    assert path in err  # names the file


def test_simulate_wrong_length_vs_robot_exits_2(tmp_path, capsys):
    text = good().replace("start = [0.7853981633974483, 2.8284271247461903]",
                          "start = [0.1, 2.0, 0.3]").replace("target = [0.0, 2.0]",
                                                             "target = [0.0, 2.0, 0.0]")
    run_bad(["simulate", write(tmp_path, text)], capsys, "nq = 2")


def test_simulate_unknown_builtin_and_missing_file_exit_2(tmp_path, capsys):
    run_bad(["simulate", "paper-fig9"], capsys, "unknown scenario 'paper-fig9'", "paper-fig")
    run_bad(["simulate", str(tmp_path / "nope.toml")], capsys, "no such scenario file")
    run_bad(["simulate", "paper-fig5", "--json", str(tmp_path / "x.txt")], capsys,
            "must end in .json")
    run_bad(["simulate", "paper-fig5", "--plot", str(tmp_path / "no" / "x.png")], capsys,
            "does not exist")


# Geometry (MATH.md §3 non-interference): the field point of q(0) and q_d must lie outside
# every closed band, and bands must be pairwise disjoint.
def polar_q(x, y):
    return [math.atan2(y, x), math.hypot(x, y)]


def test_start_inside_obstacle_exits_2(tmp_path, capsys):
    q = polar_q(2.0, 1.0)  # inside the slab
    text = good().replace("start = [0.7853981633974483, 2.8284271247461903]", f"start = {q}")
    run_bad(["simulate", write(tmp_path, text)], capsys, "start")


def test_target_inside_band_exits_2(tmp_path, capsys):
    q = polar_q(2.0, 1.35)  # 0.15 above the slab, inside its 0.3 band
    text = good().replace("target = [0.0, 2.0]", f"target = {q}")
    run_bad(["simulate", write(tmp_path, text)], capsys, "target")


def test_intersecting_bands_exit_2_naming_both(tmp_path, capsys):
    text = good().replace("shape = \"box\"", "name = \"slab\"\nshape = \"box\"") + """
[[obstacles]]
name = "post"
shape = "ball"
center = [1.0, 1.6]
radius = 0.1
band = 0.3
"""
    run_bad(["simulate", write(tmp_path, text)], capsys, "slab", "post")


def test_plot_field_writes_png(tmp_path, capsys):
    out = tmp_path / "f.png"
    assert main(["plot-field", "paper-fig7", "--out", str(out), "--grid", "41"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out


def test_plot_field_bad_input_exits_2(tmp_path, capsys):
    run_bad(["plot-field", "paper-fig7", "--out", str(tmp_path / "f.jpg")], capsys, ".png")
    run_bad(["plot-field", "paper-fig7", "--out", str(tmp_path / "f.png"), "--grid", "2"],
            capsys, "--grid")
