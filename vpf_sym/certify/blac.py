"""BLAC with the controller's own LAC, at the level where the motion rests (MATH.md §6).

The rigorous [11]/[12] bounds of :mod:`~vpf_sym.certify.certify` are on ``Gamma`` with the
ideal LAC (``V2t = 1``, on everywhere, either sense). The controller's LAC differs in three
ways, each handled here:

1. **Rest level.** The motion rests where the normal law balances the drift (pointwise
   ``alpha1'``: ``V2n* = -phi0 / (-phi0 + eps m)``, :mod:`~vpf_sym.control._pointwise`), where
   ``V2t <= 1``. :func:`rest_alpha2` sizes ``alpha2`` there along the built LAC direction with
   the controller's own rule (:func:`vpf_sym.control.gains.rest_states`,
   :func:`~vpf_sym.control.gains.lac_gain`: one implementation for both); :func:`rest_check`
   re-checks ``Xi_dot < 0`` on an independent, denser sample (sampled: the fields are BEM
   tables). Works in N-D too (projected goal direction, MATH.md §7).
2. **Switch-off on Gamma_T.** Where ``chi_T > 0`` the LAC is (partly) off, so the PD alone
   must not leave a rest point there: :func:`gamma_t_regions` maps the support of ``chi_T`` (2-D)
   into boxes of the certifier's cell parameters, on which
   ``max(phi0 - A, sigma f_t - F_n (k + B u_out) - alpha2 W k sin(Theta)) > 0`` is bounded
   rigorously over the whole band ``0 <= q_n <= delta`` (:mod:`~vpf_sym.certify._gt_pull`,
   which derives it: ``phi0 = e_n^T f_x(q, 0)``, positive = the PD sweeps the arm out of the
   band; ``A >= `` the LAC's inward pull with ``Q_t`` orthogonal to the tilted ``Q_n``;
   ``sigma f_t``: the tangential drift toward ``xi_r``, less what the PPC force ``F_n`` that
   a rest point needs and the LAC can turn away from it through the tilt; the angle and sense
   of ``Q_n`` and ``W >= V2t (1 - chi_T)`` per piece of each box). On the strip around the
   cut ``rho_r`` (where ``sigma`` fades) ``phi0 - A > 0`` alone is required.
3. **Cut fades.** Within the smoothing width of ``rho_n`` (the repelling cut at ``xi_n``)
   ``|Q_t| < 1/2``: excluded (MATH.md §6: the chart has a cut there), and reported.
4. **N-D (joint-space balls).** [11r] stays sampled (its acceleration form), and
   :mod:`~vpf_sym.certify._nd_blac` adds the rigorous force form: no rest point in the whole
   band off two small caps (round ``xi_r`` and round the source of the projected goal
   direction), [11rF] where the LAC is on and [GT] where it is switched off. A bound that does
   not reach > 0 within its time limit is reported as sampled, with the bound reached.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vpf_sym.certify import _gt_pull, _nd_blac
from vpf_sym.control._pointwise import EPS_KEY
from vpf_sym.exceptions import CertificationError

__all__ = ["EPS_FRACTION", "gamma_t_regions", "lac_setup", "pointwise_eps", "rest_alpha2",
           "rest_check"]

EPS_FRACTION = 0.1  # eps of the pointwise alpha1' = this x sup_Gamma (-phi0)_+ / m (sampled)
N_SIZE = 192  # Gamma samples that size alpha2 (2-D: uniform in the curve parameter)
N_CHECK = 1024  # Gamma samples of the independent check
N_SIZE_ND, N_CHECK_ND = 4096, 4096  # N-D: random points of Gamma (sparse in 5 dimensions)
ARC_SAMPLES = 257  # parameter samples per root box when mapping Gamma_T arcs into cells
FADE = 0.5  # |Q_t| below this: inside a cut's fade (excluded); on-weight below: Gamma_T


def pointwise_eps(oc, n: int = 256) -> float:
    """``eps`` of the pointwise law: ``EPS_FRACTION x`` the largest sampled rest pull
    ``(-e_n^T f_x(q, 0))_+ / m`` on ``Gamma``. Any ``eps > 0`` gives (13a); its size only sets
    the rest level (smaller: nearer ``Gamma_delta_d``, more LAC authority, stiffer normal law)."""
    rng = np.random.default_rng(1)
    worst = 0.0
    for cell in oc.cells:
        lo, hi = cell.roots(0.0)
        k = rng.integers(0, lo.shape[0], n)
        y = lo[k] + rng.random((n, lo.shape[1])) * (hi[k] - lo[k])
        phi0 = np.array([float(cell.rest_phi(yi)) for yi in y])
        m = np.array([float(cell.m(yi)) for yi in y])
        worst = max(worst, float(np.max(np.maximum(-phi0, 0.0) / m)))
    if not worst > 0:
        worst = 1.0  # no inward drift anywhere on Gamma: any positive floor will do
    return EPS_FRACTION * worst


def lac_setup(scenario, robot, obstacle, gains: dict):
    """The obstacle's band field with the controller's LAC for ``gains`` (built exactly as
    :func:`vpf_sym.control.build_controller` does, so a later build hits the same cache) and
    ``direction(x (m, dim)) -> (t (m, dim), on-weight (m,))``; also the PD."""
    from vpf_sym.control.bands import band_field
    from vpf_sym.control.controller import _blind_plane, _with_lac
    from vpf_sym.control.fields import blind_direction
    from vpf_sym.control.pd import PDController

    dim, space, frame = scenario.field_dim, scenario.space, scenario.frame
    pd = PDController.from_scenario(scenario, robot)
    fld = band_field(obstacle, dim, getattr(scenario.steering, "fields", "harmonic"))
    mode = scenario.steering.mode
    if mode not in ("vpf", "blind"):
        raise CertificationError(f"mode '{mode}' has no LAC to certify")
    plane = None
    sense = -1.0 if getattr(scenario.steering, "circulation", "ccw") == "cw" else 1.0
    if mode == "vpf":
        fld = _with_lac(scenario, robot, pd, fld, gains, space, dim, frame, obstacle)
    else:
        plane = _blind_plane(scenario, robot, fld, dim)

    def direction(x):
        smp = fld.sample(x)
        if mode == "vpf":
            return smp.Qt, 1.0 - smp.chi_T
        return blind_direction(smp.Qn, sense, plane), np.ones(len(x))
    return fld, direction, pd


def _rest(fld, scenario, robot, pd, gains: dict, n: int, seed: int):
    from vpf_sym.control.gains import _Dyn, gamma_samples, key_points, rest_states

    space, dim, frame = scenario.space, scenario.field_dim, scenario.frame
    dyn = _Dyn(robot, pd, space, dim, frame)
    keys = key_points(fld, scenario, robot, pd, space, dim, frame)
    p, nrm, _ = gamma_samples(fld, n, np.random.default_rng(seed), keys)
    return rest_states(fld, dyn, p, nrm, float(gains["alpha1"]),
                       np.asarray(scenario.target, dtype=float), eps=gains.get(EPS_KEY))


def rest_alpha2(fld, direction, scenario, robot, pd, gains: dict, margin: float,
                n: int | None = None) -> tuple[float, float]:
    """``alpha2`` the built LAC needs at the rest levels (``(1 + margin) sup (-t^T f_x)_+ /
    (V2t w t^T Lambda^-1 t)``, MATH.md [11]-[12] along the LAC direction ``t``, on-weight
    ``w``; the controller's :func:`~vpf_sym.control.gains.lac_gain`) and the smallest ``V2t``
    over those rest states (no floor)."""
    from vpf_sym.control.gains import lac_gain

    n = n or (N_SIZE if fld.dim == 2 else N_SIZE_ND)
    rest = _rest(fld, scenario, robot, pd, gains, n, seed=0)
    v2t = min((r[3] for r in rest), default=1.0)
    return lac_gain(fld, rest, direction, margin), float(v2t)


def rest_check(fld, direction, scenario, robot, pd, gains: dict, n: int | None = None) -> dict:
    """Sampled ``Xi_dot < 0`` at the rest levels with the built LAC (MATH.md §6 numerical
    certificate): ``mu = t^T f_x + alpha2 V2t w t^T Lambda^-1 t`` (the tangential acceleration
    toward ``xi_r`` from rest) over ``n`` independent samples of Gamma with inward drift,
    where the LAC is on (``w >= 1/2``) and outside the cut fades (``|t| >= 1/2``: in N-D this
    excludes a ball round ``xi_r``, where the projected goal direction vanishes, and round its
    source). The same ``mu`` where the LAC is off is reported as ``min_mu_off``.

    Returns:
        ``min_mu`` [field units/s^2] (inf when no state qualifies), ``worst`` (the rest point,
        (dim,) list), ``states`` (count checked), ``off`` (states with ``w < 1/2``, not
        counted in ``min_mu``), ``min_mu_off``, ``fade`` (states inside a cut's fade:
        excluded), ``samples``.
    """
    n = n or (N_CHECK if fld.dim == 2 else N_CHECK_ND)
    rest = _rest(fld, scenario, robot, pd, gains, n, seed=2)
    out_n = n
    a2 = float(gains["alpha2"])
    out: dict = {"min_mu": np.inf, "worst": None, "states": 0, "off": 0, "fade": 0,
                 "samples": out_n, "min_mu_off": np.inf}
    for x, fx, Li, v2t in rest:
        t, w = direction(x[None])
        t, w = t[0], float(w[0])
        if not np.linalg.norm(t) >= FADE:
            out["fade"] += 1
            continue
        mu = float(t @ fx) + a2 * v2t * w * float(t @ Li @ t)
        if w < FADE:  # LAC (mostly) off: Gamma_T, the [GT] condition's business
            out["off"] += 1
            out["min_mu_off"] = min(out["min_mu_off"], mu)
            continue
        out["states"] += 1
        if mu < out["min_mu"]:
            out["min_mu"], out["worst"] = mu, [float(c) for c in x]
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``(i0, i1)`` (inclusive, ``i1`` may exceed ``len - 1``: periodic) of True."""
    n = len(mask)
    if mask.all():
        return [(0, n - 1)]
    start = int(np.flatnonzero(~mask)[0])  # begin the scan on a False
    runs, i0 = [], None
    for j in range(start, start + n + 1):
        on = bool(mask[j % n])
        if on and i0 is None:
            i0 = j
        elif not on and i0 is not None:
            runs.append((i0, j - 1))
            i0 = None
    return runs


def _arcs(fld) -> list[tuple[float, float, float]]:
    """Arcs ``(s_lo, s_hi, sigma)`` of the support of ``chi_T`` (parameter units, ``s_hi``
    may pass the period): ``sigma`` = sign of ``Q_t . R90 e_n`` there, 0 on the strip around
    the cut ``rho_r`` (every level's crossing, widened by the fade width)."""
    lac, crv = fld.lac, fld.curve
    P = float(crv.period)
    grid, chi = np.asarray(lac.chi_grid), np.asarray(lac.chi_s)
    h = P / len(grid)
    out = []
    for i0, i1 in _runs(chi > 0):
        lo, hi = i0 * h - h, i1 * h + h
        mid = 0.5 * (lo + hi)
        sr = mid + np.mod(np.asarray(lac.s_r) - mid + 0.5 * P, P) - 0.5 * P
        pieces = [(lo, hi)]
        if np.any((sr >= lo) & (sr <= hi)):
            a, b = float(sr.min()) - lac.width, float(sr.max()) + lac.width
            pieces = [(lo, a), (a, b), (b, hi)]
        for j, (a, b) in enumerate(pieces):
            if b <= a:
                continue
            sigma = 0.0 if (len(pieces) == 3 and j == 1) else _side_sign(fld, a, b)
            out.append((a, b, sigma))
    return out


def _side_sign(fld, a: float, b: float) -> float:
    """Sign of ``Q_t . R90 e_n`` along an arc (checked constant where ``|Q_t| > 0.1``)."""
    s = np.linspace(a, b, 33)
    x = fld.curve.point(np.mod(s, fld.curve.period), np.full(s.shape, 0.5 * fld.delta))
    smp = fld.sample(x)
    e = fld.region.normal(x)
    tau = np.stack([-e[:, 1], e[:, 0]], axis=1)
    d = np.sum(smp.Qt * tau, axis=1)
    sig = np.sign(d[np.abs(d) > 0.1])
    if len(sig) == 0 or not np.all(sig == sig[0]):
        raise CertificationError("the LAC direction changes sense inside a Gamma_T arc away "
                                 "from the cut rho_r: cannot certify the switch-off region")
    return float(sig[0])


def gamma_t_regions(oc, fld) -> list[tuple[Any, np.ndarray, np.ndarray, float]]:
    """``(cell, lower, upper, sigma)``: parameter boxes (t in ``[0, delta]``) covering the band
    over the support of ``chi_T`` (a superset: every root box's along-parameter is sampled
    ``ARC_SAMPLES`` times and each sample interval whose feet meet an arc is kept)."""
    if fld.lac is None or not hasattr(fld, "curve"):
        return []
    crv = fld.curve
    P = float(crv.period)
    arcs = _arcs(fld)
    out = []
    for cell in oc.cells:
        lo_all, hi_all = cell.roots(oc.delta)
        for lo, hi in zip(lo_all, hi_all, strict=True):
            free = [j for j in range(1, lo.size) if hi[j] > lo[j]]
            if len(free) != 1:
                raise CertificationError(f"cell '{cell.name}': expected one parameter along "
                                         "Gamma per root box (2-D)")
            j = free[0]
            p = np.linspace(lo[j], hi[j], ARC_SAMPLES)
            y = np.tile(lo, (ARC_SAMPLES, 1))
            y[:, 0] = 0.0
            y[:, j] = p
            s = crv.project(np.asarray(cell.x(y.T)).T)[0]
            for a, b, sigma in arcs:
                s0 = a + np.mod(s[:-1] - a, P)  # each interval's start in [a, a + P)
                s1 = s0 + (np.mod(s[1:] - s[:-1] + 0.5 * P, P) - 0.5 * P)
                smin, smax = np.minimum(s0, s1), np.maximum(s0, s1)
                hit = ((smax >= a) & (smin <= b)) | ((smax - P >= a) & (smin - P <= b))
                if np.any(hit):
                    k = np.flatnonzero(hit)
                    blo, bhi = lo.copy(), hi.copy()
                    blo[j], bhi[j] = p[k[0]], p[k[-1] + 1]
                    out.append((cell, blo, bhi, sigma))
    return out


def size_alpha2(scenario, robot, obstacle, assemble, alpha2: float, margin: float,
                fixed: bool, iterations: int = 3):
    """``alpha2`` for the built LAC: the larger of the rigorous [12] value given (``alpha2``,
    ideal LAC on Gamma) and :func:`rest_alpha2` (the controller's LAC at the rest levels),
    iterated because the gains move the partition (its rollouts use ``alpha1``).

    Args:
        assemble: ``alpha2 -> gains dict`` (the caps depend on ``alpha2`` through ``k``).
        fixed: ``alpha2`` was given explicitly: only check it.

    Returns:
        ``(alpha2, info)``, ``info`` = dict(field, direction, pd, rest_alpha2, v2t_min).
    """
    info: dict = {}
    for _ in range(iterations):
        fld, direction, pd = lac_setup(scenario, robot, obstacle, assemble(alpha2))
        a2_rest, v2t = rest_alpha2(fld, direction, scenario, robot, pd, assemble(alpha2), margin)
        info = {"field": fld, "direction": direction, "pd": pd, "rest_alpha2": a2_rest,
                "v2t_min": v2t}
        if fixed or a2_rest <= alpha2 * (1 + 1e-9):
            break
        alpha2 = a2_rest
    return alpha2, info


def lac_conditions(scenario, robot, oc, b: dict, g: dict, info: dict, a2_req: float,
                   opts: dict) -> tuple[list, list[str]]:
    """The BLAC conditions of one obstacle (module docstring), appending bounds to ``b``.

    Returns:
        ``(conditions, notes)``.
    """
    import casadi as ca

    from vpf_sym.certify.certify import _condition, _merge, _mu_bound, _state_fns, _three_ways

    name, alpha2 = oc.name, float(g["alpha2"])
    conds, notes = [], []
    tight = dict(opts, rel_gap=opts["rel_gap"] / 5)
    a2_rest, v2t = info["rest_alpha2"], info["v2t_min"]
    if "f_t" in b:
        conds.append(_condition(
            "[12] alpha2 > sup abs(f_t) / inf B on Gamma", name, a2_req, alpha2,
            f"sup|f_t| <= {b['f_t'].rigorous:.6g}, inf B >= {b['B'].rigorous:.6g}; the built "
            f"LAC needs {a2_rest:.4g} at the rest levels (smallest V2t there {v2t:.3g}, no "
            "floor; sampled)", strict=True))
        mu = _mu_bound(oc, alpha2, opts)
        b["mu"] = mu
        conds.append(_condition(
            "[11] Xi_dot < 0 on Gamma off xi_r: inf (alpha2 B - abs(f_t)) > 0", name, 0.0,
            mu.rigorous, "rigorous inf over all of Gamma, ideal LAC (on everywhere, V2t = 1)",
            strict=True))
        parts, lmax = [], []
        for cell in oc.cells:
            if cell.blac_force is None or cell.blac_lmax is None:
                continue
            _, y_state = _state_fns(oc, cell)
            gl, gh = cell.roots(0.0)
            y = ca.SX.sym("y", gl.shape[1])
            absF = ca.Function("abs_F_t", [y], [ca.fabs(cell.blac_force(y))])
            parts.append(_three_ways(absF, gl, gh, "max", "sup abs(tau^T J^-T (u_g - g)) on "
                                     "Gamma", y_state, **tight))
            lmax.append(_three_ways(cell.blac_lmax, gl, gh, "max",
                                    "sup lambda_max(Lambda) on Gamma", y_state, **tight))
        if parts:
            b["F_t"], b["lambda_max"] = _merge(parts), _merge(lmax)
            conds.append(_condition(
                "[12F] force form: alpha2 > sup abs(tau^T J^-T (u_g(q,0) - g)) on Gamma", name,
                b["F_t"].rigorous, alpha2, "energy argument (MATH.md §6): the critical set of "
                "U = PD potential + alpha2 |xi - xi_r| on the clamped Gamma is {xi_r}",
                strict=True))
            cons = b["f_t"].rigorous * b["lambda_max"].rigorous
            notes.append(f"{name}: conservative [12] alpha2 >= sup|f_t| sup lambda_max(Lambda) = "
                         f"{cons:.4g}: {'holds' if alpha2 >= cons else 'does not hold'} "
                         f"(alpha2 = {alpha2:.4g}; not required, [12] is the sharper bound)")
    chk = rest_check(info["field"], info["direction"], scenario, robot, info["pd"], g)
    conds.append(_condition(
        "[11r] Xi_dot < 0 at the rest levels, built LAC: inf (t^T f_x + alpha2 V2t w B_t) > 0",
        name, 0.0, chk["min_mu"], f"sampled at {chk['states']} rest states of "
        f"{chk['samples']} Gamma samples, worst at {chk['worst']} ({chk['fade']} in the "
        f"fade of a cut: excluded; "
        f"{chk['off']} with the LAC off, Gamma_T, where the drift alone gives "
        f"min {chk['min_mu_off']:.3g}: see [GT])", strict=True))
    conds[-1] = _with_method(conds[-1], "sampled (the built controller's fields)")
    regions = gamma_t_regions(oc, info["field"])
    if regions and all(isinstance(c.rest_phi, ca.Function) and isinstance(c.blac_ft, ca.Function)
                       for c, *_ in regions):
        gt, gi = _gt_pull.gt_bound(oc, info["field"], regions, alpha2, opts)
        b["gamma_t"] = gt
        conds.append(_condition(
            "[GT] LAC off on Gamma_T leaves no rest point: inf max(phi0 - A, sigma f_t - "
            "F_n (k + B u_out) - alpha2 W k sin(Theta)) > 0", name, 0.0, gt.rigorous,
            f"rigorous over 0 <= q_n <= delta on {gi['pieces']} pieces of {len(regions)} "
            "parameter boxes covering supp chi_T (_gt_pull: the LAC's normal pull "
            "A = alpha2 W (k + m u_in), Q_t orthogonal to the tilted Q_n; F_n the PPC force a "
            "rest point needs, whose tangential part the tilt turns away from xi_r by u_out; "
            "k, m, B pointwise, per piece W >= V2t (1 - chi_T) and the angle and sense of "
            "Q_n from the Bernstein enclosure over the piece's (s, q) range: largest "
            f"{np.degrees(gi['theta_max']):.3g} deg, {np.degrees(gi['theta_worst']):.3g} deg "
            f"and W = {gi['weight_worst']:.3g} at the worst piece"
            f"{'' if gi['tan_finite'] else '; sup V_q >= 0 in some box: sin(Theta) = 1 there'}"
            "; only phi0 - A on the strip round the cut rho_r)", strict=True))
        if getattr(scenario.steering, "clamp", False):
            notes.append(f"{name}: [GT] assumes F_n >= 0: the clamp's inward force over the "
                         "fade of chi_T is not covered")
    elif info["field"].lac is not None and hasattr(info["field"], "curve"):
        notes.append(f"{name}: Gamma_T condition not bounded rigorously (joint-space cells)")
    elif info["field"].dim != 2:
        nd = _nd_blac.nd_rest_problem(scenario, robot, oc, info["field"], g)
        if nd is None:
            notes.append(f"{name}: N-D BLAC is sampled only ([11r]): the rigorous rest-point "
                         "check covers joint-space balls with the projected-goal LAC; the "
                         "switch-off region Gamma_T is not certified (LAC-off rest states: "
                         f"drift toward xi_r >= {chk['min_mu_off']:.3g})")
        else:
            nd_conds, nd_notes = _nd_blac.nd_conditions(nd, name, b, opts)
            conds.extend(nd_conds)
            notes.extend(nd_notes)
    return conds, notes


def _with_method(c, method: str):
    import dataclasses

    return dataclasses.replace(c, method=method)
