"""Strict loading of scenario files (TOML) and dictionaries.

Every error is a :class:`~vpf_sym.exceptions.ScenarioError` whose one-line message names the
file or table, the key, what is wrong and how to fix it (unknown keys come with close matches).
Built-in scenario names (``vpf_sym/scenario/builtin/*.toml``) are accepted wherever a path is.

Checks done here need no robot and no fields: keys, types, lengths (start/target/velocity/gains
agree with each other; obstacle vectors agree with the field dimension), ranges (band > 0,
radius > 0, lower < upper, finite numbers). Checks against the robot (``nq``) and the geometry
(start inside an obstacle, target inside a band, intersecting bands) are in
:mod:`vpf_sym.scenario.check`.
"""

from __future__ import annotations

import difflib
import tomllib
from dataclasses import fields
from importlib import resources
from pathlib import Path
from typing import Any

from vpf_sym.exceptions import ScenarioError
from vpf_sym.scenario._readers import Table, gain, number, show, vector
from vpf_sym.scenario.schema import PD, Certify, Obstacle, Scenario, Sim, Steering

__all__ = ["builtin_names", "load_scenario", "scenario_from_dict", "scenario_to_dict"]

MODES = ("free", "spf", "vpf", "blind")
SHAPES = ("box", "ball", "ellipsoid", "polygon")
SPACES = ("task", "joint")
GAIN_POLICIES = ("default", "certified")
# as vpf_sym.control.gains.GAIN_KEYS
GAIN_NAMES = ("alpha1", "c_qdot", "alpha2", "v_sat", "d_c", "alpha1_eps")
LAC_KINDS = ("projected", "skew")
CIRCULATIONS = ("ccw", "cw")
FIELD_KINDS = ("harmonic", "distance")  # as vpf_sym.control.bands.FIELD_KINDS
METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
SHAPE_KEYS = {
    "box": ("lower", "upper"),
    "ball": ("center", "radius"),
    "ellipsoid": ("center", "semi_axes"),
    "polygon": ("vertices",),
}
TOP_KEYS = (
    "name", "robot", "robot_options", "space", "frame", "dim", "start", "target",
    "start_velocity", "pd", "steering", "obstacles", "sim", "certify",
)  # fmt: skip
OBSTACLE_KEYS = (
    "shape", "band", "inner", "name", "lower", "upper", "center", "radius", "semi_axes",
    "vertices", "xi_r", "xi_n",
)  # fmt: skip


def builtin_names() -> list[str]:
    """Names of the built-in scenarios (file stems of ``scenario/builtin/*.toml``), sorted."""
    folder = resources.files("vpf_sym.scenario") / "builtin"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(source: str | Path, *, check: bool = True) -> Scenario:
    """Load a scenario from a TOML file or a built-in name and validate it.

    Args:
        source: path to a ``.toml`` file, or a built-in name (``vpf_sym.scenario.builtin_names()``).
        check: also check it against its robot and geometry (:func:`check_scenario`: lengths vs
            ``nq``, start/target clear of obstacles and bands, disjoint bands). Loads the robot.

    Raises:
        ScenarioError: unreadable file, malformed TOML (with the parser's line and column),
            unknown built-in name, or any schema violation.
    """
    text, where = _read_source(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"malformed TOML: {e}", where) from e
    scenario = scenario_from_dict(data, where=where)
    if check:
        from vpf_sym.scenario.check import check_scenario

        check_scenario(scenario, where=where)
    return scenario


def _read_source(source: str | Path) -> tuple[str, str]:
    path = Path(source)
    if path.is_file():
        try:
            return path.read_text(encoding="utf-8"), str(path)
        except (OSError, UnicodeDecodeError) as e:
            raise ScenarioError(f"cannot read scenario file: {e}", str(path)) from e
    name = str(source)
    names = builtin_names()
    if name in names:
        res = resources.files("vpf_sym.scenario") / "builtin" / f"{name}.toml"
        return res.read_text(encoding="utf-8"), f"builtin:{name}"
    if path.suffix == ".toml" or path.parent != Path("."):
        raise ScenarioError(f"no such scenario file '{name}'")
    close = difflib.get_close_matches(name, names, n=3)
    hint = f"did you mean {', '.join(close)}?" if close else f"built-ins: {', '.join(names)}"
    raise ScenarioError(f"unknown scenario '{name}': not a file and not a built-in; {hint}")


# --------------------------------------------------------------------------- dict -> Scenario


def scenario_from_dict(data: dict, *, where: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from its TOML-layout dict, validating it strictly.

    Raises:
        ScenarioError: the first problem found, naming the table and key.
    """
    top = Table(data, where, TOP_KEYS)
    robot = top.required("robot")
    if not isinstance(robot, str) or not robot:
        raise ScenarioError(f"'robot' must be a robot name or a URDF path, got {show(robot)}",
                            where)
    start = top.vector("start", required=True)
    assert start is not None
    nq = len(start)
    target = top.vector("target", nq, required=True)
    assert target is not None
    space = top.string("space", "task", SPACES)
    dim = top.integer("dim")
    if dim is not None and space == "joint" and dim != nq:
        raise ScenarioError(f"'dim' is {dim} but a joint-space field has dimension nq = {nq}",
                            where)
    options: tuple[tuple[str, float], ...] = ()
    if top.has("robot_options"):
        opt = top.data["robot_options"]
        if not isinstance(opt, dict):
            raise ScenarioError(f"'robot_options' must be a table, got {show(opt)}", where)
        options = tuple(sorted((str(k), number(v, k, f"{where} [robot_options]"))
                               for k, v in opt.items()))
    obstacles = _obstacles(top.data.get("obstacles", []), where)
    field_dim = _field_dim(obstacles, space, nq, dim, where)
    for i, obs in enumerate(obstacles):
        _check_obstacle_dim(obs, field_dim, f"{where} [[obstacles]] #{i + 1}")
    _check_unique_names(obstacles, where)
    return Scenario(
        robot=robot,
        start=start,
        target=target,
        space=space,  # type: ignore[arg-type]
        frame=top.string("frame"),
        start_velocity=top.vector("start_velocity", nq),
        robot_options=options,
        pd=_pd(top.data.get("pd", {}), f"{where} [pd]", nq),
        steering=_steering(top.data.get("steering", {}), f"{where} [steering]"),
        obstacles=obstacles,
        sim=_sim(top.data.get("sim", {}), f"{where} [sim]"),
        certify=_certify(top.data.get("certify", {}), f"{where} [certify]"),
        dim=dim,
        name=top.string("name", "") or "",
    )


def _pd(data: Any, where: str, nq: int) -> PD:
    t = Table(data, where, tuple(f.name for f in fields(PD)))
    kp = gain(t.data["kp"], "kp", where, nq) if t.has("kp") else PD.kp
    kd = gain(t.data["kd"], "kd", where, nq) if t.has("kd") else PD.kd
    return PD(kp=kp, kd=kd, gravity_compensation=t.boolean("gravity_compensation", False))


def _steering(data: Any, where: str) -> Steering:
    t = Table(data, where, tuple(f.name for f in fields(Steering)))
    modes = _known_modes()
    gains: str | tuple[tuple[str, float], ...] = "default"
    if t.has("gains"):
        raw = t.data["gains"]
        if isinstance(raw, str):
            gains = t.string("gains", "default", GAIN_POLICIES) or "default"
        elif isinstance(raw, dict):
            g = Table(raw, f"{where} gains", GAIN_NAMES)
            gains = tuple(sorted((k, number(v, k, g.where, positive=True))
                                 for k, v in g.data.items()))
        else:
            raise ScenarioError(
                f"'gains' must be \"default\", \"certified\" or a table like "
                f"{{alpha1 = 1.0, c_qdot = 5.0, alpha2 = 1.0}}, got {show(raw)}", where)
    return Steering(
        mode=t.string("mode", "vpf", modes) or "vpf",
        gains=gains,
        clamp=t.boolean("clamp", False),
        lac=t.string("lac", "projected", LAC_KINDS) or "projected",
        circulation=t.string("circulation", "ccw", CIRCULATIONS) or "ccw",
        fields=t.string("fields", "harmonic", FIELD_KINDS) or "harmonic",
    )


def _known_modes() -> tuple[str, ...]:
    """The built-in modes plus any registered by :mod:`vpf_sym.control` (peers)."""
    try:
        from vpf_sym.control import MODES as registered  # type: ignore[attr-defined]
    except ImportError:
        return MODES
    return tuple(dict.fromkeys([*MODES, *registered]))


def _sim(data: Any, where: str) -> Sim:
    t = Table(data, where, tuple(f.name for f in fields(Sim)))
    d = Sim()
    sim = Sim(
        duration=t.number("duration", d.duration, positive=True),  # type: ignore[arg-type]
        dt_output=t.number("dt_output", d.dt_output, positive=True),  # type: ignore[arg-type]
        rtol=t.number("rtol", d.rtol, positive=True),  # type: ignore[arg-type]
        atol=t.number("atol", d.atol, positive=True),  # type: ignore[arg-type]
        method=t.string("method", d.method, METHODS) or d.method,
        max_step=t.number("max_step", None, positive=True),
        target_tolerance=t.number("target_tolerance", d.target_tolerance,  # type: ignore[arg-type]
                                  positive=True),
        stall_speed=t.number("stall_speed", d.stall_speed, positive=True),  # type: ignore[arg-type]
        start_noise=t.number("start_noise", d.start_noise,  # type: ignore[arg-type]
                             nonnegative=True),
        stop_on_penetration=t.boolean("stop_on_penetration", d.stop_on_penetration),
    )
    if sim.dt_output > sim.duration:
        raise ScenarioError(f"'dt_output' ({sim.dt_output:g}) exceeds 'duration' "
                            f"({sim.duration:g})", where)
    return sim


def _certify(data: Any, where: str) -> Certify:
    t = Table(data, where, tuple(f.name for f in fields(Certify)))
    return Certify(
        max_speed=t.number("max_speed", None, positive=True),
        max_normal_speed=t.number("max_normal_speed", None, positive=True),
        margin=t.number("margin", Certify.margin, nonnegative=True),  # type: ignore[arg-type]
    )


def _obstacles(data: Any, where: str) -> tuple[Obstacle, ...]:
    if not isinstance(data, list):
        raise ScenarioError("'obstacles' must be an array of tables ([[obstacles]] ...)", where)
    return tuple(_obstacle(item, f"{where} [[obstacles]] #{i + 1}")
                 for i, item in enumerate(data))


def _obstacle(data: Any, where: str) -> Obstacle:
    t = Table(data, where, OBSTACLE_KEYS)
    shape = t.string("shape", None, SHAPES)
    if shape is None:
        raise ScenarioError(f"missing required key 'shape' (one of {', '.join(SHAPES)})", where)
    band = t.number("band", None, positive=True)
    if band is None:
        raise ScenarioError("missing required key 'band' (width of the steering band, > 0)",
                            where)
    own = SHAPE_KEYS[shape]
    for key in own:
        t.required(key)
    for other, keys in SHAPE_KEYS.items():
        for key in keys:
            if key not in own and t.has(key):
                raise ScenarioError(f"'{key}' belongs to a {other}; a {shape} takes "
                                    f"{', '.join(own)}", where)
    kw: dict[str, Any] = {}
    if shape == "box":
        lower = t.vector("lower")
        upper = t.vector("upper", len(lower))  # type: ignore[arg-type]
        assert lower is not None and upper is not None
        if any(lo >= hi for lo, hi in zip(lower, upper, strict=True)):
            raise ScenarioError(f"box needs lower < upper in every coordinate, got lower="
                                f"{list(lower)}, upper={list(upper)}", where)
        kw.update(lower=lower, upper=upper)
    elif shape == "ball":
        kw.update(center=t.vector("center"), radius=t.number("radius", positive=True))
    elif shape == "ellipsoid":
        center = t.vector("center")
        assert center is not None
        kw.update(center=center, semi_axes=t.vector("semi_axes", len(center), positive=True))
    else:
        kw.update(vertices=_vertices(t.data["vertices"], where))
    inner = t.number("inner", None, positive=True)
    if inner is not None and inner >= band:
        raise ScenarioError(f"'inner' ({inner:g}) must be smaller than 'band' ({band:g})", where)
    return Obstacle(shape=shape, band=band, inner=inner,  # type: ignore[arg-type]
                    xi_r=t.vector("xi_r"), xi_n=t.vector("xi_n"),
                    name=t.string("name", "") or "", **kw)


def _vertices(value: Any, where: str) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list) or len(value) < 3:
        raise ScenarioError("'vertices' must be a list of at least 3 points [x, y]", where)
    pts = tuple(vector(v, f"vertices[{i}]", where, 2) for i, v in enumerate(value))
    area = 0.5 * sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(pts, pts[1:] + pts[:1],
                                                                strict=True))
    if abs(area) <= 1e-12:
        raise ScenarioError("polygon 'vertices' enclose no area (collinear or repeated points)",
                            where)
    return pts


def _field_dim(obstacles: tuple[Obstacle, ...], space: str, nq: int, dim: int | None,
               where: str) -> int:
    if space == "joint":
        return nq
    if dim is not None:
        if dim not in (2, 3):
            raise ScenarioError(f"'dim' must be 2 (planar) or 3 in task space, got {dim}", where)
        return dim
    if not obstacles:
        return 3
    first = obstacles[0].dim
    if first not in (2, 3):
        raise ScenarioError(f"task-space obstacles must be 2-D or 3-D, obstacle #1 is "
                            f"{first}-D", where)
    return first


def _check_obstacle_dim(obs: Obstacle, dim: int, where: str) -> None:
    vectors = {"lower": obs.lower, "upper": obs.upper, "center": obs.center,
               "semi_axes": obs.semi_axes, "xi_r": obs.xi_r, "xi_n": obs.xi_n}
    for key, vec in vectors.items():
        if vec is not None and len(vec) != dim:
            raise ScenarioError(f"'{key}' must have {dim} entries (the field dimension), got "
                                f"{len(vec)}", where)
    if obs.shape == "polygon" and dim != 2:
        raise ScenarioError(f"a polygon is 2-D but the field dimension is {dim}", where)


def _check_unique_names(obstacles: tuple[Obstacle, ...], where: str) -> None:
    names = [o.name for o in obstacles if o.name]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ScenarioError(f"obstacle names must be unique, repeated: {', '.join(sorted(dup))}",
                            where)


# --------------------------------------------------------------------------- Scenario -> dict


def scenario_to_dict(scenario: Scenario) -> dict:
    """TOML-layout dict of ``scenario`` (lists, tables; None entries dropped).

    ``scenario_from_dict(scenario_to_dict(s)) == s`` for every valid scenario.
    """

    def clean(obj: Any) -> Any:
        if isinstance(obj, tuple):
            return [clean(v) for v in obj]
        return obj

    out: dict[str, Any] = {}
    for f in fields(Scenario):
        value = getattr(scenario, f.name)
        if value is None or f.name in ("pd", "steering", "sim", "certify", "obstacles"):
            continue
        if f.name == "robot_options":
            if value:
                out[f.name] = dict(value)
            continue
        out[f.name] = clean(value)
    for key in ("pd", "steering", "sim", "certify"):
        table: dict[str, Any] = {}
        part = getattr(scenario, key)
        for f in fields(part):
            value = getattr(part, f.name)
            if value is None:
                continue
            if key == "steering" and f.name == "gains" and not isinstance(value, str):
                value = dict(value)
            table[f.name] = clean(value)
        out[key] = table
    out["obstacles"] = [
        {f.name: clean(getattr(o, f.name)) for f in fields(o)
         if getattr(o, f.name) is not None and not (f.name == "name" and not o.name)}
        for o in scenario.obstacles
    ]
    return out
