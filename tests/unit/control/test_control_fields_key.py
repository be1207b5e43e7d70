"""The scenario key ``[steering] fields`` ("harmonic" | "distance"): strict loading, the
per-obstacle field cache keyed by it, and the N >= 4 fallback policy (warning + repr note)."""

import dataclasses
import warnings

import pytest

from vpf_sym.cli import main
from vpf_sym.control import _spatial, bands
from vpf_sym.control.fields import OffsetBandField, RadialBandField
from vpf_sym.exceptions import InputError
from vpf_sym.scenario import Obstacle
from vpf_sym.scenario.load import scenario_from_dict, scenario_to_dict

SCENARIO = {
    "robot": "polar",
    "start": [0.7853981633974483, 2.8284271247461903],
    "target": [0.0, 2.0],
    "obstacles": [{"shape": "box", "lower": [0.6, 0.8], "upper": [3.0, 1.2], "band": 0.3}],
}
BOX3 = Obstacle("box", 0.1, lower=(0.3, -0.2, 0.1), upper=(0.6, 0.2, 0.3), name="a")


@pytest.mark.parametrize("value", [None, "harmonic", "distance"])
def test_fields_key_loads_and_round_trips(value):
    data = dict(SCENARIO, steering={} if value is None else {"fields": value})
    sc = scenario_from_dict(data)
    assert sc.steering.fields == (value or "harmonic")
    assert scenario_from_dict(scenario_to_dict(sc)) == sc


def test_bad_fields_value_is_one_line_exit_2(tmp_path, capsys):
    text = (
        'robot = "polar"\nstart = [0.7853981633974483, 2.8284271247461903]\n'
        'target = [0.0, 2.0]\n[steering]\nfields = "harmonc"\n[[obstacles]]\nshape = "box"\n'
        "lower = [0.6, 0.8]\nupper = [3.0, 1.2]\nband = 0.3\n"
    )
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["simulate", str(path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "Traceback" not in err, err
    for part in ("[steering]", "'fields'", "harmonc", "did you mean 'harmonic'", "distance"):
        assert part in err, err


@pytest.fixture
def fake_builds(monkeypatch):
    """Replace the BEM build by a cheap stand-in that counts its calls (the cache logic is
    what is tested; the fields themselves are tested in validation/control)."""
    calls = []

    def build(region, delta, dd, rho, key=()):
        calls.append(region.name)
        return OffsetBandField(region, delta, dd, rho=rho, key=key, note="stand-in")

    monkeypatch.setattr(bands, "build_spatial_field", build)
    bands.clear_cache()
    yield calls
    bands.clear_cache()


def test_cache_rebuilds_only_the_changed_obstacle_and_keys_on_fields(fake_builds):
    b = dataclasses.replace(BOX3, lower=(1.0, -0.2, 0.1), upper=(1.3, 0.2, 0.3), name="b")
    c = dataclasses.replace(b, band=0.12, name="c")
    fa = bands.band_field(BOX3, 3)
    bands.band_field(b, 3)
    assert fake_builds == ["a", "b"] and fa.note == "stand-in"  # harmonic by default
    assert bands.band_field(BOX3, 3, "harmonic") is fa  # unchanged obstacle: cached
    bands.band_field(c, 3)  # scene [a, c]: b deleted, c added
    assert fake_builds == ["a", "b", "c"]
    dist = bands.band_field(BOX3, 3, "distance")
    assert isinstance(dist, OffsetBandField) and dist is not fa and dist.note == ""
    assert bands.band_field(BOX3, 3, "distance") is dist and fake_builds == ["a", "b", "c"]
    assert fa.key[-1] == "harmonic" and dist.key[-1] == "distance"
    assert bands._key(BOX3, 3, "distance") != bands._key(BOX3, 3, "harmonic")


def test_balls_and_2d_fields_share_one_entry_for_both_values(fake_builds):
    ball = Obstacle("ball", 0.1, center=(0.0, 0.0, 0.0), radius=0.2, name="ball")
    f = bands.band_field(ball, 3, "harmonic")
    assert isinstance(f, RadialBandField) and bands.band_field(ball, 3, "distance") is f
    assert bands._key(SCENARIO_OBSTACLE_2D, 2, "distance") == bands._key(
        SCENARIO_OBSTACLE_2D, 2, "harmonic")
    assert fake_builds == []


SCENARIO_OBSTACLE_2D = Obstacle("box", 0.3, lower=(0.6, 0.8), upper=(3.0, 1.2), name="slab")


def test_bad_fields_argument_is_one_line_input_error():
    with pytest.raises(InputError, match=r"^fields must be one of harmonic, distance, got "
                                         r"'laplace': set \[steering\] fields accordingly$"):
        bands.band_field(BOX3, 3, "laplace")


def test_nd_harmonic_falls_back_to_distance_with_a_warning_and_says_so(fake_builds):
    # N = 7: harmonic N-D fields are built for N <= _spatial_nd.MAX_DIM = 6 only
    box5 = Obstacle("box", 0.2, lower=(0.0,) * 7, upper=(0.5, 0.4, 0.3, 0.6, 0.2, 0.3, 0.4),
                    name="box7")
    with pytest.warns(bands.FieldFallbackWarning, match="box7.*not built.*fields = \"distance\""):
        f = bands.band_field(box5, 7)
    assert isinstance(f, OffsetBandField) and f.note == bands.NO_HARMONIC_ND
    assert "not harmonic" in repr(f) and bands.NO_HARMONIC_ND in repr(f)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the explicit choice is silent
        g = bands.band_field(box5, 7, "distance")
    assert g.note == "" and "not harmonic" in repr(g) and bands.NO_HARMONIC_ND not in repr(g)
    assert fake_builds == [] and _spatial.SpatialBandField is not None


def test_schema_and_control_agree_on_the_values():
    from vpf_sym.scenario import load

    assert load.FIELD_KINDS == bands.FIELD_KINDS
