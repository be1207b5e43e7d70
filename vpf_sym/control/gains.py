"""Steering gains: explicit, "default" (sampled bounds of MATH.md [8a], [8b], [12]), "certified".

"certified" (:func:`gains_from_certificate`) selects the pointwise ``alpha1'`` (gain
``alpha1_eps``, :mod:`~vpf_sym.control._pointwise`; ``alpha1`` is then its cap), and the
certifier sizes ``alpha2`` with :func:`rest_states` / :func:`lac_gain` below: one rest-level
rule for both policies (no floor on ``V2t``).

"default" evaluates the bounds numerically (not rigorously) on samples, with a margin:

* Declared speeds (MATH.md §4: "verified a posteriori by simulation"): ``certify.max_speed``
  / ``max_normal_speed`` if given, else ``SPEED_FACTOR`` times those of the PD-only motion from
  the start (the energy bound is far too loose for arms with light distal links: ur5 gives
  ~100 rad/s): ``v_bar`` its peak field speed, ``v_bar_n`` its peak inward normal speed in the
  band, ``K_bar`` its peak kinetic energy.
* ``alpha1 >= (1+margin) sup (-phi_n)_+ / m`` over points of ``A_delta_d`` x velocities
  ``|v| <= v_bar`` (task: field velocity; joint: ``|dq|``, the set of [8a]; the kinetic-energy
  ellipsoid used before let light wrists spin at tens of rad/s and gave alpha1 ~ 5e4 on the
  ur5), ``phi_n = e_n^T f_x + v^T grad^2 q_n v``, ``m = e_n^T J D^-1 J^T e_n``. The sup of the
  ratio satisfies (13a) pointwise like [8a]'s ``sup(-phi_n)_+ / inf m`` but is far smaller
  for arms with light distal links. For "vpf"/"blind" (:func:`refine_alpha2`) the LAC's own
  normal push ``alpha2 V2t (1-chi_T) (-e_n^T Lambda^-1 t)_+ / m`` (MATH.md [7], ``u_t`` in
  ``phi_n``) is added pointwise with the built LAC direction ``t``.
* ``c_qdot = (1+margin) v_bar_n / (delta_d a_min inf m)`` ([8b], ``a = 1``).
* ``alpha2 = (1+margin) sup (-t^T f_x(q, 0))_+ / (V2t(q_n*) t^T Lambda^-1 t)`` over the rest
  states (Gamma samples whose drift points inward, at the normal rest level ``q_n*``:
  ``alpha1 V2n m = (-phi_n)_+``), ``t`` the LAC direction there where the LAC is on
  (:func:`refine_alpha2`, once the LAC is built) or, before, the worst case ``t = -P_n f_x``
  ([11]-[12] with ``B = t^T Lambda^-1 t``, at the level where the motion rests, MATH.md §6
  numerical certificate; no floor on ``V2t``). ``alpha1`` moves that level, so
  :func:`refine_alpha2` iterates the pair to a fixed point. N-D samples of Gamma always
  include the feet of :func:`key_points` (start, band entry of the PD-only path).
"""

from __future__ import annotations

import numpy as np

from vpf_sym.control._gamma_samples import area_samples, gamma_project
from vpf_sym.control._ik import try_inverse_kinematics
from vpf_sym.control._pointwise import rest_v2n
from vpf_sym.control.fields import BandField
from vpf_sym.exceptions import CertificationError, ScenarioError

__all__ = [
    "GAIN_KEYS", "default_gains", "explicit_gains", "gains_from_certificate", "gamma_project",
    "gamma_samples", "key_points", "lac_gain", "refine_alpha2", "rest_states",
]

GAIN_KEYS = ("alpha1", "c_qdot", "alpha2", "v_sat", "d_c", "alpha1_eps")
N_POINTS = 48  # sample points of A_delta_d
N_VEL = 6  # velocities per point (plus rest)
SPEED_FACTOR = 1.5  # declared speed bounds = this times the free motion's


def gamma_samples(field: BandField, k: int, rng: np.random.Generator,
                  include=None) -> tuple:
    """``k`` points of Gamma (k, dim), their normals (k, dim) (and 2-D parameters or None).

    2-D curves: ``k`` evenly spaced curve parameters (arc length for line-arc curves, the
    angle for ellipses). N-D: the feet on Gamma of the field points ``include`` (j, dim) first
    (e.g. where the motion meets the band, see :func:`key_points`: random samples can miss the
    small patch where the SPF stalls), then ``k`` independent draws from Gamma's area measure
    (:func:`~vpf_sym.control._gamma_samples.area_samples`: exact for balls, inflated boxes and
    ellipsoids).
    """
    if hasattr(field, "curve"):
        crv = field.curve  # type: ignore[attr-defined]
        s = np.arange(k) * crv.period / k
        p, n = crv.frame(s)
        return p, n, s
    return area_samples(field, k, rng, include)


def key_points(field: BandField, scenario, robot, pd, space: str, dim: int, frame) -> np.ndarray:
    """Field points (j, dim) whose foot on Gamma every N-D sampling of Gamma includes: the
    start's field point, and where the PD-only motion from the start first enters the band
    (if it does; that is where an SPF motion stalls). Empty for 2-D curve fields."""
    if hasattr(field, "curve"):
        return np.zeros((0, dim))
    Q, _ = free_motion(scenario, robot, pd, horizon=min(float(scenario.sim.duration), 30.0))
    X = Q if space == "joint" else np.array([robot.fk(q, frame)[:dim] for q in Q])
    out = [X[0]]
    inb = np.flatnonzero(field.signed_distance(X) < field.delta)
    if len(inb):
        out.append(X[inb[0]])
    return np.array(out)


class _Dyn:
    """Field-space dynamics quantities at a configuration (MATH.md [18])."""

    def __init__(self, robot, pd, space, dim, frame):
        self.robot, self.pd, self.space, self.dim, self.frame = robot, pd, space, dim, frame

    def config(self, x, seed):
        """Configuration with field point ``x`` near ``seed``; None if out of reach."""
        if self.space == "joint":
            return np.asarray(x, dtype=float)
        return try_inverse_kinematics(self.robot, x, seed, self.dim, self.frame)

    def terms(self, q, dq, J=None):
        """``f_x`` (dim,), ``Lambda^-1`` (dim, dim), ``J`` (dim, nq) (MATH.md [3], [18]):
        ``f = D^-1 (u_g - c - g)`` by ABA; ``f_x = J f + Jdot dq`` with ``Jdot dq`` exact
        (``Robot.jacobian_dot_dq``: the frame's classical acceleration at ``ddq = 0``).
        ``J``: the field Jacobian at ``q`` if already known (task space)."""
        r = self.robot
        Dm = r.D(q)
        rhs = r.forward_dynamics(q, dq, self.pd(q, dq))
        if self.space == "joint":
            return rhs, np.linalg.inv(Dm), None
        if J is None:
            J = r.jacobian(q, self.frame)[: self.dim]
        jd_dq = r.jacobian_dot_dq(q, dq, self.frame)[: self.dim]
        return J @ rhs + jd_dq, J @ np.linalg.solve(Dm, J.T), J


_FREE: dict = {}  # last few PD-only motions (one build asks for the same one several times)


def free_motion(scenario, robot, pd, dt: float = 0.01, horizon: float = 30.0):
    """PD-only motion from the start (LSODA, stiff-safe): ``Q``, ``dQ`` (k, nq) every ``dt``."""
    key = (id(robot), tuple(scenario.start), None if scenario.start_velocity is None
           else tuple(scenario.start_velocity), tuple(pd.target), tuple(pd.kp), tuple(pd.kd),
           pd.robot is None, dt, horizon)
    hit = _FREE.get(key)
    if hit is not None and hit[0] is robot:
        return hit[1], hit[2]
    Q, dQ = _free_motion(scenario, robot, pd, dt, horizon)
    if len(_FREE) > 8:
        _FREE.clear()
    _FREE[key] = (robot, Q, dQ)
    return Q, dQ


def _free_motion(scenario, robot, pd, dt: float, horizon: float):
    from scipy.integrate import solve_ivp

    q = np.asarray(scenario.start, dtype=float)
    dq = (np.zeros_like(q) if scenario.start_velocity is None
          else np.asarray(scenario.start_velocity, dtype=float))
    n = len(q)

    def rhs(_, y):
        return np.concatenate([y[n:], robot.forward_dynamics(y[:n], y[n:], pd(y[:n], y[n:]))])

    t = np.arange(0.0, horizon, dt)
    sol = solve_ivp(rhs, (0.0, horizon), np.concatenate([q, dq]), method="LSODA", t_eval=t,
                    rtol=1e-6, atol=1e-8)
    return sol.y[:n].T, sol.y[n:].T


def speed_bounds(field: BandField, scenario, robot, pd, dyn: _Dyn) -> tuple[float, float, float]:
    """Declared speeds from the free motion, times ``SPEED_FACTOR``: field-space speed
    ``v_bar``, inward normal speed ``v_bar_n`` on reaching ``A_delta_d`` (the largest inward
    normal speed of the free path inside the band; ``v_bar`` if it never enters), and kinetic
    energy ``K_bar``. Overridden by ``certify.max_speed`` / ``max_normal_speed``."""
    Q, dQ = free_motion(scenario, robot, pd, horizon=min(float(scenario.sim.duration), 30.0))
    if dyn.space == "joint":
        X, V = Q, dQ
    else:
        X = np.array([robot.fk(q, dyn.frame)[: dyn.dim] for q in Q])
        V = np.array([robot.jacobian(q, dyn.frame)[: dyn.dim] @ v for q, v in zip(Q, dQ,
                                                                               strict=True)])
    kin = max(0.5 * float(v @ robot.D(q) @ v) for q, v in zip(Q[::10], dQ[::10], strict=True))
    vbar = SPEED_FACTOR * float(np.max(np.linalg.norm(V, axis=1)))
    smp = field.sample(X)
    inb = (smp.q > 0) & (smp.q < field.delta)
    vn = -np.sum(smp.Qn * V, axis=1)
    vbar_n = SPEED_FACTOR * float(np.max(vn[inb])) if np.any(inb) and np.max(vn[inb]) > 0 else vbar
    vbar = scenario.certify.max_speed or vbar
    vbar_n = scenario.certify.max_normal_speed or vbar_n
    return max(vbar, 1e-6), max(vbar_n, 1e-6), SPEED_FACTOR**2 * kin


def _ppc_samples(field: BandField, scenario, robot, dyn: _Dyn, vbar: float,
                 rng: np.random.Generator) -> dict:
    """Samples of ``A_delta_d`` for [8a]: points (k, dim), configurations, ``Q_n`` there,
    ``worst`` (k,) = ``sup_v (-phi_n)_+ / m`` over ``|v| <= v_bar`` (plus rest), ``m`` (k,) and
    ``Lambda^-1`` (k, dim, dim) at rest.

    The velocity set is the declared ``|v| <= v_bar`` of [8a] in both spaces (joint space:
    ``|dq| <= v_bar``). The kinetic-energy ellipsoid ``dq' D dq <= 2 K_bar`` used before lets
    the light wrist joints of a 6-D arm spin at tens of rad/s, so the curvature and Coriolis
    terms inflated ``alpha1`` ~1e4-fold for speeds the motion never has.
    """
    p, n, _ = gamma_samples(field, N_POINTS, rng)
    seed_q = np.asarray(scenario.target, dtype=float)
    depth = rng.uniform(0.0, field.delta_d, len(p))
    pts = p + depth[:, None] * n
    configs, keep = [], []
    for i, x in enumerate(pts):
        q = dyn.config(x, seed_q)
        if q is not None:  # unreachable band points cannot be visited: skip them
            seed_q = q
            configs.append(q.copy())
            keep.append(i)
    if not configs:
        raise CertificationError("no point of the inner band is reachable by the arm")
    pts = pts[keep]
    dim = dyn.dim
    hess = field.region.hessian(pts) if dyn.space == "joint" or dim == field.region.dim else None
    Qn = field.sample(pts).Qn
    worst, ms, Lis = np.zeros(len(pts)), np.zeros(len(pts)), []
    for i, q in enumerate(configs):
        e = Qn[i]
        _, Li0, J = dyn.terms(q, np.zeros_like(q))
        w = -np.inf
        for k in range(N_VEL + 1):
            v = np.zeros(dim)
            if k:
                v = rng.normal(size=dim)
                v *= vbar * rng.uniform(0.2, 1.0) / np.linalg.norm(v)
            dq = v if J is None else np.linalg.lstsq(J, v, rcond=None)[0]
            fx, Li, _ = dyn.terms(q, dq)
            vx = v if J is None else J @ dq
            phi = e @ fx + (vx @ hess[i] @ vx if hess is not None else 0.0)
            w = max(w, -phi / float(e @ Li @ e))
        worst[i] = w
        ms[i] = float(e @ Li0 @ e)
        Lis.append(Li0)
    return {"points": pts, "configs": configs, "Qn": Qn, "worst": worst, "m": ms,
            "Li": np.array(Lis)}


def default_gains(field: BandField, scenario, robot, pd, space: str, dim: int, frame=None,
                  margin: float | None = None, seed: int = 0) -> dict:
    """Gains from sampled bounds (module docstring). Returns the gain dict plus diagnostics."""
    margin = scenario.certify.margin if margin is None else margin
    rng = np.random.default_rng(seed)
    dyn = _Dyn(robot, pd, space, dim, frame)
    vbar, vbar_n, _ = speed_bounds(field, scenario, robot, pd, dyn)
    smp = _ppc_samples(field, scenario, robot, dyn, vbar, rng)
    m_min = float(np.min(smp["m"]))
    if not m_min > 0:
        raise CertificationError("inverse effective mass m <= 0 in the band: singular arm there")
    e, Li, m = smp["Qn"], smp["Li"], smp["m"]
    coup = float(np.max(np.linalg.norm(np.einsum("kij,kj->ki", Li, e) - m[:, None] * e, axis=1)
                        / m))
    c_qdot = (1 + margin) * vbar_n / (field.delta_d * m_min)
    a1 = max((1 + margin) * max(float(np.max(smp["worst"])), 0.0), 1e-3)
    keys = key_points(field, scenario, robot, pd, space, dim, frame)
    p, n, _ = gamma_samples(field, N_POINTS, np.random.default_rng(seed), keys)
    rest = rest_states(field, dyn, p, n, a1, np.asarray(scenario.target, dtype=float))
    a2 = lac_gain(field, rest, None, margin)
    return {"alpha1": a1, "c_qdot": c_qdot, "alpha2": a2,
            "v_sat": 2.0 * vbar, "d_c": c_qdot, "v_bar": vbar, "v_bar_n": vbar_n,
            "m_min": m_min, "margin": margin, "coupling": coup, "alpha1_ppc": a1}


def refine_alpha2(gains: dict, field: BandField, scenario, robot, pd, space, dim, frame,
                  direction, iterations: int = 3) -> dict:
    """Default gains with ``alpha2`` recomputed along the built LAC ``direction`` and
    ``alpha1`` raised by the LAC's normal coupling (``default_gains`` alone returns the
    PPC-only ``alpha1``, right for mode "spf").

    Coupling (MATH.md [7]: ``phi_n`` includes ``e_n' Lambda^-1 u_t``): at each sample of
    ``A_delta_d`` the LAC force ``alpha2 V2t w t`` (``w`` = the on-weight ``direction``
    returns, ``1 - chi_T``) adds ``alpha2 w e_n' Lambda^-1 t`` to the normal acceleration, so
    ``alpha1 = (1+margin) sup_i [worst_i + alpha2 w_i (-e_n' Lambda^-1 t)_+ / m_i]`` (pointwise,
    with the actual direction and sign; the former bound ``alpha2 sup |P_n Lambda^-1 e_n| / m``
    took the worst tangent direction everywhere, ~100x larger on the ur5). ``alpha1`` sets the
    rest level where ``alpha2`` is sized (MATH.md §6), so the two are iterated to a fixed
    point (``iterations`` rounds; each only raises ``alpha1``).
    """
    margin = gains["margin"]
    dyn = _Dyn(robot, pd, space, dim, frame)
    smp = _ppc_samples(field, scenario, robot, dyn, gains["v_bar"], np.random.default_rng(0))
    t, w = direction(smp["points"])
    lam_t = np.einsum("kij,kj->ki", smp["Li"], t)
    v2t = field.sample(smp["points"]).V2t
    push = np.maximum(-np.sum(smp["Qn"] * lam_t, axis=1), 0.0) * w * v2t / smp["m"]
    base = np.maximum(smp["worst"], 0.0)
    keys = key_points(field, scenario, robot, pd, space, dim, frame)
    p, n, _ = gamma_samples(field, N_POINTS, np.random.default_rng(0), keys)
    target = np.asarray(scenario.target, dtype=float)
    a1 = gains["alpha1_ppc"]
    a2 = gains["alpha2"]
    for _ in range(iterations):
        rest = rest_states(field, dyn, p, n, a1, target)
        a2 = lac_gain(field, rest, direction, margin)
        a1_new = max((1 + margin) * float(np.max(base + a2 * push)), gains["alpha1_ppc"])
        if a1_new <= a1 * (1 + 1e-6):
            break
        a1 = a1_new
    out = dict(gains)
    out["alpha2"] = a2
    out["alpha1"] = a1
    out["coupling"] = float(np.max(push))
    return out


def rest_states(field: BandField, dyn: _Dyn, p, n, a1: float, seed_q,
                eps: float | None = None) -> list:
    """Normal rest states over Gamma samples whose drift points inward (MATH.md §6: the level
    ``q_n*`` with ``alpha1' V2n m = (-phi_n)_+`` at rest): ``(x*, f_x, Lambda^-1, V2t*)``.

    ``eps`` None: uniform ``alpha1' = a1``; else the pointwise law with floor ``eps`` and cap
    ``a1`` (:func:`~vpf_sym.control._pointwise.rest_v2n`, the one rule the certifier uses too).
    """
    out = []
    qs = np.linspace(field.delta_d, field.delta, 65)
    for i in range(len(p)):
        e = n[i]
        q0 = dyn.config(p[i] + 1e-3 * field.delta * e, seed_q)
        if q0 is None:
            continue
        seed_q = q0
        fx, Li, _ = dyn.terms(seed_q, np.zeros_like(seed_q))
        phi0 = float(e @ fx)
        if phi0 >= 0:
            continue
        v2_star = rest_v2n(phi0, float(e @ Li @ e), a1, eps)
        ray = field.sample(p[i] + qs[:, None] * e[None])
        q_star = float(np.interp(v2_star, ray.V2n[::-1], qs[::-1]))  # V2n decreases along ray
        x = p[i] + q_star * e
        v2t = float(field.sample(x[None]).V2t[0])
        q = dyn.config(x, seed_q)
        if q is None or v2t <= 0:
            continue
        fx, Li, _ = dyn.terms(q, np.zeros_like(q))
        out.append((x, fx, Li, v2t))
    return out


def lac_gain(field: BandField, rest: list, direction, margin: float) -> float:
    """``alpha2 = (1+margin) sup (-t^T f_x)_+ / (V2t t^T Lambda^-1 t)`` over the rest states
    (MATH.md [11]-[12] with ``B = t^T Lambda^-1 t``: from rest the LAC beats the tangential
    drift along its own direction ``t``). ``direction(x (1, dim)) -> (t (1, dim), weight)``
    gives the LAC direction and its on-weight (``1 - chi_T``; states with weight < 0.5 are
    skipped); None = the worst case ``t = -P_n f_x/|P_n f_x|`` (before the LAC is known)."""
    a2 = 0.0
    for x, fx, Li, v2t in rest:
        if direction is None:
            e = field.sample(x[None]).Qn[0]
            pt = fx - (fx @ e) * e
            nrm = float(np.linalg.norm(pt))
            if nrm == 0:
                continue
            t, w = -pt / nrm, 1.0
        else:
            t, w = direction(x[None])
            t, w = t[0], float(w[0])
            if w < 0.5 or not np.linalg.norm(t) > 0.5:
                continue
        a2 = max(a2, max(-float(t @ fx), 0.0) / (v2t * w * float(t @ Li @ t)))
    return (1 + margin) * a2


def explicit_gains(values: dict, defaults_fn) -> dict:
    """Explicit gains from the scenario; missing ones from ``defaults_fn()``.

    Raises:
        ScenarioError: unknown key or a non-positive value.
    """
    for k, v in values.items():
        if k not in GAIN_KEYS:
            raise ScenarioError(f"unknown gain '{k}' (known: {', '.join(GAIN_KEYS)})",
                                "steering.gains")
        if not (np.isfinite(v) and v >= 0):
            raise ScenarioError(f"gain '{k}' must be >= 0, got {v}", "steering.gains")
    out = dict(values)
    if any(k not in out for k in ("alpha1", "c_qdot", "alpha2", "v_sat")):
        base = defaults_fn()
        for k in GAIN_KEYS:
            if k in base:  # "alpha1_eps" is never defaulted: the uniform law unless given
                out.setdefault(k, base[k])
    out.setdefault("d_c", out["c_qdot"])
    return out


def gains_from_certificate(scenario, obstacle_name: str) -> dict:
    """Hook for ``gains = "certified"``: the gains of :func:`vpf_sym.certify.certify`.

    Raises:
        CertificationError: the certifier is not available or has no gains for the obstacle.
    """
    try:
        from vpf_sym.certify import certify  # type: ignore[attr-defined]
    except ImportError as e:
        raise CertificationError(
            "gains = 'certified' needs vpf_sym.certify, which is not available: use 'default'"
        ) from e
    cert = certify(scenario)
    gains = cert.gains
    g = gains.get(obstacle_name, gains) if isinstance(gains, dict) else None
    if not isinstance(g, dict) or "alpha1" not in g:
        raise CertificationError(f"certificate has no gains for obstacle '{obstacle_name}'")
    return dict(g)
