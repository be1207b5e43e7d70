"""Symbolic BPPC/BLAC conditions in CasADi SX, from the robot's symbolic twin (MATH.md §4, §6, §9).

For one obstacle, in the field space ``x`` (joint space: ``x = q``; task space: ``x = fk(q)`` cut
to the field dimension, ``J = dx/dq`` square, a field velocity ``v`` gives ``dq = J^-1 v``):

.. math::

    f_x = J D^{-1}(u_g - c - g) + \\dot J \\dot q,\\quad m = e_n^\\top J D^{-1} J^\\top e_n,\\quad
    \\phi_n = e_n^\\top f_x + v^\\top \\nabla^2 q_n\\, v \\qquad\\text{(MATH.md [7], [18])}

with ``u_g = -K_p (q - q_d) - K_d \\dot q (+ g)`` ([2]).

**Exact box parametrisation of the inner band.** ``Gamma`` is the obstacle inflated by ``rho``
(the control layer's rounding of boxes), ``q_n = dist(x, A) - rho``. The signed distance of a box
is smooth only piecewise, so the inner band ``{0 <= q_n <= delta_d}`` is split into the cells of
the nearest feature (faces, edges, corners; ``3^N - 1`` of them), and each cell is written as the
image of boxes of parameters ``y = (t, ...)`` with ``q_n = t`` in ``[0, delta_d]``:

- face ``s_i e_i``: ``x_i = b_i + s_i (rho + t)``, the other coordinates over the face;
- a feature with clamped coordinates ``I``: ``x_I = corner_I + s_I (rho + t) u``, ``u = w / |w|``
  with ``w`` on the outer faces of ``[0, 1]^{|I|}`` (one root box per face), the free
  coordinates over the feature; ``e_n = s_I u``, ``grad^2 q_n = (I - e_n e_n^T) / (rho + t)``;
- a ball: ``x = c + (R + t) w / |w|``, ``w`` on the faces of ``[-1, 1]^N``.

No constraint is left, so branch-and-bound never meets boxes that straddle the band's edge.
In joint space every term with ``D^-1`` is a residual form of :mod:`~vpf_sym.certify.quadform`
(Rayleigh lower bound of ``m``, centre-preconditioned remainders; ``-phi_n`` also in closed form
over the velocity ball, :mod:`~vpf_sym.certify.velocity_sup`), not the symbolic LU of
``ca.solve`` (whose interval pivots contain 0 for the 6x6 inertia of the ur5, which made every
bound infinite).
Task space needs ``q`` from ``x``: a closed-form inverse kinematics (the polar arm:
``theta = atan2(x_2, x_1)``, ``r = |x|``); other task-space robots are refused.

BLAC (2-D field space, MATH.md [10]-[12], free normal motion): on ``Gamma`` (``t = 0``) with
tangent ``tau = R_90 e_n``, ``B = tau^T Lambda^-1 tau`` and the rest drift
``f_t = tau^T f_x(q, 0)``; in the one-dimensional chart
``Xi_dot = |xi - xi_r| (sign(xi - xi_r) f_t - alpha_2 B)``, negative off ``xi_r`` when
``mu = alpha_2 B - |f_t| > 0``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from vpf_sym.certify.sets import BallParametrization, ball_parametrization
from vpf_sym.certify.solve_form import SolveFormFunction
from vpf_sym.certify.sx_interval import IntervalFunction
from vpf_sym.exceptions import CertificationError

__all__ = ["Cell", "ObstacleConditions", "build_conditions"]

# A scalar condition: an SX Function, or (joint space) a D^-1 form with its own enclosures;
# both are called like a casadi.Function for float values.
Scalar = ca.Function | IntervalFunction


@dataclass(frozen=True)
class Cell:
    """One smooth piece of the inner band, as the image of root boxes of parameters ``y``.

    Attributes:
        name: e.g. "face +y", "corner -x, +y", "ball".
        y_lower, y_upper: (k, ny) root boxes of ``y``; ``y[0] = t = q_n`` in ``[0, delta_d]``.
        neg_phi: ``z = (y, p) -> -phi_n`` (``p``: velocity-ball parameters). In joint space
            a :class:`SolveFormFunction` whose ``velocity_sup`` is its sup over the ball as a
            function of ``y``; the other joint-space conditions are residual forms.
        m: ``y -> m``; q: ``y -> q``; x: ``y -> x``.
        coupling: ``y -> |P_n Lambda^-1 e_n|^2`` (squared: smooth where it vanishes, as for a
            point mass); its root bounds the normal acceleration per unit tangential force.
        blac_B, blac_ft: ``y -> B``, ``y -> f_t`` (2-D field space only, else None).
        rest_phi: ``y -> e_n^T f_x(q, 0)`` (normal drift at rest).
        blac_force: ``y -> tau^T J^-T (u_g(q, 0) - g)`` (2-D only): the tangential
            generalised force of the PD at rest, for the force form of the energy argument
            (MATH.md §6); blac_lmax: ``y -> lambda_max(Lambda)`` (2-D only), for the
            conservative form of [12].
    """

    name: str
    y_lower: np.ndarray
    y_upper: np.ndarray
    neg_phi: Scalar
    m: Scalar
    q: ca.Function
    x: ca.Function
    coupling: Scalar
    blac_B: Scalar | None
    blac_ft: Scalar | None
    rest_phi: Scalar
    blac_force: Scalar | None = None
    blac_lmax: Scalar | None = None

    def roots(self, t_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Root boxes of ``y`` with ``t`` in ``[0, t_max]`` (``t_max = 0``: ``Gamma`` itself)."""
        lo, hi = self.y_lower.copy(), self.y_upper.copy()
        hi[:, 0] = t_max
        return lo, hi


@dataclass(frozen=True)
class ObstacleConditions:
    """Everything to bound for one obstacle.

    Attributes:
        name: obstacle name. delta, delta_d, rho: band width, inner width, rounding of ``A``.
        space: "task" | "joint"; dim: field dimension; nq: joints.
        v_bar: declared speed bound [field units/s]; ball: its box parametrisation.
        cells: the smooth pieces of the inner band.
    """

    name: str
    delta: float
    delta_d: float
    rho: float
    space: str
    dim: int
    nq: int
    v_bar: float
    ball: BallParametrization
    cells: tuple[Cell, ...]

    def z_roots(self, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
        """Root boxes of ``z = (y, p)`` for the velocity-dependent conditions of ``cell``."""
        ylo, yhi = cell.roots(self.delta_d)
        blo, bhi = self.ball.lower, self.ball.upper
        lo = np.hstack([np.repeat(ylo, len(blo), axis=0), np.tile(blo, (len(ylo), 1))])
        hi = np.hstack([np.repeat(yhi, len(bhi), axis=0), np.tile(bhi, (len(yhi), 1))])
        return lo, hi


def _sphere_faces(k: int, positive: bool) -> tuple[np.ndarray, np.ndarray]:
    """Root boxes (faces, k) of ``w`` on the outer faces of ``[0,1]^k`` (or ``[-1,1]^k``)."""
    low = 0.0 if positive else -1.0
    los, his = [], []
    for axis in range(k):
        for sgn in ((1.0,) if positive else (-1.0, 1.0)):
            lo, hi = np.full(k, low), np.ones(k)
            lo[axis] = hi[axis] = sgn
            los.append(lo)
            his.append(hi)
    return np.array(los), np.array(his)


def _box_cells(lower: np.ndarray, upper: np.ndarray, rho: float):
    """Yield (name, y symbol, x(y), e_n(y), H(y), y roots) for every feature of a box."""
    n = lower.size
    axes = "xyzuvw"
    for signs in itertools.product((-1, 0, 1), repeat=n):
        s = np.array(signs)
        clamped = np.flatnonzero(s)
        if clamped.size == 0:
            continue
        free = np.flatnonzero(s == 0)
        k = clamped.size
        label = ", ".join(f"{'+' if s[i] > 0 else '-'}{axes[i] if n <= 6 else i}" for i in clamped)
        kind = "face" if k == 1 else ("corner" if k == n else "edge")
        corner = np.where(s > 0, upper, lower)
        t = ca.SX.sym("t")
        if k == 1:
            w = ca.SX(0, 1)
            u = ca.SX.ones(1)
            wlo, whi = np.zeros((1, 0)), np.zeros((1, 0))
        else:
            w = ca.SX.sym("w", k)
            u = w / ca.norm_2(w)
            wlo, whi = _sphere_faces(k, positive=True)
        xf = ca.SX.sym("xf", free.size)
        x: list = [None] * n
        e: list = [ca.SX(0)] * n
        for j, i in enumerate(clamped):
            x[i] = corner[i] + s[i] * (rho + t) * u[j]
            e[i] = s[i] * u[j]
        for j, i in enumerate(free):
            x[i] = xf[j]
        x_sx, e_sx = ca.vertcat(*x), ca.vertcat(*e)
        H = (ca.SX.eye(n) * ca.vertcat(*[1.0 if i in clamped else 0.0 for i in range(n)])
             - e_sx @ e_sx.T) / (rho + t) if k > 1 else ca.SX.zeros(n, n)
        y = ca.vertcat(t, w, xf)
        nroot = wlo.shape[0]
        ylo = np.hstack([np.zeros((nroot, 1)), wlo, np.tile(lower[free], (nroot, 1))])
        yhi = np.hstack([np.zeros((nroot, 1)), whi, np.tile(upper[free], (nroot, 1))])
        yield f"{kind} {label}", y, x_sx, e_sx, H, ylo, yhi


def _ball_cell(center: np.ndarray, radius: float):
    n = center.size
    t = ca.SX.sym("t")
    w = ca.SX.sym("w", n)
    u = w / ca.norm_2(w)
    x = center + (radius + t) * u
    H = (ca.SX.eye(n) - u @ u.T) / (radius + t)
    wlo, whi = _sphere_faces(n, positive=False)
    nroot = wlo.shape[0]
    yield ("ball", ca.vertcat(t, w), x, u, H, np.hstack([np.zeros((nroot, 1)), wlo]),
           np.hstack([np.zeros((nroot, 1)), whi]))


def _inverse_kinematics(robot, sym, x: ca.SX, dim: int) -> ca.SX:
    """Closed-form ``q(x)`` for task-space certification (the polar arm), checked against fk.

    Raises:
        CertificationError: no closed form for this robot.
    """
    if robot.nq == 2 and dim == 2 and robot.name == "polar":
        xs = ca.SX.sym("x", 2)
        ik = ca.Function("ik", [xs], [ca.vertcat(ca.atan2(xs[1], xs[0]), ca.norm_2(xs))])
        rng = np.random.default_rng(0)
        for _ in range(5):
            qq = np.array([rng.uniform(-3.0, 3.0), rng.uniform(0.5, 4.0)])
            xx = np.asarray(sym.fk(qq)).ravel()[:2]
            if not np.allclose(np.asarray(ik(xx)).ravel(), qq, atol=1e-9):
                break
        else:
            return ik(x)
    raise CertificationError(
        f"task-space certification needs a closed-form inverse kinematics, available for the "
        f"polar arm only, not '{robot.name}': certify a joint-space scenario (space = 'joint')"
    )


def _joint_cell(label, y, z, x, e_n, H, v, D, force, force0, ylo, yhi, Dq,
                velocity=None) -> Cell:
    """A joint-space cell (``q = x``, ``Lambda^-1 = D^-1``): every ``D^-1`` term of ``y`` is a
    residual form of :mod:`~vpf_sym.certify.quadform` (no inverse in the bounded expression;
    symbolic pivots blow up for 6 joints). ``neg_phi`` of ``z`` keeps the interval-inverse
    :class:`~vpf_sym.certify.solve_form.SolveFormFunction`; with ``velocity = (kd, c(q, v),
    v_bar)`` it also carries ``velocity_sup``, its sup over the velocity ball as a function of
    ``y`` (:mod:`~vpf_sym.certify.velocity_sup`), which the certifier bounds instead."""
    from vpf_sym.certify.normform import NormForm
    from vpf_sym.certify.quadform import BilinearForm, RayleighForm
    from vpf_sym.certify.velocity_sup import VelocityBallSup

    n = D.shape[0]
    M = ca.SX.sym("Minv", n, n)
    blac_B = blac_ft = None
    if n == 2:
        tau = ca.vertcat(-e_n[1], e_n[0])
        blac_B = RayleighForm(y, D, tau, "B", Dq=Dq)
        blac_ft = BilinearForm(y, D, tau, force0, "f_t", Dq=Dq)
    neg_phi = SolveFormFunction(z, D, M, -(ca.dot(e_n, M @ force) + ca.bilin(H, v, v)),
                                "neg_phi", Dq=Dq)
    if velocity is not None:
        kd, coriolis, v_bar = velocity
        neg_phi.velocity_sup = VelocityBallSup(y, x, e_n, D, force0, kd, coriolis, H, v_bar,
                                               Dq=Dq)
    return Cell(
        name=label, y_lower=ylo, y_upper=yhi,
        neg_phi=neg_phi,
        m=RayleighForm(y, D, e_n, "m", Dq=Dq),
        q=ca.Function("q", [y], [x]),
        x=ca.Function("x", [y], [x]),
        coupling=NormForm(y, D, e_n, ca.SX.eye(n) - e_n @ e_n.T, "coupling2", Dq=Dq,
                          tangent=True),  # e_n is a unit vector: P_n its tangent projector
        blac_B=blac_B, blac_ft=blac_ft,
        rest_phi=BilinearForm(y, D, e_n, force0, "phi_rest", Dq=Dq),
        blac_force=None if n != 2 else ca.Function("F_t", [y], [ca.dot(
            ca.vertcat(-e_n[1], e_n[0]), force0)]),
        blac_lmax=None if n != 2 else ca.Function("lmax", [y], [_lambda_max2(D)]),
    )


def _lambda_max2(A) -> ca.SX:
    """Upper bound of the largest eigenvalue of a symmetric 2x2 ``A``:
    ``tr/2 + sqrt((a - d)^2/4 + b^2 + 1e-24)`` (exceeds it by <= 1e-12; the floor keeps the
    gradient finite where the eigenvalues coincide, e.g. the point-mass ``Lambda = M I``)."""
    return 0.5 * (A[0, 0] + A[1, 1]) + ca.sqrt(
        0.25 * (A[0, 0] - A[1, 1]) ** 2 + A[0, 1] ** 2 + 1e-24)


def build_conditions(scenario, robot, obstacle, v_bar: float) -> ObstacleConditions:
    """Build the symbolic conditions of ``obstacle`` (one of ``scenario.obstacles``).

    Args:
        scenario: the scenario (PD gains, target, space, frame).
        robot: its robot (``symbolic()``).
        obstacle: the obstacle.
        v_bar: declared speed bound in the band [field units/s], finite and > 0.

    Raises:
        CertificationError: unsupported shape or robot, bad speed bound.
        GeometryError: bad band parameters.
    """
    from vpf_sym.control.bands import ROUNDING, band_params, band_region
    from vpf_sym.control.obstacles import Ball, Box

    dim, nq, space = scenario.field_dim, robot.nq, scenario.space
    name = obstacle.name or obstacle.shape
    delta, delta_d = band_params(obstacle)
    region = band_region(obstacle, dim)
    ball = ball_parametrization(dim, v_bar)
    sym = robot.symbolic(scenario.frame)
    kp = np.broadcast_to(np.asarray(scenario.pd.kp, dtype=float), (nq,))
    kd = np.broadcast_to(np.asarray(scenario.pd.kd, dtype=float), (nq,))
    qd = np.asarray(scenario.target, dtype=float)
    gc = scenario.pd.gravity_compensation

    if isinstance(region, Ball):
        rho = 0.0
        pieces = _ball_cell(np.asarray(region.center, float), float(region.radius))
    elif isinstance(region, Box):
        rho = ROUNDING * delta
        pieces = _box_cells(np.asarray(region.lower, float), np.asarray(region.upper, float), rho)
    else:
        raise CertificationError(
            f"obstacle '{name}': the rigorous certifier supports box and ball obstacles, not "
            f"'{obstacle.shape}'"
        )
    cells = []
    for label, y, x, e_n, H, ylo, yhi in pieces:
        p = ball.p
        v = ball.v
        z = ca.vertcat(y, p)
        if space == "task":
            q = _inverse_kinematics(robot, sym, x, dim)
            J = sym.jacobian(q)[:dim, :]
            dq = ca.solve(J, v)
        else:
            q, J, dq = x, ca.SX.eye(nq), v
        D, g = sym.D(q), sym.g(q)
        c = sym.c(q, dq)
        ug = -kp * (q - qd) - kd * dq + (g if gc else 0)
        ug0 = -kp * (q - qd) + (g if gc else 0)
        if space == "joint":
            qs = ca.SX.sym("qs", nq)
            cells.append(_joint_cell(label, y, z, x, e_n, H, v, D, ug - c - g, ug0 - g, ylo, yhi,
                                     (qs, sym.D(qs), x), velocity=(kd, sym.c, v_bar)))
            continue
        lam_inv = J @ ca.solve(D, J.T)
        f_x = J @ ca.solve(D, ug - c - g)
        if space == "task":  # + Jdot dq, with Jdot = sum_k dJ/dq_k dq_k
            qs, dqs = ca.SX.sym("qs", nq), ca.SX.sym("dqs", nq)
            Js = sym.jacobian(qs)[:dim, :]
            jdot = ca.Function("jdot_dq", [qs, dqs], [ca.jacobian(Js @ dqs, qs) @ dqs])
            f_x = f_x + jdot(q, dq)
        f_x0 = J @ ca.solve(D, ug0 - g)
        phi = ca.dot(e_n, f_x) + ca.bilin(H, v, v)
        le = lam_inv @ e_n
        blac_B = blac_ft = blac_force = blac_lmax = None
        if dim == 2:
            tau = ca.vertcat(-e_n[1], e_n[0])
            blac_B = ca.Function("B", [y], [ca.bilin(lam_inv, tau, tau)])
            blac_ft = ca.Function("f_t", [y], [ca.dot(tau, f_x0)])
            # Lambda = J^-T D J^-1 (J square here): the field-space force of the PD at rest
            blac_force = ca.Function("F_t", [y], [ca.dot(tau, ca.solve(J.T, ug0 - g))])
            jinv = ca.solve(J, ca.SX.eye(dim))
            blac_lmax = ca.Function("lmax", [y], [_lambda_max2(jinv.T @ D @ jinv)])
        cells.append(Cell(
            name=label, y_lower=ylo, y_upper=yhi,
            neg_phi=ca.Function("neg_phi", [z], [-phi]),
            m=ca.Function("m", [y], [ca.bilin(lam_inv, e_n, e_n)]),
            q=ca.Function("q", [y], [q]),
            x=ca.Function("x", [y], [x]),
            coupling=ca.Function("coupling2", [y], [ca.sumsqr(le - ca.dot(e_n, le) * e_n)]),
            blac_B=blac_B, blac_ft=blac_ft,
            rest_phi=ca.Function("phi_rest", [y], [ca.dot(e_n, f_x0)]),
            blac_force=blac_force, blac_lmax=blac_lmax,
        ))
    return ObstacleConditions(name, delta, delta_d, rho, space, dim, nq, float(v_bar), ball,
                              tuple(cells))
