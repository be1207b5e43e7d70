"""Rigorous N-D BLAC: no rest point in the band with the controller's own N-D LAC (MATH.md §6).

Joint-space balls in any dimension ``N >= 3`` (the field point is ``q``), with the LAC of the
projected goal direction (MATH.md §7, N >= 3, construction 1): ``Q_t = P_n g / sqrt(|P_n g|^2
+ eps^2)``, ``g = e_n(xi_r)``, switched off by ``1 - chi_T`` (``chi_T``: the kernel-smoothed
partition). The quantities are the controller's CasADi SX twin
(:func:`vpf_sym.control._sx_fields.radial_sample` and ``nd_lac``) with exact rewrites that keep
interval enclosures tight (:func:`_radial_twin`; equal to the controller to rounding, tested),
bounded by interval branch-and-bound.

**Rest points.** At rest (``dq = 0``) in the band the controller applies
``u = u_g(q, 0) + F_n Q_n + F_t Q_t`` with ``F_n = alpha1'(q, 0) V2n``, ``F_t = alpha2 V2t
w``, ``w = 1 - chi_T`` (no brake: ``q_n' = 0``). An equilibrium needs ``u - g = 0``. With
``F0 = u_g(q, 0) - g(q)`` and ``Q_t . Q_n = 0`` (exact: ``P_n`` projects), its components are

- along ``Q_t``: ``psi := a + w b = 0``, ``a = Q_t . F0`` (the PD's tangential force along
  the LAC direction), ``b = alpha2 V2t |Q_t|^2 >= 0``;
- along ``Q_n``: ``F_n = P := -Q_n . F0``. At an equilibrium ``phi_n = e_n^T D^-1 (F0 + F_t
  Q_t) = -F_n m`` (``e_n = Q_n`` here), so the pointwise law (MATH.md §4) gives
  ``alpha1' = min(alpha1, max(P, 0) + eps)`` (uniform law: ``alpha1``) and the normal balance
  reads ``h := min(alpha1, max(P, 0) + eps) V2n - P = 0``: the inertia drops out.

``h = 0`` is the rest level of MATH.md §6 (``V2n* = P / (P + eps)``), inside the rest shell
``|h| <= tau`` (any ``tau > 0``); ``psi > 0`` there is the force form of ``Xi_dot < 0`` (the
tangential generalised force at rest points toward ``xi_r`` along the LAC direction): the 2-D
[12F] with the built LAC, its ``V2t``, switch-off and direction. Two rigorous conditions:

- **[11rF]** ``inf (a + THETA b) > 0`` over the rest shell: then ``psi >= a + THETA b > 0``
  wherever the LAC is on with weight ``w >= THETA`` (``Gamma_0`` and the fade);
- **[GT]** ``inf a > 0`` over the rest shell where ``chi_T >= 1 - THETA`` (the switch-off region
  ``Gamma_T``): ``psi >= a > 0``, the PD drifts the arm toward ``xi_r``; where it sweeps the
  arm out (``P <= 0``) there is no rest level at all (``h >= eps V2n > 0``).

[GT] is bounded by :mod:`~vpf_sym.certify._nd_gt` (not the generic branch-and-bound): in the
polar chart about ``g`` (the caps are its ``theta`` bounds; no cancellation in ``P_n g`` next to
``xi_r``), with the kernel sum enclosed on the sphere
(:mod:`~vpf_sym.certify._kernel_enclosure`) and the rest-level constraint ``P >= 0`` (``h = 0``
gives ``P = alpha1' V2n >= 0``; where ``P < 0`` the PD sweeps the arm out).

Together: no equilibrium in ``0 <= q_n <= delta`` outside the two caps where ``|Q_t| < FADE``,
round ``xi_r`` (the sink, MATH.md §6: the ball ``B_eps(xi_r)``) and round its antipode (the
source of the height function ``g . q``: the cut of the chart), where ``Q_t`` vanishes by
construction. Only ``psi``'s lower bounds are bounded, so the kernel sum of ``chi_T`` enters
only [GT]'s region, as the linear constraint ``sum_i w_i (l_i - avg0) >= 0`` (``avg0``: the
kernel average where ``chi_T = 1 - THETA``).

The search is over the certifier's chart of the ball (``q = c + (R + t) w/|w|``, ``w`` on the
faces of ``[-1, 1]^N``) with the shell, the caps (and [GT]'s region) as constraints of
:func:`~vpf_sym.certify.bnb.maximize`; the functions are Lipschitz, so the centred form and
the monotonicity reduction apply (``min``/``max`` written with ``fabs``, whose derivative
enclosure is finite where CasADi's ``fmin``/``fmax`` derivative divides by an undecided
comparison).
"""

from __future__ import annotations

import dataclasses
import time
from types import SimpleNamespace

import casadi as ca
import numpy as np

from vpf_sym.certify._nd_gt import GT_TARGET, PolarRestProblem, gt_bound, polar_rest_problem
from vpf_sym.certify.bnb import minimize
from vpf_sym.certify.certificate import Bound
from vpf_sym.certify.estimate import optimize_sup, sample_sup
from vpf_sym.certify.sx_interval import IntervalFunction
from vpf_sym.control._pointwise import EPS_KEY

__all__ = ["FADE", "ND_TIME", "NdRestProblem", "nd_conditions", "nd_rest_bounds", "nd_rest_problem"]

FADE = 0.9  # |Q_t| below this: inside a cap round xi_r or its source (excluded; the caps'
# angular radius is asin(eps FADE / sqrt(1 - FADE^2)), 0.10 rad for eps = 0.05: smaller caps
# need boxes ~ eps^3/den^3 finer near their rims)
N_SAMPLES = 4096  # Sobol points per root box (estimate only)
N_STARTS = 1  # IPOPT starts per root box (estimate only; Phi is not smooth)
TAU = 0.1  # rest shell |h| <= TAU x eps [force units]: any TAU > 0 contains the rest levels
ND_TIME = 200.0  # [s] time limit of each rest-point branch-and-bound (at least)
THETA = 0.5  # split of the on-weight w = 1 - chi_T: [11rF] covers w >= THETA, [GT] w <= THETA
MAX_BOXES = 50_000_000  # the time limit stops first
REL_GAP = 0.99  # B&B stops once its bound >= 1 % of the best value found: only > 0 matters
METHODS = {"rest_on": "interval branch-and-bound",
           "rest_off": "interval branch-and-bound (polar chart about g, kernel sum enclosed on "
                       "the sphere)"}  # the certificate's method column of each rigorous bound


class NdRestProblem:
    """The SX functions of ``y`` (chart parameters ``(t, w)``) of one obstacle's rest problem.

    Attributes:
        phi: ``y -> max(psi, |h|)``; psi, h: the two components (module docstring).
        weight: ``y -> 1 - chi_T`` (the LAC on-weight); cap: ``y -> Q_n . g``.
        cap_cos: ``|Q_n . g| <= cap_cos`` is the region outside the caps (``|Q_t| >= FADE``).
        q: ``y -> q``; lower, upper: root boxes (k, ny) with ``0 <= t <= delta``.
    """

    def __init__(self, y, q_sx, smp, F0, alpha1: float, alpha2: float, eps: float | None,
                 lac_eps: float, lower: np.ndarray, upper: np.ndarray):
        Qn = smp.Qn
        w = 1.0 - smp.chi_T
        # Q_t = P_n g / den with P_n g = g - s Q_n: a = Q_t . F0, |Q_t|^2 = |P_n g|^2 / den^2
        a = (ca.dot(ca.DM(smp.g), F0) - smp.s * ca.dot(Qn, F0)) / smp.den
        b = alpha2 * smp.V2t * smp.qt2
        P = -ca.dot(Qn, F0)
        a1 = alpha1 if eps is None else _min(alpha1, _max(P, 0.0) + eps)
        h = a1 * smp.V2n - P
        self.psi = ca.Function("psi", [y], [a + w * b])
        self.psi_on = ca.Function("psi_on", [y], [a + THETA * b])  # <= psi where w >= THETA
        self.psi_off = ca.Function("psi_off", [y], [a])  # <= psi everywhere (w >= 0)
        self.h = ca.Function("h", [y], [h])
        self.weight = ca.Function("lac_weight", [y], [w])
        self.off = ca.Function("lac_off", [y], [smp.off])  # >= 0 where w <= THETA
        self.P = ca.Function("P", [y], [P])  # >= 0 at every rest level (h = 0)
        self.cap = ca.Function("cap", [y], [smp.s])
        self.q = ca.Function("q", [y], [q_sx])
        # |Q_t| = s / sqrt(s^2 + e^2) >= FADE  <=>  s^2 = 1 - (Q_n . g)^2 >= e^2 F^2 / (1 - F^2)
        s0 = lac_eps * FADE / np.sqrt(1.0 - FADE**2)
        self.cap_cos = float(np.sqrt(max(1.0 - s0**2, 0.0)))
        self.lower, self.upper = lower, upper
        self.tau = TAU * (eps if eps else 1.0)
        self.polar: PolarRestProblem | None = None  # [GT]'s chart (set by nd_rest_problem)


def _min(a, b):
    """``min(a, b) = (a + b - |a - b|)/2``: CasADi differentiates ``fmin`` through
    ``(a <= b) / ((a <= b) + (b <= a))``, whose interval denominator contains 0 where the
    comparison is undecided (an infinite Jacobian enclosure); ``fabs`` differentiates to
    ``sign``, enclosed by [-1, 1] (the Clarke gradient)."""
    return 0.5 * (a + b - ca.fabs(a - b))


def _max(a, b):
    """``max(a, b) = (a + b + |a - b|)/2`` (see :func:`_min`)."""
    return 0.5 * (a + b + ca.fabs(a - b))


def _smoothstep(x):
    """``_sx_fields.smoothstep`` (quintic on [0, 1], clipped) with the clip of :func:`_min`."""
    t = _min(_max(x, 0.0), 1.0)
    return t * t * t * (t * (6.0 * t - 15.0) + 10.0)


def _avg_threshold(chi0: float) -> float:
    """``avg0`` with ``smoothstep((avg0 - 0.75) / 0.25) = chi0`` (the kernel average at which
    ``chi_T`` reaches ``chi0``), bisected and then lowered by 1e-9, so ``{avg >= avg0}``
    contains ``{chi_T >= chi0}``."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        t = mid
        if t * t * t * (t * (6.0 * t - 15.0) + 10.0) < chi0:
            lo = mid
        else:
            hi = mid
    return 0.75 + 0.25 * lo - 1e-9


def _radial_twin(fld, y):
    """The controller's field quantities at ``q = c + (R + t) u``, ``u = w/|w|`` (``y = (t, w)``,
    ``0 <= t <= delta``): the SX twin (:func:`vpf_sym.control._sx_fields.radial_sample` and its
    ``nd_lac``), rewritten with exact identities where the twin's expression loses
    cancellations in interval arithmetic:

    - ``r = R + t``, ``e_n = u`` (the twin recomputes ``r = |q - c|``, whose enclosure reaches
      0 on wide boxes); the clips of ``r`` to the band are the identity there;
    - ``V2n = shell_2(max(r, R + delta_d))`` (the twin's ``if_else``: ``shell_2 = 1`` at
      ``R + delta_d``); ``min``/``max``/clip by :func:`_min`, :func:`_max`;
    - ``Q_t = P_n g / den``, ``den = sqrt(|P_n g|^2 + eps^2)``, ``|Q_t|^2 = 1 - eps^2/den^2``
      (``|P_n g|^2`` once: monotone), ``Q_t . F0 = (g . F0 - s u . F0) / den``, ``s = u . g``;
    - ``chi_T``: the twin's kernel average at the foot ``c + R u`` (constant along normal rays).

    The values equal the twin's to rounding (tested)."""
    from vpf_sym.control._sx_fields import _shell

    n = fld.dim
    t, w = y[0], y[1:]
    u = w / ca.norm_2(w)
    R, delta = float(fld.region.radius), float(fld.delta)
    c = np.asarray(fld.region.center, dtype=float)
    lac = fld.lac
    g = np.asarray(lac.g, dtype=float)
    r = R + t
    v1 = _shell(n, r, R, R + delta)
    a = R + float(fld.delta_d)
    v2 = _shell(n, _max(r, a), a, R + delta)
    # |c + R u - p|^2 = |c - p|^2 + R^2 + 2 R u . (c - p) (|u| = 1): linear in u, so each
    # Gaussian is a monotone function of one linear form (a tight enclosure)
    ws = []
    w2 = float(lac.width) ** 2
    for p in np.asarray(lac.samples, dtype=float):
        A = float((c - p) @ (c - p)) + R * R
        ws.append(ca.exp(-(A + ca.dot(u, ca.DM(2.0 * R * (c - p)))) / w2))
    wv = ca.vertcat(*ws)
    lab = np.asarray(lac.labels, dtype=float)
    avg = ca.dot(wv, ca.DM(lab)) / ca.sum1(wv)
    chi = _smoothstep((avg - 0.75) / 0.25)
    # chi_T >= 1 - THETA  <=  avg >= avg0 (smoothstep increasing; avg0 rounded down: a superset)
    # <=>  off >= 0, linear in the kernel weights (no quotient to enclose)
    off = ca.dot(wv, ca.DM(lab - _avg_threshold(1.0 - THETA)))
    s = ca.dot(u, ca.DM(g))
    pg = ca.DM(g) - s * u  # P_n g, as the twin
    pg2 = ca.dot(pg, pg)
    e2 = float(lac.eps) ** 2
    den = ca.sqrt(pg2 + e2)
    qt2 = 1.0 - e2 / (pg2 + e2)  # |Q_t|^2 = pg2 / (pg2 + e2), with pg2 once
    return SimpleNamespace(Qn=u, s=s, den=den, qt2=qt2, g=g, chi_T=chi, off=off, V2n=v2,
                           V2t=_min(1.0, 2.0 * v1), q=c + r * u)


def nd_rest_problem(scenario, robot, oc, fld, gains: dict) -> NdRestProblem | None:
    """The rest problem of one obstacle, or None when this module does not cover the case
    (not a ball, 2-D fields, task space, skew LAC, clamp)."""
    from vpf_sym.control.fields import RadialBandField

    lac = getattr(fld, "lac", None)
    if (not isinstance(fld, RadialBandField) or fld.dim < 3 or scenario.space != "joint"
            or lac is None or lac.g is None or lac.construction != "projected"
            or bool(scenario.steering.clamp) or scenario.steering.mode != "vpf"
            or len(oc.cells) != 1):
        return None
    nq = robot.nq
    sym = robot.symbolic(scenario.frame)
    kp = np.broadcast_to(np.asarray(scenario.pd.kp, dtype=float), (nq,))
    qd = np.asarray(scenario.target, dtype=float)
    lo, hi = oc.cells[0].roots(oc.delta)
    y = ca.SX.sym("y", lo.shape[1])
    smp = _radial_twin(fld, y)
    q = smp.q
    grav = sym.g(q)
    F0 = -kp * (q - qd) + (grav if scenario.pd.gravity_compensation else 0) - grav
    eps = gains.get(EPS_KEY)
    prob = NdRestProblem(y, q, smp, F0, float(gains["alpha1"]), float(gains["alpha2"]),
                         None if eps is None else float(eps), float(lac.eps), lo, hi)
    prob.polar = polar_rest_problem(scenario, robot, oc, fld, gains, prob)
    return prob


def _estimates(prob: NdRestProblem, region: str, cons: list):
    """Sampled and IPOPT estimates of the inf of ``psi_on`` (``"on"``) or ``psi_off``."""
    F = IntervalFunction(prob.psi_on if region == "on" else prob.psi_off, continuous=True)
    samp, opt, opt_pt = np.inf, np.inf, None
    for k in range(prob.lower.shape[0]):
        s = sample_sup(F, prob.lower[k], prob.upper[k], cons, n=N_SAMPLES, seed=k, sense="min")
        samp = min(samp, s.value)
        if s.point is not None:
            o = optimize_sup(F, prob.lower[k], prob.upper[k], cons, n_starts=N_STARTS, seed=k,
                             starts=s.point[None], sense="min", max_iter=50)
            if o.value < opt:
                opt, opt_pt = o.value, o.point
    return F, samp, opt, opt_pt


def _state(qf, pt) -> dict | None:
    if pt is None:
        return None
    q = np.asarray(qf(pt)).ravel().tolist()
    return {"q": q, "v": [0.0] * len(q)}


def _bound(prob: NdRestProblem, region: str, opts: dict) -> Bound:
    """Rigorous inf of the lower bound of ``psi`` over the rest shell ``|h| <= tau`` of the
    band outside the caps: ``psi_on = a + THETA b`` (``region="on"``, valid where ``w >=
    THETA``; bounded over the whole shell, a superset, by :func:`~vpf_sym.certify.bnb.minimize`)
    or ``psi_off = a`` on ``w <= THETA`` (``"off"``, [GT]: by
    :func:`~vpf_sym.certify._nd_gt.gt_bound` in the polar chart about ``g``, with the kernel
    enclosed on the sphere and the rest-level constraint ``P >= 0``); three ways.
    The rest levels ``h = 0`` lie in the shell, so a positive bound leaves no equilibrium there
    (module docstring); boxes with ``|h| > tau`` are discarded."""
    t0 = time.perf_counter()
    cons = [(prob.h, -prob.tau, prob.tau), (prob.cap, -prob.cap_cos, prob.cap_cos)]
    if region == "off":
        cons += [(prob.off, 0.0, np.inf), (prob.P, 0.0, np.inf)]
    F, samp, opt, opt_pt = _estimates(prob, region, cons)
    if region == "off":
        assert prob.polar is not None  # nd_rest_problem sets it
        found = min(samp, opt)
        target = GT_TARGET * found if np.isfinite(found) and found > 0 else 1e-9
        g = gt_bound(prob.polar, target, opts["max_time"], opts.get("progress"))
        rig, boxes, conv = g.bound, g.boxes, g.converged
        if g.best_value < opt:  # the search's best centre is in the polar chart
            opt, opt_pt, qf = g.best_value, g.best_point, prob.polar.q
        else:
            qf = prob.q
        best, pt = opt, opt_pt
    else:
        r = minimize(F, prob.lower, prob.upper, cons, rel_gap=max(opts["rel_gap"], REL_GAP),
                     max_time=opts["max_time"], max_boxes=MAX_BOXES,
                     progress=opts.get("progress"),
                     initial_points=None if opt_pt is None else opt_pt[None],
                     desc=f"no rest point ({region})")
        rig, boxes, conv = r.bound, r.boxes_explored, r.converged
        best, pt = (r.best_value, r.best_point) if r.best_value <= opt else (opt, opt_pt)
        qf = prob.q
    gap = 0.0 if rig == best else abs(best - rig) / max(abs(best), abs(rig), 1e-300)
    name = (f"inf (Q_t.F0 + {THETA:g} alpha2 V2t abs(Q_t)^2) at the rest levels (abs(h) <= "
            f"{prob.tau:.3g})" if region == "on" else
            f"inf Q_t.F0 at the rest levels (abs(h) <= {prob.tau:.3g}, P >= 0), LAC off (w <= "
            f"{THETA:g})")
    return Bound(name, "min", float(rig), float(opt), float(samp), float(gap),
                 _state(qf, pt), bool(conv), int(boxes), time.perf_counter() - t0)


def nd_rest_bounds(prob: NdRestProblem, opts: dict) -> dict[str, Bound]:
    """The rigorous bounds of [11rF] (``"rest_on"``) and [GT] (``"rest_off"``)."""
    return {"rest_on": _bound(prob, "on", opts), "rest_off": _bound(prob, "off", opts)}


def nd_conditions(nd: NdRestProblem, name: str, b: dict, opts: dict) -> tuple[list, list[str]]:
    """The conditions [11rF] and [GT] of one obstacle (module docstring), appending their bounds
    to ``b`` (keys ``rest_on``, ``rest_off``); the time limit of each branch-and-bound is
    ``max(opts["max_time"], ND_TIME)``.

    Returns:
        ``(conditions, notes)``.
    """
    from vpf_sym.certify.certify import _condition

    nd_opts = dict(opts, max_time=max(float(opts["max_time"]), ND_TIME))
    nb = nd_rest_bounds(nd, nd_opts)
    b.update(nb)
    region = (f"0 <= q_n <= delta, abs(Q_n . g) <= {nd.cap_cos:.6g} (off the caps of angular "
              f"radius {np.degrees(np.arccos(nd.cap_cos)):.3g} deg round xi_r and round its "
              f"source, where abs(Q_t) < {FADE:g}), rest shell abs(h) <= {nd.tau:.3g}")
    conds, notes = [], []
    specs = (
        ("rest_on", "[11rF] no rest point with the built LAC (force form, N-D): inf (Q_t . F0 + "
         f"{THETA:g} alpha2 V2t abs(Q_t)^2) > 0 at the rest levels",
         f"over {region}; bounds psi = Q_t . F0 + alpha2 V2t w abs(Q_t)^2 (the tangential "
         f"generalised force at rest, F0 = u_g(q, 0) - g) from below where w = 1 - chi_T >= "
         f"{THETA:g}; h = 0 is the normal balance of the pointwise law (inertia-free)"),
        ("rest_off", "[GT] LAC off on Gamma_T leaves no rest point (N-D): inf Q_t . F0 > 0 at "
         f"the rest levels with chi_T >= {1 - THETA:g}",
         f"over {region}, P = -Q_n . F0 >= 0 (every rest level has P = alpha1' V2n >= 0), "
         f"chi_T >= {1 - THETA:g} (kernel sum enclosed on the sphere; polar chart about g): the "
         "PD drifts the arm toward xi_r along Q_t; where the PD sweeps it out there is no rest "
         "level"),
    )
    for key, label, detail in specs:
        bd = nb[key]
        if bd.rigorous > 0:  # proven: every rest level there has psi > 0
            c = _condition(label, name, 0.0, bd.rigorous, f"rigorous {detail}", strict=True)
            conds.append(dataclasses.replace(c, method=METHODS[key]))
            continue
        # not proven within the limit: say so, and report the best value found instead
        found = min(bd.optimized, bd.sampled)
        c = _condition(label, name, 0.0, found, f"NOT certified: the branch-and-bound bound is "
                       f"{bd.rigorous:.4g} after {bd.boxes} boxes, {bd.time:.0f} s; value = "
                       f"the best found (sampling, IPOPT) {detail}", strict=True)
        conds.append(dataclasses.replace(c, method="sampled (branch-and-bound did not finish)"))
        notes.append(f"{name}: {label.split()[0]} is sampled only: its branch-and-bound reached "
                     f"{bd.rigorous:.4g} (needs > 0) in {nd_opts['max_time']:g} s; more time "
                     "(--max-time) or a coarser partition kernel would finish it")
    return conds, notes
