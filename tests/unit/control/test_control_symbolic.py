"""The CasADi twin of the controller reproduces ``ctrl(q, dq)`` (vpf_sym.control.symbolic).

States are drawn in and around each obstacle's band: band coordinate ``q_n`` inside ``A``, in
``(0, delta)``, within ``1e-3 delta`` of ``Gamma_delta`` and of ``Gamma_delta_d``, beyond the
band, plus points anywhere in an enlarged bounding box; task-space states come from the field
point by inverse kinematics. Velocities are large enough that ``|v_n|`` crosses ``v_sat``.
"""

import dataclasses

import casadi as ca
import numpy as np
import pytest

from vpf_sym.control import Controller, ObstacleSteering, build_controller
from vpf_sym.control._ik import try_inverse_kinematics
from vpf_sym.control.fields import NdLac, OffsetBandField, RadialBandField
from vpf_sym.control.symbolic import (
    SymbolicUnsupportedError,
    build_symbolic_controller,
    local_force,
)
from vpf_sym.exceptions import VpfError
from vpf_sym.scenario import Obstacle, load_scenario
from vpf_sym.scenario.check import check_scenario

# Same formulas and switches on both sides: differences come only from operation order
# (einsum/np.linalg.norm vs SX sums, Pinocchio vs the SX kinematics twin), each ~1 ulp,
# amplified by the fields' Lipschitz constants (table derivatives ~ 1/h ~ 50 per unit band);
# measured <= 4e-15, so 1e-12 leaves a 250x margin and still catches any formula slip.
REL_TOL = 1e-12
N_STATES = 500


def _ctrl(name: str):
    sc = load_scenario(name, check=False)
    return sc, build_controller(sc, check_scenario(sc))


@pytest.fixture(scope="module")
def ur5_variants():
    """Variants of ur5-ball the built-in does not exercise, with the N-D LAC attached by hand
    (same field, PD with gravity, gains; Gamma_T = the half facing the target): the
    projected and the skew LAC with the clamp [9] on, and the N-D blind LAC."""
    sc = load_scenario("ur5-ball", check=False)
    sc = dataclasses.replace(sc, steering=dataclasses.replace(sc.steering, mode="spf"))
    robot = check_scenario(sc)
    spf = build_controller(sc, robot)
    s = spf.steering[0]
    fld = s.field
    c, R = np.asarray(fld.region.center), fld.region.radius
    rng = np.random.default_rng(5)
    dirs = rng.normal(size=(60, 6))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    toward = np.asarray(sc.target) - c
    labels = (dirs @ toward > 0).astype(float)
    xi_r = c + R * toward / np.linalg.norm(toward)
    g = fld.region.normal(xi_r[None])[0]
    b = np.asarray(sc.start) - np.asarray(sc.target)
    b -= (b @ g) * g
    b /= np.linalg.norm(b)
    out = {}
    for cons, skew in (("projected", None), ("skew", np.outer(b, g) - np.outer(g, b))):
        lac = NdLac(xi_r, c - R * g, cons, c + R * dirs, labels, 0.5 * R, 0.05, g=g, skew=skew)
        st = ObstacleSteering(s.obstacle, fld.with_lac(lac), "vpf", s.gains, robot, "joint", 6,
                              None, clamp=True)
        out[cons] = (sc, Controller("vpf", spf.pd, (st,), robot, "joint", 6, None))
    blind = ObstacleSteering(s.obstacle, fld, "blind", s.gains, robot, "joint", 6, None,
                             sense=-1.0, plane=np.stack([g, b]))
    out["blind"] = (sc, Controller("blind", spf.pd, (blind,), robot, "joint", 6, None))
    # a 6-D box (offset field, rounded by rho) with the projected LAC
    box = Obstacle("box", 0.25, lower=tuple(c - 0.2), upper=tuple(c + 0.3), name="box6")
    offset = dataclasses.replace(sc.steering, fields="distance")  # the offset fields here
    sc_box = dataclasses.replace(sc, obstacles=(box,), steering=offset)
    sb = build_controller(sc_box, robot).steering[0]
    foot = np.clip(c + 3.0 * dirs, box.lower, box.upper)
    lac = NdLac(foot[0], foot[1], "projected", foot, labels, 0.5 * R, 0.05,
                g=sb.field.region.normal(foot[:1])[0])
    st = ObstacleSteering(box, sb.field.with_lac(lac), "vpf", sb.gains, robot, "joint", 6, None)
    out["box"] = (sc_box, Controller("vpf", spf.pd, (st,), robot, "joint", 6, None))
    # a 6-D ellipsoid (offset field, Newton nearest point) with the skew LAC
    ell = Obstacle("ellipsoid", 0.2, center=tuple(c), semi_axes=(0.3, 0.2, 0.25, 0.2, 0.3, 0.2),
                   name="ell6")
    sc_ell = dataclasses.replace(sc, obstacles=(ell,), steering=offset)
    se = build_controller(sc_ell, robot).steering[0]
    a = np.asarray(ell.semi_axes)
    lac = NdLac(c + a * g, c - a * g, "skew", c + a * dirs, labels, 0.5 * R, 0.05, g=g,
                skew=np.outer(b, g) - np.outer(g, b))
    st = ObstacleSteering(ell, se.field.with_lac(lac), "vpf", se.gains, robot, "joint", 6, None)
    out["ellipsoid"] = (sc_ell, Controller("vpf", spf.pd, (st,), robot, "joint", 6, None))
    return out


def band_points(steer, rng, m: int) -> np.ndarray:
    """Field points (m, dim) at chosen band coordinates around one obstacle."""
    fld = steer.field
    d, dd = fld.delta, fld.delta_d
    k = m // 6
    q = np.concatenate([
        rng.uniform(-0.3 * d, 0.0, k), rng.uniform(0.0, d, 2 * k),
        d * (1.0 + 1e-3 * rng.uniform(-1, 1, k)), dd + 1e-3 * d * rng.uniform(-1, 1, k),
        rng.uniform(d, 1.5 * d, m - 5 * k),
    ])
    if isinstance(fld, RadialBandField):
        u = rng.normal(size=(m, fld.dim))
        u /= np.linalg.norm(u, axis=1)[:, None]
        x = np.asarray(fld.region.center) + (fld.region.radius + q)[:, None] * u
    elif isinstance(fld, OffsetBandField) and hasattr(fld.region, "semi_axes"):
        a, c = np.asarray(fld.region.semi_axes), np.asarray(fld.region.center)
        u = rng.normal(size=(m, fld.dim))
        p = c + a * u / np.linalg.norm(u, axis=1)[:, None]  # on the surface
        nrm = (p - c) / a**2
        x = p + (fld.rho + q)[:, None] * nrm / np.linalg.norm(nrm, axis=1)[:, None]
    elif isinstance(fld, OffsetBandField):  # off a random face point along its normal
        lo, hi = np.asarray(fld.region.lower), np.asarray(fld.region.upper)
        x = rng.uniform(lo, hi, (m, fld.dim))
        axis, side = rng.integers(0, fld.dim, m), rng.integers(0, 2, m)
        x[np.arange(m), axis] = np.where(side == 1, hi[axis] + fld.rho + q,
                                         lo[axis] - fld.rho - q)
    else:
        x = fld.curve.point(rng.uniform(0.0, fld.curve.period, m), q)
    lo, hi = steer.bbox
    mid, half = 0.5 * (lo + hi), 0.75 * (hi - lo)
    box = mid + half * rng.uniform(-1, 1, (m // 5, fld.dim))
    return np.concatenate([x, box])


def states(sc, ctrl, rng, per_obstacle: int):
    """Joint states (q, dq) whose field points are :func:`band_points` of each obstacle."""
    qs = []
    for s in ctrl.steering:
        for x in band_points(s, rng, per_obstacle):
            if ctrl.space == "joint":
                qs.append(x)
                continue
            q = try_inverse_kinematics(ctrl.robot, x, sc.start, ctrl.dim, ctrl.frame)
            if q is not None:
                qs.append(q)
    qs = np.array(qs)
    return qs, rng.normal(scale=0.6, size=qs.shape)


def _errors(ctrl, f, floc, qs, dqs):
    """Max over states of ``|du| / (|u_g| + |u_l|)`` and ``|du_l| / (|J| max|F|)``; the
    count of states in some band; the count where exactly one side is zero."""
    worst, worst_loc, active, zero_mismatch = 0.0, 0.0, 0, 0
    fmax = max([s.max_force for s in ctrl.steering] + [1e-300])
    for q, dq in zip(qs, dqs, strict=True):
        u = ctrl(q, dq)
        ul = ctrl.local(q, dq)
        us = np.asarray(f(q, dq)).ravel()
        uls = np.asarray(floc(q, dq)).ravel()
        ug = ctrl.pd(q, dq)
        worst = max(worst, np.max(np.abs(us - u)) / (np.max(np.abs(ug)) + np.max(np.abs(ul))))
        J = np.eye(len(q)) if ctrl.space == "joint" else ctrl.robot.jacobian(q)[: ctrl.dim]
        worst_loc = max(worst_loc, np.max(np.abs(uls - ul)) / (fmax * np.max(np.abs(J))))
        active += bool(np.any(ul != 0))
        zero_mismatch += bool(np.all(ul == 0)) != bool(np.all(uls == 0))
    return worst, worst_loc, active, zero_mismatch


def _local_fn(ctrl):
    n = ctrl.robot.nq
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    return ca.Function("ul", [q, dq], [local_force(ctrl, q, dq)])


def _check(sc, ctrl, seed):
    rng = np.random.default_rng(seed)
    per = int(np.ceil(1.3 * N_STATES / len(ctrl.steering)))
    qs, dqs = states(sc, ctrl, rng, per)
    assert len(qs) >= N_STATES, f"only {len(qs)} reachable states"
    f = build_symbolic_controller(ctrl)
    assert f.name() == "u" and f.name_in() == ["q", "dq"] and f.name_out() == ["u"]
    worst, worst_loc, active, mismatch = _errors(ctrl, f, _local_fn(ctrl), qs, dqs)
    print(f"{sc.name} {ctrl.mode}: {len(qs)} states, {active} in a band, total {worst:.1e}, "
          f"steering {worst_loc:.1e}")
    assert worst <= REL_TOL, f"{sc.name}: total relative error {worst:.2e}"
    assert worst_loc <= REL_TOL, f"{sc.name}: steering relative error {worst_loc:.2e}"
    assert mismatch == 0, f"{sc.name}: {mismatch} states with u_l = 0 on one side only"
    assert active >= 0.3 * len(qs), f"{sc.name}: only {active} states in a band"
    assert active <= 0.9 * len(qs), f"{sc.name}: {active} states in a band, too few outside"


@pytest.mark.parametrize("seed, name", [(6, "paper-fig6"), (7, "paper-fig7"), (8, "paper-fig8"),
                                        (9, "ur5-ball")])
def test_twin_matches_builtin_controllers(seed, name):
    sc, ctrl = _ctrl(name)
    _check(sc, ctrl, seed)


@pytest.mark.parametrize("variant", ["projected", "skew", "blind", "box", "ellipsoid"])
def test_twin_matches_ur5_ball_variants(ur5_variants, variant):
    sc, ctrl = ur5_variants[variant]
    _check(sc, ctrl, seed=len(variant))


@pytest.mark.parametrize("seed, mode", [(21, "blind"), (22, "vpf")])
def test_twin_matches_planar_ellipse(seed, mode):
    """fig6's arm round a 2-D ellipse: Newton projection, periodic tables, np.interp LAC."""
    sc = load_scenario("paper-fig6", check=False)
    ell = Obstacle("ellipsoid", 0.3, center=(1.8, 1.0), semi_axes=(0.6, 0.25), name="ell")
    sc = dataclasses.replace(sc, name=f"ellipse-{mode}", obstacles=(ell,),
                             steering=dataclasses.replace(sc.steering, mode=mode))
    _check(sc, build_controller(sc, check_scenario(sc)), seed)


def test_free_mode_is_the_pd():
    sc, ctrl = _ctrl("paper-fig5")
    f = build_symbolic_controller(ctrl)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, dq = rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_array_equal(np.asarray(f(q, dq)).ravel(), ctrl(q, dq))


def test_unsupported_parts_raise_one_line(ur5_variants):
    from scipy.interpolate import RectBivariateSpline

    _, ctrl = ur5_variants["projected"]
    with pytest.raises(SymbolicUnsupportedError, match="control method 'apf'") as e:
        build_symbolic_controller(dataclasses.replace(ctrl, mode="apf"))
    assert isinstance(e.value, VpfError) and "\n" not in str(e.value)
    steer = dataclasses.replace(ctrl.steering[0], mode="apf")
    with pytest.raises(SymbolicUnsupportedError, match="steering mode 'apf'"):
        build_symbolic_controller(dataclasses.replace(ctrl, steering=(steer,)))
    # a planar field whose table is not a PiecewiseGrid (e.g. a scipy spline) is named
    _, fig6 = _ctrl("paper-fig6")
    s = fig6.steering[0]
    spl = RectBivariateSpline(np.arange(5.0), np.arange(4.0), np.ones((5, 4)))
    fld = dataclasses.replace(s.field, grid1=spl)
    with pytest.raises(SymbolicUnsupportedError, match="RectBivariateSpline"):
        build_symbolic_controller(dataclasses.replace(
            fig6, steering=(dataclasses.replace(s, field=fld),)))


@pytest.mark.parametrize("kx, ky", [(3, 3), (1, 3), (3, 1)])
def test_rect_spline_twin_matches_scipy(kx, ky):
    """SX de Boor evaluation of a scipy RectBivariateSpline (tables stored as splines): same
    FITPACK recursion, so values agree to rounding; derivatives by SX differentiation agree to
    rounding of the (different but exact) derivative formula: both within REL_TOL of the
    data scale. Points include grid lines (knots) and points outside the box (clamped)."""
    from scipy.interpolate import RectBivariateSpline

    from vpf_sym.control._sx_fields import rect_spline

    rng = np.random.default_rng(kx + 10 * ky)
    xg, yg = np.linspace(0.0, 1.0, 11), np.sort(rng.uniform(0.0, 2.0, 8))
    spl = RectBivariateSpline(xg, yg, rng.normal(size=(11, 8)), kx=kx, ky=ky)
    X = ca.SX.sym("x", 2)
    e = rect_spline(spl, X[0], X[1], "t")
    f = ca.Function("f", [X], [e, ca.jacobian(e, X)])
    pts = rng.uniform([-0.2, yg[0] - 0.2], [1.2, yg[-1] + 0.2], (400, 2))
    pts[:40, 0] = xg[rng.integers(0, 11, 40)]
    pts[40:80, 1] = yg[rng.integers(0, 8, 40)]
    vals = np.array([float(f(p)[0]) for p in pts])
    scale = np.max(np.abs(spl.get_coeffs()))
    ref = spl.ev(pts[:, 0], pts[:, 1])
    assert np.max(np.abs(vals - ref)) <= REL_TOL * scale
    inside = ((pts[:, 0] > 0) & (pts[:, 0] < 1) & (pts[:, 1] > yg[0]) & (pts[:, 1] < yg[-1])
              & ~np.isin(pts[:, 0], xg) & ~np.isin(pts[:, 1], yg))
    grads = np.array([np.asarray(f(p)[1]).ravel() for p in pts[inside]])
    h = min(np.min(np.diff(xg)), np.min(np.diff(yg)))  # derivatives scale like 1/h
    for axis, (dx, dy) in enumerate(((1, 0), (0, 1))):
        if (kx, ky)[axis] < 2:  # FITPACK's pardeu needs order < degree
            continue
        ref_d = spl(pts[inside, 0], pts[inside, 1], dx=dx, dy=dy, grid=False)
        assert np.max(np.abs(grads[:, axis] - ref_d)) <= REL_TOL * scale / h


def test_planar_one_point_sample_at_piece_breaks_matches_the_batch_path_and_the_twin():
    """On the normal through a line/arc break the nearest-piece search ties; the one-point path
    and the twin must then use the curvature of the piece the table uses (breaks to the right)
    as the batch path does, not the first nearest piece's (which scaled d/ds by the other
    piece's metric: up to 10.6 deg in Q_n within ~1e-8 of a break, helper D, session 6)."""
    from vpf_sym.control._curve2d import ArcLineCurve
    from vpf_sym.control._sx_fields import planar_sample

    _, ctrl = _ctrl("paper-fig7")
    fld = ctrl.steering[0].field
    crv = fld.curve
    assert isinstance(crv, ArcLineCurve)
    mixed = [k for k in range(len(crv.kinds))
             if crv.kinds[k] != crv.kinds[(k + 1) % len(crv.kinds)]]
    assert mixed  # the slab's rounded box: lines and arcs alternate
    qs = np.linspace(0.05, 0.95, 7) * fld.delta
    pts = np.array([crv.point(np.array([crv.breaks[k + 1] % crv.period]), np.array([q]))[0]
                    for k in mixed for q in qs])
    x = ca.SX.sym("x", 2)
    sx = planar_sample(fld, x, "t")
    qn_sx = ca.Function("qn", [x], [sx.Qn])
    worst = 0.0
    for p in pts:
        one = fld.sample(p[None]).Qn[0]
        batch = fld.sample(np.stack([p, p])).Qn[0]
        twin = np.asarray(qn_sx(p)).ravel()
        worst = max(worst, np.abs(one - batch).max(), np.abs(twin - one).max())
    assert worst <= REL_TOL, f"Q_n at breaks: one-point / batch / twin differ by {worst:.2e}"
