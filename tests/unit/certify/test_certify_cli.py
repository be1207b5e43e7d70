"""``vpf verify-conditions``: exit codes 0 / 1 / 2 and one-line errors."""

from __future__ import annotations

import json

import pytest

from vpf_sym.cli import main
from vpf_sym.scenario import load_scenario

PAPER = "paper-fig7"
# quick settings: bounds stay rigorous, only looser (they stop earlier)
FAST = ["--no-sim", "--rel-gap", "0.3", "--max-time", "5"]


def _toml(tmp_path, extra: str, obstacle_extra: str = "", target=None) -> str:
    sc = load_scenario(PAPER)
    o = sc.obstacles[0]
    t = list(sc.target if target is None else target)
    text = f"""name = "case"
robot = "polar"
robot_options = {{ mass = 1.0 }}
space = "task"
start = {list(sc.start)}
target = {t}
[pd]
kp = 0.5
kd = 5.0
{extra}
[[obstacles]]
name = "slab"
shape = "box"
lower = {list(o.lower)}
upper = {list(o.upper)}
band = 0.3
{obstacle_extra}
"""
    path = tmp_path / "case.toml"
    path.write_text(text)
    return str(path)


def test_paper_scenario_passes_with_table_and_json(tmp_path, capsys):
    out = tmp_path / "cert.json"
    code = main(["verify-conditions", PAPER, *FAST, "--json", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "[8a]" in text and "[8b]" in text and "[11]" in text and "PASS" in text
    assert "[12F]" in text and "[11r]" in text and "[GT]" in text  # BLAC: force form, rest, Gamma_T
    data = json.loads(out.read_text())
    assert data["passed"] and set(data["gains"]["slab"]) >= {"alpha1", "c_qdot", "alpha2"}


def test_gains_below_the_bound_fail_with_exit_1(tmp_path, capsys):
    path = _toml(tmp_path, '[steering]\nmode = "vpf"\ngains = { alpha1 = 0.5, c_qdot = 20.0, '
                 "alpha2 = 2.0, v_sat = 5.0 }")
    code = main(["verify-conditions", path, *FAST])
    captured = capsys.readouterr()
    assert code == 1
    assert "FAIL slab: [8a]" in captured.err and "Traceback" not in captured.err


@pytest.mark.parametrize(
    "extra, obstacle_extra, target, match",
    [
        ("[certify]\nmax_speed = 0.0", "", None, "max_speed"),
        ("[certify]\nmax_speed = inf", "", None, "max_speed"),
        ("", "band = -0.1", None, "band"),
        ("", "", [0.9, 1.55], "target"),  # (1.0, 1.3): inside the band above the slab
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, extra, obstacle_extra, target, match):
    path = _toml(tmp_path, extra, obstacle_extra, target)
    if obstacle_extra:
        text = open(path).read().replace("band = 0.3\nband = -0.1", "band = -0.1")
        open(path, "w").write(text)
    code = main(["verify-conditions", path, *FAST])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and match in err, err
