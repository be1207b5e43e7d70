"""``vpf robots list|show``: output, --json, exit codes, one-line errors without traceback."""

import json

import numpy as np
import pytest

from vpf_sym.cli import main
from vpf_sym.robots import available_robots


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_prints_every_robot(capsys):
    code, out, err = _run(capsys, "robots", "list")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].split() == ["name", "dof", "source"]
    for info in available_robots():
        assert any(line.split()[:2] == [info.name, str(info.dof)] for line in lines), info.name


def test_list_json(capsys):
    code, out, _ = _run(capsys, "robots", "list", "--json")
    assert code == 0
    rows = json.loads(out)
    assert [r["name"] for r in rows] == [i.name for i in available_robots()]
    assert {"name", "dof", "source"} == set(rows[0])


def test_show_text(capsys):
    code, out, err = _run(capsys, "robots", "show", "kinova")
    assert code == 0 and err == ""
    assert "kinova: 6 dof" in out and "j2s6s200_joint_1  continuous" in out
    assert "D(q) at the neutral q" in out


@pytest.mark.parametrize("mass", [1.0, 3.0])
def test_show_json_polar_matches_closed_form(capsys, mass):
    code, out, _ = _run(capsys, "robots", "show", "polar", "--json", "--mass", str(mass))
    assert code == 0
    info = json.loads(out)
    assert [j["type"] for j in info["joints"]] == ["revolute", "prismatic"]
    r0 = info["neutral"][1]
    np.testing.assert_allclose(info["D_neutral"], np.diag([mass * r0**2, mass]), rtol=1e-15)


def test_show_json_writes_null_for_missing_limits(capsys):
    code, out, _ = _run(capsys, "robots", "show", "kinova", "--json")
    joint = json.loads(out)["joints"][0]  # continuous
    assert code == 0 and joint["lower"] is None and joint["upper"] is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["robots", "show", "ur6"], "did you mean ur5, ur10"),
        (["robots", "show", "missing/arm.urdf"], "no such file"),
        (["robots", "show", "ur5", "--mass", "2"], "no option 'mass'"),
    ],
)
def test_errors_exit_2_with_one_line(capsys, argv, message):
    code, out, err = _run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


def test_malformed_urdf_exits_2(capsys, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link")
    code, _, err = _run(capsys, "robots", "show", str(bad))
    assert code == 2 and err.count("\n") == 1 and "bad.urdf" in err and "not valid XML" in err


def test_missing_subcommand_exits_2(capsys):
    code, _, err = _run(capsys, "robots")
    assert code == 2 and "list,show" in err
