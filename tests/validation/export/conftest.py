"""Shared export-test fixture: compile an exported controller and call it through ctypes."""

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from vpf_sym.control import _spatial_nd
from vpf_sym.control._lean_export import DATA_FILE
from vpf_sym.control.fields import C_V1N
from vpf_sym.control.obstacles import Box
from vpf_sym.control.symbolic import export_controller

CC = shutil.which("gcc")
FAST_OPT = "-O0"  # for the ~2 MB files of tabulated N-D fields: 5x faster to compile than -O2
# (5.5 s against 27 s for the 4-D box file at load 3) and the same IEEE double arithmetic: no
# -ffast-math, and the x86-64 baseline has no FMA to contract into (-ffp-contract needs -mfma)


class CController:
    """ctypes wrapper of an exported ``vpf_u`` (double, long long casadi_int); ``tables``:
    the data file of a lean export, loaded by its ``vpf_init`` (must return 0)."""

    def __init__(self, so, n: int, tables=None):
        self.lib = ctypes.CDLL(str(so))
        if tables is not None:
            assert self.lib.vpf_init(str(tables).encode()) == 0, f"vpf_init({tables})"
        ll = ctypes.c_longlong
        sz = [ll(), ll(), ll(), ll()]
        assert self.lib.vpf_u_work(*[ctypes.byref(s) for s in sz]) == 0
        self.n = n
        self.iw = (ll * max(sz[2].value, 1))()
        self.w = (ctypes.c_double * max(sz[3].value, 1))()
        self.arg = (ctypes.POINTER(ctypes.c_double) * max(sz[0].value, 2))()
        self.res = (ctypes.POINTER(ctypes.c_double) * max(sz[1].value, 1))()

    def __call__(self, q, dq) -> np.ndarray:
        dbl = ctypes.c_double * self.n
        qa, dqa, ua = dbl(*q), dbl(*dq), dbl()
        self.arg[0] = ctypes.cast(qa, ctypes.POINTER(ctypes.c_double))
        self.arg[1] = ctypes.cast(dqa, ctypes.POINTER(ctypes.c_double))
        self.res[0] = ctypes.cast(ua, ctypes.POINTER(ctypes.c_double))
        assert self.lib.vpf_u(self.arg, self.res, self.iw, self.w, 0) == 0
        return np.array(ua[:])


@pytest.fixture
def c_controller():
    """The :class:`CController` class (``(so, n, tables=None)``), for tests that compile
    themselves."""
    return CController


@pytest.fixture
def compiled():
    """``compiled(ctrl, out_dir, fast=False) -> CController``: export ``ctrl``'s C code to
    ``out_dir``, build it with the system C compiler (``-O2 -shared -fPIC`` as the README says;
    ``fast``: :data:`FAST_OPT`, for the large table files) and load it (and its table data
    file, for a lean N >= 5 export)."""
    if CC is None:
        pytest.skip("no system C compiler (gcc)")

    def build(ctrl, out, fast: bool = False):
        c_file = export_controller(ctrl, out)
        so = out / "libvpf_controller.so"
        opt = FAST_OPT if fast else "-O2"
        subprocess.run([CC, opt, "-shared", "-fPIC", str(c_file), "-o", str(so), "-lm"],
                       check=True, capture_output=True)
        tables = out / DATA_FILE
        return CController(so, ctrl.robot.nq, tables if tables.is_file() else None)

    return build


@pytest.fixture
def band_states():
    """``band_states(steer, rng, n_states, n_inside) -> (xs, vs)``: points with band coordinates
    -0.3 .. 1.2 delta (rejection sampling in the band's bounding box: faces, rounded edges and
    corners in proportion), ``n_inside`` of them inside the obstacle; velocities ~0.6."""

    def draw(steer, rng, n_states: int, n_inside: int):
        fld = steer.field
        lo, hi = steer.bbox
        xs, inside = [], 0
        while len(xs) < n_states:
            p = rng.uniform(lo, hi)
            q = fld.signed_distance(p[None])[0]
            deep = bool(fld.region.contains(p[None])[0])
            if -0.3 * fld.delta <= q <= 1.2 * fld.delta and not deep or deep and inside < n_inside:
                xs.append(p)
                inside += deep
        xs = np.array(xs)
        return xs, rng.normal(scale=0.6, size=xs.shape)

    return draw


@pytest.fixture
def assert_sample_matches():
    """``assert_sample_matches(fn, fld, xs, tol)``: the SX sample function
    ``fn(x) -> (q, Qn, V2n, V2t, Qt, chi_T)`` equals ``fld.sample`` at every point of ``xs``
    to ``tol`` relative to ``max(1, |numeric|)``."""

    def check(fn, fld, xs, tol: float):
        for p in xs:
            num = fld.sample(p[None])
            ref = [num.q, num.Qn[0], num.V2n, num.V2t, num.Qt[0], num.chi_T]
            names = ("q", "Qn", "V2n", "V2t", "Qt", "chi_T")
            for name, a, b in zip(names, fn(p), ref, strict=True):
                a = np.array(a).ravel()
                assert np.allclose(a, b, rtol=0, atol=tol * max(1.0, np.max(np.abs(b)))), \
                    f"{name} at {p}: SX {a} vs numeric {b}"

    return check


class _StandIn:
    """Stand-in for a BEM solution: ``represent`` returns a smooth even field, ``top`` at
    ``q_n = q0`` and 0 at ``q1`` (``V1n``: C on Gamma, 0 on Gamma_delta; ``V2n``: 1 on
    Gamma_delta_d), with a bump that varies along the band."""

    def __init__(self, region, rho, q0, q1, top):
        self.region, self.rho, self.q0, self.q1, self.top = region, rho, q0, q1, top
        self.c = (0.5 * (np.asarray(region.lower) + np.asarray(region.upper))
                  if isinstance(region, Box) else np.asarray(region.center))

    def represent(self, x, gradient=False):
        q = self.region.closest(x)[0] - self.rho
        t = (q - self.q0) / (self.q1 - self.q0)
        p = np.array([1.0, 2.0, -1.0, 0.5, 1.5])[: x.shape[1]]
        bump = 0.1 * np.sin(np.pi * t) * np.sum(p * (x - self.c) ** 2, axis=1)
        return self.top * (1.0 - t) + bump, None


def _standin_build(region, delta, delta_d, rho, key=()):
    """``build_nd_field`` with the stand-in solution in place of the two BEM solves (the
    shipped chart, levels and table fill ``SPARSE[N]``)."""
    S = _spatial_nd
    ch, _, kappa = S._chart_and_maps(region, delta, rho)
    kappa += S.GRADING * delta
    sp = S.SPARSE[region.dim]
    F1 = S._table(_StandIn(region, rho, 0.0, delta, C_V1N), ch,
                  S._qlevels(S.NQ, 0.0, delta, kappa), C_V1N, sp)
    F2 = S._table(_StandIn(region, rho, delta_d, delta, 1.0), ch,
                  S._qlevels(S.NQ2, delta_d, delta, kappa + delta_d), 1.0, sp)
    return S.NdSpatialBandField(region, delta, delta_d, rho, ch, F1, F2, kappa,
                                kappa + delta_d, None, None, key=key)


@pytest.fixture(scope="session")
def standin_build():
    """A ``build_nd_field`` replacement (same signature) that tabulates a smooth stand-in
    instead of solving the BEM problems: for export tests of N-D table fields, which compare
    code paths on the same tables, not the field against the BEM."""
    return _standin_build
