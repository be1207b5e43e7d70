"""Disk cache of built band fields (``vpf_sym.control._field_cache``, the hook in
``bands.band_field``) and ``vpf cache info|clear``, on temporary folders only.

The field is a real BEM build (a 2-D box on coarse panels, ~0.1 s): a hit must return an equal
field (same class, key, pickled content and samples) without calling the builder (patched to
fail), a changed obstacle parameter or build constant must miss, a corrupt or foreign file must
be deleted and rebuilt with a warning, ``VPF_CACHE_DIR=off`` must neither read nor write, and a
patched-in stand-in builder must never write under the real key.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from vpf_sym.cli import main
from vpf_sym.control import _field_cache as fc
from vpf_sym.control import _planar, bands
from vpf_sym.scenario import Obstacle

BOX = Obstacle("box", 0.2, lower=(0.0, 0.0), upper=(0.4, 0.3), name="b2")
N_POINTS = 50  # sample points for the equality of a loaded field (bitwise: same tables)
COARSE_PANELS = 8


@pytest.fixture(autouse=True)
def coarse(monkeypatch):
    """Coarse 2-D BEM panels (a build constant, so also part of the cache fingerprint): the
    build takes ~0.1 s instead of ~0.6 s; what is cached does not matter here."""
    monkeypatch.setattr(_planar, "PANELS_PER_BAND", COARSE_PANELS)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """The disk cache on a fresh temporary folder, an empty memory cache before and after."""
    folder = tmp_path / "fields"
    monkeypatch.setenv(fc.ENV, str(folder))
    bands.clear_cache()
    yield folder
    bands.clear_cache()


_GENUINE_BUILD = bands._build


def _boom(*args, **kwargs):
    raise AssertionError("the builder was called")


def _files(folder):
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.glob("*.pkl") if not p.name.startswith("."))


def _points(fld, rng):
    lo, hi = np.array(BOX.lower) - 0.25, np.array(BOX.upper) + 0.25
    return rng.uniform(lo, hi, size=(N_POINTS, 2))


def _same(a, b, rng, loaded: bool = True):
    """Same class, key and samples; a loaded field also the same pickled content (a rebuilt
    one differs in its diagnostics' timings)."""
    assert type(a) is type(b) and a.key == b.key
    if loaded:
        assert pickle.dumps(fc._strip(a)) == pickle.dumps(fc._strip(b))
    x = _points(a, rng)
    for u, v in zip(a.sample(x), b.sample(x), strict=True):
        assert (u is None and v is None) or np.array_equal(u, v)


def test_hit_returns_an_equal_field_without_building(cache, monkeypatch):
    built = bands.band_field(BOX, 2)
    assert type(built).__name__ == "PlanarBandField"
    files = _files(cache)
    assert len(files) == 1 and files[0].startswith("box-2d-")
    assert not list(cache.glob(".tmp-*"))  # the temporary file was renamed
    bands.clear_cache()
    monkeypatch.setattr(bands, "_build", _boom)
    got = bands.band_field(BOX, 2)
    assert got is not built
    _same(got, built, np.random.default_rng(0))
    assert bands.band_field(BOX, 2) is got  # then the memory cache


def test_changed_parameter_or_constant_misses(cache, monkeypatch):
    bands.band_field(BOX, 2)
    other = Obstacle("box", 0.21, lower=BOX.lower, upper=BOX.upper, name="b2")
    k1, k2 = bands._key(BOX, 2), bands._key(other, 2)
    assert fc.path_for(k1) != fc.path_for(k2) and fc.load(k2) is None
    bands.band_field(other, 2)  # a miss: built and stored next to the first
    assert len(_files(cache)) == 2
    # a build constant changed at run time: every key misses
    monkeypatch.setattr(_planar, "NQ", _planar.NQ + 1)
    assert fc.load(k1) is None and fc.load(k2) is None
    monkeypatch.setattr(_planar, "NQ", _planar.NQ - 1)
    assert fc.load(k1) is not None  # the original constants find the files again


@pytest.mark.parametrize("damage", ["garbage", "truncated", "foreign"])
def test_corrupt_or_foreign_file_is_rebuilt_with_a_warning(cache, damage):
    ref = bands.band_field(BOX, 2)
    path = fc.path_for(bands._key(BOX, 2))
    data = path.read_bytes()
    if damage == "garbage":
        path.write_bytes(b"not a pickle at all")
    elif damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    else:  # a valid file of another key copied under this name
        other = Obstacle("box", 0.25, lower=BOX.lower, upper=BOX.upper, name="b2")
        bands.band_field(other, 2)
        path.write_bytes(fc.path_for(bands._key(other, 2)).read_bytes())
    bands.clear_cache()
    with pytest.warns(fc.FieldCacheWarning, match="rebuilt"):
        got = bands.band_field(BOX, 2)
    _same(got, ref, np.random.default_rng(1), loaded=False)
    bands.clear_cache()
    assert fc.load(bands._key(BOX, 2)) is not None  # the rebuilt field was stored again


def test_off_neither_reads_nor_writes(cache, monkeypatch):
    bands.band_field(BOX, 2)
    assert len(_files(cache)) == 1
    bands.clear_cache()
    for value in ("off", "OFF", "0", ""):
        monkeypatch.setenv(fc.ENV, value)
        assert fc.cache_dir() is None
    monkeypatch.setattr(bands, "_build", _boom)
    with pytest.raises(AssertionError, match="builder was called"):
        bands.band_field(BOX, 2)  # off: the valid file is not read
    monkeypatch.setattr(bands, "_build", _GENUINE_BUILD)
    bands.clear_cache()
    bands.band_field(Obstacle("box", 0.22, lower=BOX.lower, upper=BOX.upper), 2)
    assert len(_files(cache)) == 1  # nor written


def test_stand_in_builder_and_closed_forms_are_not_stored(cache, monkeypatch):
    def stand_in(region, delta, dd, key, fields):
        return _planar.build_planar_field(region, bands.planar_curve(region, delta)[0], delta,
                                          dd, bands.ROUNDING * delta, key=key)

    monkeypatch.setattr(bands, "_build", stand_in)
    bands.band_field(BOX, 2)
    assert _files(cache) == []
    monkeypatch.setattr(bands, "_build", _GENUINE_BUILD)
    ball = Obstacle("ball", 0.2, center=(0.0, 0.0, 0.0), radius=0.3)
    slab = Obstacle("box", 0.2, lower=(0.0,) * 3, upper=(0.3,) * 3)
    bands.band_field(ball, 3)
    bands.band_field(slab, 3, fields="distance")
    assert _files(cache) == []


def test_unwritable_folder_warns_and_still_builds(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")  # the cache folder would have to be inside a file
    monkeypatch.setenv(fc.ENV, str(blocker / "fields"))
    bands.clear_cache()
    with pytest.warns(fc.FieldCacheWarning, match="could not write"):
        fld = bands.band_field(BOX, 2)
    assert fld is not None
    bands.clear_cache()


def test_cli_info_and_clear(cache, capsys, monkeypatch):
    bands.band_field(BOX, 2)
    (cache / ".tmp-leftover.pkl").write_bytes(b"partial")
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert str(cache) in out and "2 files" in out and "PlanarBandField" in out
    assert "current" in out and "temporary" in out
    assert main(["cache", "clear", "--stale"]) == 0  # only the leftover goes
    assert "removed 1 files" in capsys.readouterr().out and len(_files(cache)) == 1
    assert main(["cache", "info", "--json"]) == 0
    assert '"state": "current"' in capsys.readouterr().out
    assert main(["cache", "clear"]) == 0
    assert "removed 1 files" in capsys.readouterr().out and _files(cache) == []
    monkeypatch.setenv(fc.ENV, "off")
    assert main(["cache", "info"]) == 0
    assert "disabled" in capsys.readouterr().out
