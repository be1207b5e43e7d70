"""Interval operations enclose the true range, tightly, on random boxes.

For each operation: random boxes (narrow and wide), points sampled inside each box (endpoints and
the function's critical points included); every float value at a sample must lie in the enclosure.
Float values at sample points are valid witnesses: correctly rounded operations round
monotonically (a float result never passes the rounded extreme, which the enclosure exceeds by an
ulp), and libm results are within 4 ulp of the exact value while enclosures are widened by 8.
Tightness: the enclosure may exceed the sampled range only by the sampling resolution times the
largest slope, plus the outward rounding.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from vpf_sym.certify import interval as iv
from vpf_sym.certify import interval_elementary as ie
from vpf_sym.certify.interval import Interval
from vpf_sym.exceptions import InputError

N_BOXES = 400
N_SAMPLES = 201  # per box, endpoints included
# Outward rounding of a libm-based bound: 8 ulp widening + 1 nextafter, relative to the value;
# allow twice that (both bounds may move) plus the absolute slack of sin/cos (2^-60).
ROUNDING_REL = 40 * np.finfo(float).eps
ROUNDING_ABS = 1e-17
ROUNDING_ABS_TRIG = 2.0**-60
# Degenerate boxes [x, x]: the enclosure of one value must be this thin (18 ulp: 8+1 each side).
DEGENERATE_ULPS = 20

UNARY = {
    # name: (interval op, float op, box sampler kind, max slope on the sampler's boxes)
    "neg": (iv.neg, np.negative, "any", 1.0),
    "sq": (iv.sq, np.square, "any", 20.0),
    "abs": (iv.abs_, np.abs, "any", 1.0),
    "twice": (iv.twice, lambda x: 2 * x, "any", 2.0),
    "sqrt": (iv.sqrt, np.sqrt, "pos", None),
    "inv": (iv.inv, lambda x: 1 / x, "pos_away", 100.0),
    "exp": (ie.exp, np.exp, "any", np.exp(10.0)),
    "expm1": (ie.expm1, np.expm1, "any", np.exp(10.0)),
    "log": (ie.log, np.log, "pos_away", 10.0),
    "log1p": (ie.log1p, np.log1p, "pos", 1.0),
    "sin": (ie.sin, np.sin, "wide", 1.0),
    "cos": (ie.cos, np.cos, "wide", 1.0),
    "tan": (ie.tan, np.tan, "tan", None),
    "asin": (ie.asin, np.arcsin, "unit", None),
    "acos": (ie.acos, np.arccos, "unit", None),
    "atan": (ie.atan, np.arctan, "wide", 1.0),
    "sinh": (ie.sinh, np.sinh, "any", np.cosh(10.0)),
    "cosh": (ie.cosh, np.cosh, "any", np.cosh(10.0)),
    "tanh": (ie.tanh, np.tanh, "any", 1.0),
    "asinh": (ie.asinh, np.arcsinh, "any", 1.0),
    "acosh": (ie.acosh, np.arccosh, "ge1", None),
    "atanh": (ie.atanh, np.arctanh, "unit_open", None),
    "erf": (ie.erf, __import__("scipy.special", fromlist=["erf"]).erf, "any", 1.2),
    "sign": (iv.sign, np.sign, "any", None),
    "floor": (iv.floor, np.floor, "any", None),
    "ceil": (iv.ceil, np.ceil, "any", None),
}


def _boxes(kind: str, rng: np.random.Generator, n: int = N_BOXES) -> Interval:
    """Random boxes: a mix of narrow (width ~1e-6 relative) and wide ones."""
    if kind == "any":
        a, b = rng.uniform(-10, 10, (2, n))
    elif kind == "wide":
        a, b = rng.uniform(-40, 40, (2, n))
        b[: n // 2] = a[: n // 2] + rng.uniform(0, 4, n // 2)  # near the critical points
    elif kind == "pos":
        a, b = rng.uniform(0, 10, (2, n))
    elif kind == "pos_away":
        a, b = rng.uniform(0.1, 10, (2, n))
    elif kind == "unit":
        a, b = rng.uniform(-1, 1, (2, n))
    elif kind == "unit_open":
        a, b = rng.uniform(-0.999, 0.999, (2, n))
    elif kind == "ge1":
        a, b = rng.uniform(1, 10, (2, n))
    elif kind == "tan":  # inside one branch (-pi/2, pi/2) + k pi
        k = rng.integers(-3, 4, n)
        a, b = rng.uniform(-1.5, 1.5, (2, n)) + k * np.pi
    else:
        raise ValueError(kind)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    narrow = rng.random(n) < 0.25
    hi = np.where(narrow, lo + 1e-6 * np.maximum(1.0, np.abs(lo)), hi)
    return Interval(lo, hi)


def _samples(box: Interval, rng: np.random.Generator, extra=None) -> np.ndarray:
    """(n, N_SAMPLES [+ extra]) points in each box: endpoints, a grid, random points."""
    t = np.concatenate([[0.0, 1.0], np.linspace(0, 1, 100)[1:-1], rng.random(N_SAMPLES - 100)])
    pts = box.lo[:, None] + t[None, :] * (box.hi - box.lo)[:, None]
    pts = np.clip(pts, box.lo[:, None], box.hi[:, None])
    if extra is not None:
        pts = np.concatenate([pts, extra], axis=1)
    return pts


def _critical(box: Interval, offsets, period) -> np.ndarray:
    """Critical points offset + k*period inside each box (NaN-padded to a fixed count)."""
    cols = []
    for off in offsets:
        k0 = np.ceil((box.lo - off) / period)
        for j in range(14):
            c = off + (k0 + j) * period
            cols.append(np.where((c >= box.lo) & (c <= box.hi), c, box.lo))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("name", sorted(UNARY))
def test_unary_op_encloses_range(name):
    op, fn, kind, slope = UNARY[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    box = _boxes(kind, rng)
    extra = None
    if name == "sin":
        extra = _critical(box, [np.pi / 2, -np.pi / 2], 2 * np.pi)
    elif name == "cos":
        extra = _critical(box, [0.0, np.pi], 2 * np.pi)
    elif name in ("sq", "abs", "cosh"):
        extra = np.clip(np.zeros((box.lo.size, 1)), box.lo[:, None], box.hi[:, None])
    pts = _samples(box, rng, extra)
    with np.errstate(all="ignore"):
        vals = fn(pts)
    enc = op(box)
    assert np.all(enc.lo <= enc.hi), name
    inside = (enc.lo[:, None] <= vals) & (vals <= enc.hi[:, None])
    bad = np.flatnonzero(~np.all(inside, axis=1))
    assert bad.size == 0, (
        f"{name}: box {box.lo[bad[0]]},{box.hi[bad[0]]} -> {enc.lo[bad[0]]}, {enc.hi[bad[0]]}"
    )
    if slope is not None:
        # tightness: sampled extremes are within (grid spacing x slope) of the true extremes
        spacing = (box.hi - box.lo) / 99
        tol = slope * spacing + ROUNDING_REL * np.abs(vals).max(axis=1) + ROUNDING_ABS
        assert np.all(vals.min(axis=1) - enc.lo <= tol), name
        assert np.all(enc.hi - vals.max(axis=1) <= tol), name


@pytest.mark.parametrize(
    "name, op, ref",
    [
        ("exp", ie.exp, math.exp), ("log", ie.log, math.log), ("sin", ie.sin, math.sin),
        ("cos", ie.cos, math.cos), ("tan", ie.tan, math.tan), ("atan", ie.atan, math.atan),
        ("sinh", ie.sinh, math.sinh), ("cosh", ie.cosh, math.cosh), ("tanh", ie.tanh, math.tanh),
        ("sqrt", iv.sqrt, math.sqrt), ("erf", ie.erf, math.erf), ("asinh", ie.asinh, math.asinh),
    ],
)
def test_degenerate_box_contains_libm_value_and_is_thin(name, op, ref):
    """[x, x] must contain glibc's value too (an independent implementation), within a few ulp."""
    rng = np.random.default_rng(7)
    x = rng.uniform(0.01, 5.0, 2000) * rng.choice([-1.0, 1.0], 2000)
    if name in ("log", "sqrt"):
        x = np.abs(x)
    enc = op(Interval(x, x))
    ref_vals = np.array([ref(v) for v in x])
    assert np.all((enc.lo <= ref_vals) & (ref_vals <= enc.hi)), name
    # sin/cos/tan add an absolute 2^-60 on each side (argument-reduction guard)
    allowed = 2 * DEGENERATE_ULPS * np.spacing(np.abs(ref_vals)) + 2 * ROUNDING_ABS_TRIG
    assert np.all(enc.hi - enc.lo <= allowed), f"{name}: {np.max(enc.hi - enc.lo)} wide"


BINARY = {
    "add": (iv.add, np.add, "any", "any"),
    "sub": (iv.sub, np.subtract, "any", "any"),
    "mul": (iv.mul, np.multiply, "any", "any"),
    "div": (iv.div, np.divide, "any", "pos_away"),
    "div_neg": (iv.div, np.divide, "any", "neg_away"),
    "fmin": (iv.fmin, np.minimum, "any", "any"),
    "fmax": (iv.fmax, np.maximum, "any", "any"),
    "atan2": (ie.atan2, np.arctan2, "any", "any"),
    "hypot": (ie.hypot, np.hypot, "any", "any"),
    "power": (iv.power, np.power, "pos_away", "any_small"),
    "copysign": (iv.copysign, np.copysign, "any", "any"),
    "fmod": (iv.fmod, np.fmod, "any", "pos_away"),
    "lt": (iv.lt, lambda a, b: (a < b) * 1.0, "any", "any"),
    "le": (iv.le, lambda a, b: (a <= b) * 1.0, "any", "any"),
    "eq": (iv.eq, lambda a, b: (a == b) * 1.0, "int", "int"),
    "ne": (iv.ne, lambda a, b: (a != b) * 1.0, "int", "int"),
    "and": (iv.and_, lambda a, b: np.logical_and(a, b) * 1.0, "int", "int"),
    "or": (iv.or_, lambda a, b: np.logical_or(a, b) * 1.0, "int", "int"),
    "if_else_zero": (iv.if_else_zero, lambda c, x: np.where(c != 0, x, 0.0), "int", "any"),
}


def _boxes2(kind: str, rng: np.random.Generator) -> Interval:
    if kind == "neg_away":
        b = _boxes("pos_away", rng)
        return Interval(-b.hi, -b.lo)
    if kind == "any_small":
        a, b = rng.uniform(-3, 3, (2, N_BOXES))
        return Interval(np.minimum(a, b), np.maximum(a, b))
    if kind == "int":  # small integer-valued boxes, so equalities and zeros actually occur
        a, b = rng.integers(-2, 3, (2, N_BOXES)).astype(float)
        return Interval(np.minimum(a, b), np.maximum(a, b))
    return _boxes(kind, rng)


@pytest.mark.parametrize("name", sorted(BINARY))
def test_binary_op_encloses_range(name):
    op, fn, ka, kb = BINARY[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    a, b = _boxes2(ka, rng), _boxes2(kb, rng)
    m = 60  # points per box per argument: 60 x 60 grid of pairs, corners included
    ta = np.concatenate([[0.0, 1.0], rng.random(m - 2)])
    tb = np.concatenate([[0.0, 1.0], rng.random(m - 2)])
    pa = a.lo[:, None] + ta[None, :] * (a.hi - a.lo)[:, None]
    pb = b.lo[:, None] + tb[None, :] * (b.hi - b.lo)[:, None]
    pa = np.clip(pa, a.lo[:, None], a.hi[:, None])  # lo + 1*(hi-lo) may round past hi
    pb = np.clip(pb, b.lo[:, None], b.hi[:, None])
    if ka == "int":
        pa = np.round(pa)
    if kb == "int":
        pb = np.round(pb)
    with np.errstate(all="ignore"):
        vals = fn(pa[:, :, None], pb[:, None, :]).reshape(N_BOXES, -1)
    enc = op(a, b)
    ok = np.isnan(vals) | ((enc.lo[:, None] <= vals) & (vals <= enc.hi[:, None]))
    bad = np.flatnonzero(~np.all(ok, axis=1))
    assert bad.size == 0, (
        f"{name}: a=[{a.lo[bad[0]]}, {a.hi[bad[0]]}] b=[{b.lo[bad[0]]}, {b.hi[bad[0]]}] "
        f"-> [{enc.lo[bad[0]]}, {enc.hi[bad[0]]}]"
    )


@pytest.mark.parametrize("n", [-3, -2, -1, 0, 1, 2, 3, 4, 5, 7])
def test_integer_power_encloses_range_tightly(n):
    rng = np.random.default_rng(100 + n)
    box = _boxes("any", rng) if n >= 0 else _boxes("pos_away", rng)
    if n < 0:  # negative bases too, away from 0
        flip = rng.random(N_BOXES) < 0.5
        box = Interval(np.where(flip, -box.hi, box.lo), np.where(flip, -box.lo, box.hi))
    pts = _samples(box, rng, np.clip(np.zeros((N_BOXES, 1)), box.lo[:, None], box.hi[:, None]))
    vals = pts**n
    enc = iv.pow_int(box, n)
    assert np.all((enc.lo[:, None] <= vals) & (vals <= enc.hi[:, None])), n
    span = vals.max(axis=1) - vals.min(axis=1)
    slope = abs(n) * np.maximum(np.abs(box.lo), np.abs(box.hi)) ** (abs(n) - 1) if n > 0 else 0
    tol = slope * (box.hi - box.lo) / 99 + ROUNDING_REL * np.abs(vals).max(axis=1)
    if n > 0:
        assert np.all(enc.hi - enc.lo <= span + 2 * tol), n


@pytest.mark.parametrize("y", [0.5, 1.5, 2.5, -0.5, -1.7, 1 / 3])
def test_real_power_encloses_range(y):
    rng = np.random.default_rng(int(1000 * abs(y)))
    box = _boxes("pos_away", rng)
    vals = _samples(box, rng) ** y
    enc = iv.pow_real(box, y)
    assert np.all((enc.lo[:, None] <= vals) & (vals <= enc.hi[:, None])), y


def test_sin_cos_exact_range_over_critical_points():
    """Known ranges: sin over [0, pi] is [0, 1]; cos over [-0.1, 2 pi + 0.1] is [-1, 1]; sin over
    [0.1, 0.2] is [sin 0.1, sin 0.2] to a few ulp (no critical point)."""
    s = ie.sin(Interval(np.array([0.0, 0.1]), np.array([np.pi, 0.2])))
    assert s.hi[0] == 1.0 and -1e-15 < s.lo[0] <= 0.0
    assert s.lo[1] <= math.sin(0.1) and abs(s.lo[1] - math.sin(0.1)) < 1e-15
    assert s.hi[1] >= math.sin(0.2) and abs(s.hi[1] - math.sin(0.2)) < 1e-15
    c = ie.cos(Interval(np.array([-0.1, 3.0]), np.array([2 * np.pi + 0.1, 3.2])))
    assert c.lo[0] == -1.0 and c.hi[0] == 1.0
    assert c.lo[1] == -1.0 and c.hi[1] < -0.98  # pi in [3, 3.2]; max at cos(3.2)


def test_conventions_division_by_zero_domain_and_zero_times_inf():
    a = Interval(np.array([1.0, -1.0]), np.array([2.0, 1.0]))
    z = Interval(np.array([-1.0, 0.0]), np.array([1.0, 3.0]))  # both contain 0
    q = iv.div(a, z)
    assert np.all(q.lo == -np.inf) and np.all(q.hi == np.inf)
    r = iv.sqrt(Interval(np.array([-4.0, -2.0]), np.array([4.0, -1.0])))
    assert r.lo[0] == 0.0 and 2.0 <= r.hi[0] < 2.0 + 2e-15  # sqrt over [0, 4], <= 4 ulp out
    assert r.lo[1] == -np.inf and r.hi[1] == np.inf  # undefined everywhere: whole line
    zero = Interval(np.array([0.0]), np.array([0.0]))
    p = iv.mul(zero, Interval(np.array([1.0]), np.array([np.inf])))
    assert p.lo[0] <= 0.0 <= p.hi[0] and np.isfinite(p.lo[0]) and np.isfinite(p.hi[0])
    t = ie.tan(Interval(np.array([1.0]), np.array([2.0])))  # pi/2 inside
    assert t.lo[0] == -np.inf and t.hi[0] == np.inf


def test_interval_constructor_rejects_bad_bounds():
    with pytest.raises(InputError, match="lower bounds must be <= upper"):
        iv.interval([1.0, 2.0], [0.0, 3.0])
    with pytest.raises(InputError, match="NaN"):
        iv.interval([np.nan], [1.0])
    with pytest.raises(InputError, match="one shape"):
        iv.interval([1.0], [1.0, 2.0])


@pytest.mark.parametrize("name", ["add", "sub", "mul", "div", "sqrt", "sq"])
def test_outward_rounding_contains_exact_rational_result(name):
    """Exact rational arithmetic (fractions) on float inputs: round-to-nearest alone would miss the
    exact value about half the time; the outward-rounded enclosure must always contain it."""
    from fractions import Fraction

    rng = np.random.default_rng(zlib.crc32(name.encode()) + 1)
    x = rng.uniform(0.1, 10.0, 300) * rng.choice([-1.0, 1.0], 300)
    y = rng.uniform(0.1, 10.0, 300) * rng.choice([-1.0, 1.0], 300)
    if name == "sqrt":
        x = np.abs(x)
    X, Y = Interval(x, x), Interval(y, y)
    enc = {
        "add": lambda: iv.add(X, Y), "sub": lambda: iv.sub(X, Y), "mul": lambda: iv.mul(X, Y),
        "div": lambda: iv.div(X, Y), "sqrt": lambda: iv.sqrt(X), "sq": lambda: iv.sq(X),
    }[name]()
    rounded_away = 0
    for k in range(x.size):
        fx, fy = Fraction(float(x[k])), Fraction(float(y[k]))
        lo, hi = Fraction(float(enc.lo[k])), Fraction(float(enc.hi[k]))
        if name == "sqrt":  # lo <= sqrt(x) <= hi  <=>  lo^2 <= x <= hi^2 (lo >= 0)
            assert lo * lo <= fx <= hi * hi
            continue
        exact = {"add": fx + fy, "sub": fx - fy, "mul": fx * fy, "div": fx / fy,
                 "sq": fx * fx}[name]
        assert lo <= exact <= hi, (name, x[k], y[k])
        rounded_away += Fraction(float(exact)) != exact
    if name in ("mul", "div", "sq"):
        assert rounded_away > 100  # the test exercises inexact cases
