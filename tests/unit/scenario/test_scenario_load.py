"""Strict scenario loading: every bad input gives one ScenarioError line naming the problem."""

from __future__ import annotations

import copy
import math
import pickle
import types

import pytest

from vpf_sym.exceptions import ScenarioError, VpfError
from vpf_sym.scenario import Scenario, builtin_names, load_scenario
from vpf_sym.scenario.check import check_scenario

BASE = {
    "name": "t",
    "robot": "polar",
    "start": [0.7853981633974483, 2.8284271247461903],
    "target": [0.0, 2.0],
    "pd": {"kp": 0.5, "kd": 5.0},
    "steering": {"mode": "vpf"},
    "obstacles": [{"shape": "box", "lower": [0.6, 0.8], "upper": [3.0, 1.2], "band": 0.3}],
    "sim": {"duration": 100.0},
}


def with_(path: str, value):
    """BASE with the entry at dotted ``path`` set (``obstacles.0.band``); None deletes it."""
    d = copy.deepcopy(BASE)
    *parents, last = path.split(".")
    node = d
    for p in parents:
        node = node[int(p)] if p.isdigit() else node.setdefault(p, {})
    if value is None:
        del node[last]
    else:
        node[last] = value
    return d


def error_of(data) -> str:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data, where="s.toml")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("s.toml"), msg
    return msg


def test_base_is_valid_and_round_trips():
    s = Scenario.from_dict(BASE)
    assert s.field_dim == 2 and s.nq == 2
    assert Scenario.from_dict(s.to_dict()) == s
    assert pickle.loads(pickle.dumps(s)) == s
    assert hash(s) == hash(Scenario.from_dict(s.to_dict()))


@pytest.mark.parametrize("name", builtin_names())
def test_builtins_parse_round_trip_and_pickle(name):
    s = load_scenario(name, check=False)
    assert s.name == name
    again = Scenario.from_dict(s.to_dict())
    assert again == s and hash(again) == hash(s)
    assert pickle.loads(pickle.dumps(s)) == s


def test_required_builtins_exist():
    assert {"paper-fig5", "paper-fig6", "paper-fig7", "paper-fig8", "ur5-ball"} <= set(
        builtin_names()
    )


def test_paper_scenarios_match_the_paper():
    """Sec. VI: kp = .5, kd = 5, theta(0) = 45 deg, r(0) = sqrt(8), target (0, 2), the slab."""
    for name, mode in [("paper-fig5", "free"), ("paper-fig6", "spf"), ("paper-fig7", "vpf")]:
        s = load_scenario(name, check=False)
        assert s.steering.mode == mode
        assert s.start == pytest.approx((math.pi / 4, math.sqrt(8)), abs=1e-15)
        assert s.target == (0.0, 2.0) and s.pd.kp == 0.5 and s.pd.kd == 5.0
        (slab,) = s.obstacles
        assert (slab.shape, slab.lower, slab.upper) == ("box", (0.6, 0.8), (3.0, 1.2))
    fig8 = load_scenario("paper-fig8", check=False)
    assert len(fig8.obstacles) >= 3 and fig8.steering.mode == "blind"


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (with_("strat", [0.0, 1.0]), "unknown key 'strat': did you mean 'start'"),
        (with_("pd.kpp", 1.0), "[pd]: unknown key 'kpp': did you mean 'kp'"),
        (with_("sim.durration", 1.0), "[sim]: unknown key 'durration': did you mean 'duration'"),
        (with_("obstacles.0.bnd", 1.0), "#1: unknown key 'bnd': did you mean 'band'"),
        (with_("steering.mode", "vfp"), "'mode' has unknown value 'vfp': did you mean 'vpf'"),
        (with_("obstacles.0.shape", "sphere"), "'shape' has unknown value 'sphere'"),
        (with_("space", "cartesian"), "'space' has unknown value 'cartesian'"),
        (with_("pd.kp", "abc"), "'kp' must be a number, got 'abc'"),
        (with_("pd.kp", -1.0), "'kp' must be > 0"),
        (with_("pd.kd", [5.0, 5.0, 5.0]), "'kd' must have 2 entries, got 3"),
        (with_("target", [0.0, 2.0, 1.0]), "'target' must have 2 entries, got 3"),
        (with_("start_velocity", [0.0]), "'start_velocity' must have 2 entries, got 1"),
        (with_("obstacles.0.lower", [0.6, 0.8, 0.0]), "'upper' must have 3 entries, got 2"),
        (with_("start", [math.nan, 2.0]), "'start[0]' must be finite, got nan"),
        (with_("start", "abc"), "'start' must be a non-empty list of numbers"),
        (with_("obstacles.0.band", 0.0), "'band' must be > 0, got 0"),
        (with_("obstacles.0.band", -0.3), "'band' must be > 0, got -0.3"),
        (with_("obstacles.0.band", None), "missing required key 'band'"),
        (with_("obstacles.0.inner", 0.5), "'inner' (0.5) must be smaller than 'band' (0.3)"),
        (with_("obstacles.0.lower", [3.5, 0.8]), "box needs lower < upper"),
        (with_("obstacles.0.center", [1.0, 1.0]), "'center' belongs to a ball"),
        (with_("robot", None), "missing required key 'robot'"),
        (with_("sim.duration", True), "'duration' must be a number, got True"),
        (with_("sim.method", "Euler"), "'method' has unknown value 'Euler'"),
        (with_("steering.gains", {"alpha1": 1.0, "alpha3": 2.0}), "unknown key 'alpha3'"),
        (with_("steering.gains", "best"), "'gains' has unknown value 'best'"),
        (with_("steering.clamp", "yes"), "'clamp' must be true or false"),
        (with_("obstacles.0.xi_r", [1.0, 2.0, 3.0]), "'xi_r' must have 2 entries"),
        (with_("pd", 3), "[pd]: must be a table"),
    ],
)
def test_bad_input_names_the_problem(data, expected):
    assert expected in error_of(data)


def test_obstacle_dimensions_must_agree_with_the_field():
    second = {"shape": "ball", "center": [1.0, 1.0, 1.0], "radius": 0.1, "band": 0.1}
    data = with_("obstacles", BASE["obstacles"] + [second])
    assert "#2: 'center' must have 2 entries (the field dimension), got 3" in error_of(data)
    joint = with_("space", "joint")
    joint["obstacles"] = [{"shape": "ball", "center": [1.0, 1.0, 1.0], "radius": 0.1,
                           "band": 0.1}]
    assert "'center' must have 2 entries" in error_of(joint)


def test_polygon_area_and_dimension():
    flat = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]
    data = with_("obstacles", [{"shape": "polygon", "vertices": flat, "band": 0.1}])
    assert "enclose no area" in error_of(data)
    tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    s = Scenario.from_dict(with_("obstacles", [{"shape": "polygon", "vertices": tri,
                                                "band": 0.1}]))
    assert s.obstacles[0].vertices == tuple(tuple(v) for v in tri)
    bad = with_("obstacles", [{"shape": "polygon", "vertices": [[0.0, 0.0, 0.0]] * 3,
                               "band": 0.1}])
    assert "'vertices[0]' must have 2 entries" in error_of(bad)


def test_duplicate_obstacle_names_refused():
    o = dict(BASE["obstacles"][0], name="slab")
    assert "repeated: slab" in error_of(with_("obstacles", [o, o]))


def test_malformed_toml_names_file_line_and_column(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('robot = "polar"\nstart = [0.0, = 1.0]\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and "malformed TOML" in msg and "line 2" in msg, msg


def test_unknown_builtin_suggests_close_names():
    with pytest.raises(ScenarioError, match="did you mean paper-fig7"):
        load_scenario("paper-fig77")
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario("missing/dir/x.toml")


def test_file_path_and_builtin_name_give_the_same_scenario(tmp_path):
    from importlib import resources

    text = (resources.files("vpf_sym.scenario") / "builtin" / "paper-fig7.toml").read_text()
    path = tmp_path / "fig7.toml"
    path.write_text(text)
    assert load_scenario(path, check=False) == load_scenario("paper-fig7", check=False)
    assert load_scenario(str(path), check=False) == load_scenario("paper-fig7", check=False)


def test_check_against_robot_lengths():
    s = Scenario.from_dict(BASE)
    three = types.SimpleNamespace(nq=3)
    with pytest.raises(ScenarioError, match="'start' has 2 entries but robot 'polar' has nq = 3"):
        check_scenario(s, three, geometry=False)
    check_scenario(s, types.SimpleNamespace(nq=2), geometry=False)


def test_errors_are_vpf_errors():
    with pytest.raises(VpfError):
        Scenario.from_dict(with_("steering.mode", "vfp"))


def test_schema_names_agree_with_the_control_layer():
    from vpf_sym.control import MODES as registered
    from vpf_sym.control.gains import GAIN_KEYS
    from vpf_sym.scenario import load

    assert set(load.MODES) <= set(registered)
    assert set(load.GAIN_NAMES) == set(GAIN_KEYS)
