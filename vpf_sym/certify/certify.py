"""``certify(scenario) -> Certificate``: certified BPPC/BLAC gains (MATH.md [8a], [8b], [11], [12]).

For every obstacle, over the inner band ``A_delta_d`` times the declared velocity ball
``|v| <= v_bar`` (field units), three bounds of each quantity (sampling, multi-start IPOPT,
interval branch-and-bound; only the last is rigorous, "certified" means that one):

- ``s = sup (-phi_n)_+`` and ``inf m``; the coupling ``k = sup |P_n Lambda^-1 e_n|``;
- 2-D field spaces: ``sup |f_t|`` and ``inf B`` on ``Gamma`` (MATH.md [10]-[12]).

The PPC pushes along the controller's ``Q_n`` (its field as implemented), not ``e_n``: with
``theta_max`` the largest angle between them over ``A_delta_d``
(:mod:`~vpf_sym.certify._field_angle`: 0 for balls, a rigorous interval enclosure of the
interpolant for 2-D boxes, sampled, and labelled so, for other tables), [8a] and [8b] use
``m_min = inf m_Q >= cos(theta_max) inf m - sin(theta_max) k`` and the LAC coupling
``k_Q = sup |e_n^T Lambda^-1 Q_t| <= sin(theta_max) sup m + k`` (both equal ``inf m``, ``k``
when ``Q_n = e_n``). The brake acts on ``(-Q_n . v)_+``, so [8b]'s depth is the level-set
depth ``D`` of ``A_delta_d`` in ``V1n`` (:func:`~vpf_sym.certify._field_angle.level_depth`;
``delta_d`` when ``Q_n = e_n``); for sampled angles ``D = delta_d cos(theta_max)`` and the
slack condition [8c] ``eps >= C_qdot v_bar sin(theta_max)`` (eps raised to meet it).

Gains, with ``(1 + margin)`` on each bound ([8a], [8b], [12]; ``a(q_n) = 1``): the pointwise
``alpha1'(q, dq) = min(alpha1, (-phi_n)_+ / m_Q + eps)`` (MATH.md §4 alternative,
:mod:`~vpf_sym.control._pointwise`; ``eps``: :func:`~vpf_sym.certify.blac.pointwise_eps`) with
the cap ``alpha1 = (1+margin) (s + alpha2 k_Q) / m_min`` ([8a]: the cap never binds on the
declared set, so (13a) holds there), ``C_qdot = (1+margin) v_bar_n / (D m_min)``,
``alpha2`` = the larger of ``(1+margin) sup|f_t| / inf B`` ([12], rigorous) and what the
controller's LAC needs at the rest levels of that law (:mod:`~vpf_sym.certify.blac`, the rule
of :func:`vpf_sym.control.gains.lac_gain`; no floor on ``V2t``). If the scenario gives explicit
gains, those are checked instead (uniform ``alpha1'`` unless they carry ``alpha1_eps``). BLAC
conditions (:func:`~vpf_sym.certify.blac.lac_conditions`): [11] ``inf_Gamma (alpha2 B - |f_t|) >
0`` and the force form [12F], rigorous; [11r] ``Xi_dot < 0`` at the rest levels with the built
LAC, sampled; [GT] no rest point where the LAC is off (``Gamma_T``), rigorous (2-D task space;
N-D joint-space balls: [11rF] and [GT] in force form, :mod:`~vpf_sym.certify._nd_blac`).
The declared speeds are assumptions: a closed-loop simulation with the checked gains
(:mod:`~vpf_sym.certify._speed_check`, with the controller's compiled SX twin) measures the
largest field speed in the band, and the certificate is VOID if it exceeds ``v_bar``. A
default (not user-declared) speed that is exceeded is refined to 1.25 x the speed seen and the
certificate redone (at most twice), with a note.
"""

from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from vpf_sym.certify import blac as _blac
from vpf_sym.certify._mq_rows import angle_rows
from vpf_sym.certify._speed_check import speed_check as _speed_check
from vpf_sym.certify.bnb import maximize
from vpf_sym.certify.certificate import Bound, Certificate, Condition
from vpf_sym.certify.conditions import ObstacleConditions, build_conditions
from vpf_sym.certify.estimate import optimize_sup, sample_sup
from vpf_sym.certify.sx_interval import IntervalFunction
from vpf_sym.control._pointwise import EPS_KEY
from vpf_sym.exceptions import CertificationError

__all__ = ["certify", "declared_speed"]

N_SAMPLES = 2048  # Sobol points per root box
N_STARTS = 2  # IPOPT starts per root box


def _three_ways(f: ca.Function | IntervalFunction, lo: np.ndarray, hi: np.ndarray, sense: str,
                quantity: str, state, *, rel_gap: float, max_time: float, progress, seed: int = 0,
                abs_gap: float = 0.0) -> Bound:
    """Bound ``f`` (scalar of one vector) over the union of root boxes, three ways."""
    t0 = time.perf_counter()
    sign = 1.0 if sense == "max" else -1.0
    g: ca.Function | IntervalFunction
    if isinstance(f, IntervalFunction):  # an enclosure object (joint space: D^-1 forms)
        g = f if sense == "max" else f.negated()
        gf = g.function
    else:
        x = ca.SX.sym("z", f.size1_in(0))
        g = f if sense == "max" else ca.Function(f"neg_{f.name()}", [x], [-f(x)])
        gf = g
    samp, opt, opt_pt = -np.inf, -np.inf, None
    for k in range(lo.shape[0]):
        s = sample_sup(gf, lo[k], hi[k], n=N_SAMPLES, seed=seed + k)
        samp = max(samp, s.value)
        o = optimize_sup(gf, lo[k], hi[k], n_starts=N_STARTS, seed=seed + k)
        if o.value > opt:
            opt, opt_pt = o.value, o.point
    r = maximize(g, lo, hi, rel_gap=rel_gap, abs_gap=abs_gap, max_time=max_time,
                 progress=progress,
                 initial_points=None if opt_pt is None else opt_pt[None, :], desc=quantity)
    best, best_pt = (r.best_value, r.best_point) if r.best_value >= opt else (opt, opt_pt)
    gap = 0.0 if r.bound == best else abs(r.bound - best) / max(abs(r.bound), abs(best), 1e-300)
    return Bound(quantity, sense, sign * r.bound, sign * opt, sign * samp, gap,
                 None if best_pt is None else state(best_pt), r.converged, r.boxes_explored,
                 time.perf_counter() - t0)


def _merge(bounds: list[Bound]) -> Bound:
    """Combine the bounds of the cells of one quantity (sup of sups / inf of infs)."""
    sense = bounds[0].sense
    pick = max if sense == "max" else min
    rig = pick(b.rigorous for b in bounds)
    worst = pick(bounds, key=lambda b: b.optimized if np.isfinite(b.optimized) else b.sampled)
    best = pick(pick(b.optimized, b.sampled) for b in bounds)
    gap = 0.0 if rig == best else abs(rig - best) / max(abs(rig), abs(best), 1e-300)
    return Bound(bounds[0].quantity, sense, rig, pick(b.optimized for b in bounds),
                 pick(b.sampled for b in bounds), gap, worst.worst_state,
                 all(b.converged for b in bounds), sum(b.boxes for b in bounds),
                 sum(b.time for b in bounds))


def declared_speed(scenario, robot, oc_cells=None) -> tuple[float, str]:
    """The declared field-speed bound ``v_bar`` and its source.

    ``[certify] max_speed`` when given, else the PD energy bound from the start,
    ``sqrt(2 E0 lambda_max(Lambda^-1))`` with ``E0 = 1/2 dq0^T D dq0 + 1/2 e0^T K_p e0``
    (``lambda_max`` sampled at the start and target): an assumption either way, checked by
    simulation.
    """
    if scenario.certify.max_speed is not None:
        v = float(scenario.certify.max_speed)
        if not (np.isfinite(v) and v > 0):
            raise CertificationError(
                f"[certify] max_speed must be finite and > 0, got {v}: an empty or unbounded "
                "velocity set cannot be certified")
        return v, "[certify] max_speed"
    q0 = np.asarray(scenario.start, float)
    dq0 = np.zeros_like(q0) if scenario.start_velocity is None else np.asarray(
        scenario.start_velocity, float)
    e0 = q0 - np.asarray(scenario.target, float)
    kp = np.broadcast_to(np.asarray(scenario.pd.kp, float), q0.shape)
    E0 = 0.5 * dq0 @ robot.D(q0) @ dq0 + 0.5 * e0 @ (kp * e0)
    if not scenario.pd.gravity_compensation:
        E0 += float(np.linalg.norm(robot.g(q0)) * np.linalg.norm(e0))
    lam = 0.0
    for q in (q0, np.asarray(scenario.target, float)):
        J = np.eye(q.size) if scenario.space == "joint" else robot.jacobian(
            q, scenario.frame)[: scenario.field_dim]
        lam = max(lam, float(np.linalg.eigvalsh(J @ np.linalg.solve(robot.D(q), J.T)).max()))
    v = float(np.sqrt(2.0 * E0 * lam))
    if not v > 0:
        raise CertificationError("the start is at rest on the target: no speed bound to declare")
    return v, "PD energy bound from the start"


def _state_fns(oc: ObstacleConditions, cell):
    ny = cell.y_lower.shape[1]

    def z_state(z):
        return {"q": np.asarray(cell.q(z[:ny])).ravel().tolist(),
                "v": oc.ball.point(z[ny:])[0].tolist()}

    def y_state(y):
        return {"q": np.asarray(cell.q(y)).ravel().tolist(), "v": [0.0] * oc.dim}

    return z_state, y_state


def _bounds(oc: ObstacleConditions, opts) -> dict[str, Bound]:
    """All bounds of one obstacle. Functions of ``q`` alone are cheap: they get a 5x tighter gap.
    Quantities that may be ~0 get an absolute gap on the scale of what they feed (``k`` enters
    ``alpha1`` as ``alpha2 k`` next to ``sup (-phi_n)``)."""
    tight = dict(opts, rel_gap=opts["rel_gap"] / 5)
    phi, m, coup, ft, B = [], [], [], [], []
    for cell in oc.cells:
        z_state, y_state = _state_fns(oc, cell)
        vsup = getattr(cell.neg_phi, "velocity_sup", None)
        if vsup is not None:  # joint space: the velocity ball in closed form (velocity_sup.py)
            yl, yh = cell.roots(oc.delta_d)
            phi.append(_three_ways(vsup, yl, yh, "max", "sup (-phi_n)_+", vsup.state, **opts))
        else:
            zl, zh = oc.z_roots(cell)
            phi.append(_three_ways(cell.neg_phi, zl, zh, "max", "sup (-phi_n)_+", z_state,
                                   **opts))
        yl, yh = cell.roots(oc.delta_d)
        m.append(_three_ways(cell.m, yl, yh, "min", "inf m", y_state, **tight))
    m_scale = max(abs(b.optimized) for b in m if np.isfinite(b.optimized))
    for cell in oc.cells:
        z_state, y_state = _state_fns(oc, cell)
        yl, yh = cell.roots(oc.delta_d)
        # bounded squared: the gap g of the norm is the gap 1 - (1 - g)^2 of its square
        sq = dict(tight, rel_gap=1.0 - (1.0 - tight["rel_gap"]) ** 2)
        if hasattr(cell.coupling, "pick_mode"):  # spread bound alone where it is as tight
            cell.coupling.pick_mode(yl, yh)
        coup.append(_three_ways(cell.coupling, yl, yh, "max", "sup norm(P_n Lambda^-1 e_n)",
                                y_state, abs_gap=(tight["rel_gap"] * m_scale) ** 2, **sq))
        if cell.blac_ft is not None and cell.blac_B is not None:
            gl, gh = cell.roots(0.0)
            y = ca.SX.sym("y", gl.shape[1])
            absf = ca.Function("abs_f_t", [y], [ca.fabs(cell.blac_ft(y))])
            ft.append(_three_ways(absf, gl, gh, "max", "sup abs(f_t) on Gamma", y_state, **tight))
            B.append(_three_ways(cell.blac_B, gl, gh, "min", "inf B on Gamma", y_state, **tight))
    k = _merge(coup)  # of the squared norm: take roots (monotone), and the gap of the norm
    rig, opt = float(np.sqrt(k.rigorous)), float(np.sqrt(max(k.optimized, 0.0)))
    best = max(opt, float(np.sqrt(max(k.sampled, 0.0))))
    k = dataclasses.replace(k, rigorous=rig, optimized=opt,
                            sampled=float(np.sqrt(max(k.sampled, 0.0))),
                            gap=0.0 if rig == best else abs(rig - best) / max(rig, best, 1e-300))
    out = {"phi": _merge(phi), "m": _merge(m), "coupling": k}
    if ft:
        out["f_t"], out["B"] = _merge(ft), _merge(B)
    # (-phi_n)_+: the positive part of the sup
    p = out["phi"]
    out["phi"] = dataclasses.replace(p, rigorous=max(p.rigorous, 0.0),
                                     optimized=max(p.optimized, 0.0), sampled=max(p.sampled, 0.0))
    return out


def _mu_bound(oc: ObstacleConditions, alpha2: float, opts) -> Bound:
    """Rigorous ``inf_Gamma (alpha2 B - |f_t|)`` (the BLAC sign condition, MATH.md [11])."""
    parts = []
    for cell in oc.cells:
        if cell.blac_B is None or cell.blac_ft is None:
            raise CertificationError("the BLAC sign condition needs a 2-D field space")
        gl, gh = cell.roots(0.0)
        _, y_state = _state_fns(oc, cell)
        y = ca.SX.sym("y", gl.shape[1])
        mu = ca.Function("mu", [y], [alpha2 * cell.blac_B(y) - ca.fabs(cell.blac_ft(y))])
        parts.append(_three_ways(mu, gl, gh, "min", "inf (alpha2 B - abs(f_t)) on Gamma", y_state,
                                 **dict(opts, rel_gap=opts["rel_gap"] / 5)))
    return _merge(parts)


def _condition(name, obstacle, required, value, detail, strict=False) -> Condition:
    ok = np.isfinite(required) and (value > required if strict else value >= required)
    # relative margin; for sign conditions (required 0) the value itself
    if not np.isfinite(required):
        margin = -np.inf
    else:
        margin = value / required - 1.0 if required > 0 else value - required
    return Condition(name, obstacle, float(required), float(value), float(margin), bool(ok),
                     detail=detail)


# Certificates by scenario: the controller asks for one per obstacle (gains = "certified").
_CACHE: dict = {}

_LAC_MODES = ("vpf", "blind")


def certify(scenario, margin: float | None = None, *, rel_gap: float = 0.1,
            max_time: float = 60.0, simulate_check: bool = True, progress: bool | None = None,
            use_cache: bool = True, _refine: int = 2) -> Certificate:
    """Certified gains of ``scenario`` and the checked conditions (module docstring).

    Args:
        scenario: a :class:`~vpf_sym.scenario.Scenario` or the name/path of one.
        margin: relative margin of the chosen gains (default ``[certify] margin``), >= 0.
        rel_gap: relative gap at which each branch-and-bound stops.
        max_time: time limit of each branch-and-bound [s] (the bound stays valid if hit).
        simulate_check: simulate the closed loop to check the declared speed bound.
        progress: tqdm bars during branch-and-bound (None: on a terminal).
        use_cache: reuse a certificate already computed for the same scenario.
        _refine: when the default declared speed (no ``[certify] max_speed``) is exceeded in
            simulation, re-certify with the speed seen (+25 %) up to this many times.

    Returns:
        :class:`Certificate` (``.gains`` per obstacle).

    Raises:
        CertificationError: no obstacles, empty or unbounded velocity set, singular inertia in
            the band, unsupported obstacle or robot.
        GeometryError: band width <= 0, target or start inside a band, bands overlapping.
    """
    t0 = time.perf_counter()
    if isinstance(scenario, str):
        from vpf_sym.scenario import load_scenario

        scenario = load_scenario(scenario)
    key = (scenario, margin, rel_gap, max_time, simulate_check)
    if use_cache and key in _CACHE:
        return _CACHE[key]
    margin = float(scenario.certify.margin if margin is None else margin)
    if not (np.isfinite(margin) and margin >= 0):
        raise CertificationError(f"margin must be finite and >= 0, got {margin}")
    from vpf_sym.control.check import check_scene
    from vpf_sym.scenario.check import load_robot

    robot = load_robot(scenario)
    if not scenario.obstacles:
        raise CertificationError(f"scenario '{scenario.name}' has no obstacles: nothing to certify")
    check_scene(scenario, robot)
    explicit = scenario.steering.gains_dict() or {}
    lac = scenario.steering.mode in _LAC_MODES
    opts = {"rel_gap": rel_gap, "max_time": max_time, "progress": progress}
    v_bar, source = declared_speed(scenario, robot)
    vbar_n = float(scenario.certify.max_normal_speed or v_bar)
    if not (np.isfinite(vbar_n) and vbar_n > 0):
        raise CertificationError(f"[certify] max_normal_speed must be finite and > 0, got {vbar_n}")
    gains, bounds, conds, declared, ocs = {}, {}, [], {}, {}
    blac_notes: list[str] = []
    for o in scenario.obstacles:
        name = o.name or o.shape
        oc = build_conditions(scenario, robot, o, v_bar)
        ocs[name] = oc
        b = _bounds(oc, opts)
        angle = angle_rows(scenario, robot, o, oc, b, opts, lac)
        tilt = not angle.zero  # Q_n != e_n somewhere in A_delta_d: m_Q, k_Q, the brake (8c)
        s, m_min, k = b["phi"].rigorous, b["m_Q"].rigorous, b["coupling_Q"].rigorous
        if not m_min > 0:
            if not min(b["m"].optimized, b["m"].sampled) > 0:
                raise CertificationError(
                    f"obstacle '{name}': m = e_n^T Lambda^-1 e_n reaches "
                    f"{min(b['m'].optimized, b['m'].sampled):g} <= 0 in the band (singular "
                    "inertia or Jacobian there): move the band away from the singularity")
            m_min = 0.0  # not certified: the enclosure is too wide (the conditions FAIL)
        a2_req = 0.0
        if "f_t" in b and lac:
            if not b["B"].rigorous > 0:
                raise CertificationError(f"obstacle '{name}': inf B <= 0 on Gamma")
            a2_req = b["f_t"].rigorous / b["B"].rigorous
        pointwise = not explicit or EPS_KEY in explicit
        cos_lo, sin_hi = angle.cos_lo, angle.sin_hi
        # [8b]: the brake acts on (-Q_n . v)_+; the level-set depth of A_delta_d in V1n
        # (_field_angle.level_depth, delta_d when Q_n = e_n) needs no more; without it (sampled
        # angle) the cos(theta) form plus the slack condition [8c]
        depth = angle.depth if angle.depth is not None else oc.delta_d * cos_lo
        with np.errstate(divide="ignore", invalid="ignore"):
            cq_req = float(vbar_n / (depth * m_min)) if m_min > 0 and depth > 0 else np.inf
        # gains stay finite when a bound is not (the conditions then FAIL on the rigorous
        # values): the best values found stand in, so the closed loop can still be simulated
        sg = s if np.isfinite(s) else max(b["phi"].optimized, b["phi"].sampled, 0.0)
        kg = k if np.isfinite(k) else max(b["coupling_Q"].optimized, b["coupling_Q"].sampled,
                                          0.0)
        mg = m_min if m_min > 0 else min(b["m_Q"].optimized, b["m_Q"].sampled)
        cq = float(explicit.get("c_qdot", (1 + margin) * vbar_n / (max(depth, 1e-300) * mg)))
        slack_form = angle.depth is None and tilt  # [8c] needed
        brake_req = cq * v_bar * sin_hi if slack_form else 0.0
        eps = None
        if pointwise:
            eps = float(explicit.get(EPS_KEY, max(_blac.pointwise_eps(oc),
                                                  (1 + margin) * brake_req)))
        # the slack form needs eps of slack left by the cap
        slack = eps if (slack_form and eps is not None) else 0.0

        def assemble(alpha2, s=sg, k=kg, m_min=mg, eps=eps, cq=cq, slack=slack) -> dict:
            a1 = (s + alpha2 * k) / m_min + slack
            g = {"alpha1": float(explicit.get("alpha1", (1 + margin) * a1)),
                 "c_qdot": cq,
                 "alpha2": float(alpha2),
                 "v_sat": float(explicit.get("v_sat", 2.0 * max(v_bar, vbar_n)))}
            g["d_c"] = float(explicit.get("d_c", g["c_qdot"]))
            if eps is not None:
                g[EPS_KEY] = eps
            return g

        alpha2 = float(explicit.get("alpha2", (1 + margin) * a2_req)) if lac else 0.0
        info: dict = {}
        if lac:
            alpha2, info = _blac.size_alpha2(scenario, robot, o, assemble, alpha2, margin,
                                             fixed="alpha2" in explicit)
        g = assemble(alpha2)
        with np.errstate(divide="ignore", invalid="ignore"):
            a1_req = float(np.divide(s + alpha2 * k, m_min)) + slack if m_min > 0 else np.inf
        gains[name] = g
        declared[name] = {"v_bar": v_bar, "v_bar_n": vbar_n, "source": source}
        extra = " with eps m_Q of slack" if slack else ""
        law = (f"pointwise alpha1' = min(alpha1, (-phi_n)_+/m_Q + {eps:.3g}): the cap never "
               f"binds on the declared set, so (13a) holds there{extra}; "
               if eps is not None else "")
        how = "interval branch-and-bound; Q_n angle: " + angle.method
        mq_txt = (f"inf m_Q >= {m_min:.6g} (= cos(theta_max) inf m - sin(theta_max) k, "
                  f"theta_max = {np.degrees(angle.theta_max):.4g} deg, inf m >= "
                  f"{b['m'].rigorous:.6g}, k <= {b['coupling'].rigorous:.3g})" if tilt else
                  f"inf m_Q = inf m >= {m_min:.6g} (Q_n = e_n)")
        conds.append(dataclasses.replace(_condition(
            "[8a] alpha1' >= (sup(-phi_n)_+ + alpha2 k_Q) / inf m_Q", name, a1_req,
            g["alpha1"], f"{law}sup(-phi_n)_+ <= {s:.6g}, {mq_txt}, LAC coupling k_Q <= "
            f"{k:.3g}"), method=how))
        depth_txt = (f"D = delta_d = {oc.delta_d:.6g} (Q_n = e_n)" if not tilt else
                     f"D = level-set depth of A_delta_d in V1n >= {depth:.6g} (delta_d = "
                     f"{oc.delta_d:.6g}; the brake acts on (-Q_n . v)_+ = (V1n)'/|grad V1n|)"
                     if not slack_form else
                     f"D = delta_d cos(theta_max) = {depth:.6g} (with [8c])")
        conds.append(dataclasses.replace(_condition(
            "[8b] C_qdot > v_bar_n / (D a_min inf m_Q)", name, cq_req,
            g["c_qdot"], f"v_bar_n = {vbar_n:.6g}, {depth_txt}, a_min = 1", strict=True),
            method=how))
        if slack_form:
            have = eps if eps is not None else g["alpha1"] - a1_req
            conds.append(dataclasses.replace(_condition(
                "[8c] brake along Q_n: slack of alpha1' >= C_qdot v_bar sin(theta_max)", name,
                brake_req, have, f"the brake acts on |Q_n . v| = cos(theta) |q_n'| - "
                f"sin(theta) t . v: its deficit C_qdot sin(theta) |P_n v| <= "
                f"{brake_req:.4g} is covered by the {'eps' if eps is not None else 'cap'} "
                f"slack of alpha1' (v_bar = {v_bar:.4g}, sin(theta_max) <= {sin_hi:.4g})"),
                method=how))
        conds.append(dataclasses.replace(_condition(
            "alpha1'' linear up to the declared speed: v_sat >= v_bar_n", name, vbar_n,
            g["v_sat"], "saturation of the brake"),
            method="declared speed (an assumption, checked by simulation)"))
        if info:
            lac_conds, lac_notes = _blac.lac_conditions(scenario, robot, oc, b, g, info,
                                                        a2_req, opts)
            conds.extend(lac_conds)
            blac_notes.extend(lac_notes)
        bounds[name] = b
    notes = [f"{o}: {b.quantity}: branch-and-bound stopped by its limit before the gap "
             f"{rel_gap:g} (bound still valid{'' if np.isfinite(b.rigorous) else ', but infinite'})"
             for o, bs in bounds.items() for b in bs.values() if not b.converged]
    notes.extend(blac_notes)
    cert = Certificate(scenario.name, gains, bounds, conds, declared, None, margin,
                       time.perf_counter() - t0, notes)
    if simulate_check:
        check = _speed_check(scenario, robot, cert, ocs)
        cert = dataclasses.replace(cert, speed_check=check, time=time.perf_counter() - t0)
        if not check["ok"] and scenario.certify.max_speed is None and _refine > 0:
            # The default declared speed (an energy bound) ignores the work of the steering
            # forces; declare what the closed loop showed, with 25 % headroom, and redo.
            seen = max(check["max_speed_seen"].values())
            v_new = 1.25 * max(seen, v_bar)
            refined = dataclasses.replace(
                scenario, certify=dataclasses.replace(scenario.certify, max_speed=v_new))
            cert = certify(refined, margin, rel_gap=rel_gap, max_time=max_time,
                           simulate_check=True, progress=progress, use_cache=False,
                           _refine=_refine - 1)
            note = (f"declared speed refined: the {source} {v_bar:.4g} was exceeded in "
                    f"simulation ({seen:.4g} seen), so v_bar = 1.25 x {max(seen, v_bar):.4g}")
            declared = {o: dict(d, source="refined by simulation")
                        for o, d in cert.declared_speed.items()}
            cert = dataclasses.replace(cert, scenario=scenario.name, declared_speed=declared,
                                       notes=[*cert.notes, note],
                                       time=time.perf_counter() - t0)
    if use_cache:
        _CACHE[key] = cert
    return cert
