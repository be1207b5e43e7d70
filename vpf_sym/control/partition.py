"""Partition of Gamma into Gamma_T / Gamma_0 and the choice of ``xi_r``, ``xi_n`` (MATH.md §5).

Each sample point of Gamma, moved out along its normal to ``q_n = RELEASE * delta``, is
released at rest under ``u_g + PPC`` of this obstacle and integrated for ``HORIZON``
seconds (all samples at once, semi-implicit Euler, step ``DT``, see ``_rollout``): it
belongs to Gamma_T if it gets ``FAR * delta``
away or within ``delta / 2`` of the target's field point (early stop), or is ``FINAL * delta``
away at the horizon (the PD sweeps it toward the target), to
Gamma_0 if it stays slower than ``REST_SPEED`` in the band for ``REST_TIME`` or is in the band
at the horizon (it rests at a local equilibrium there).
``xi_r`` = the interior Gamma_T sample (both neighbours in Gamma_T, 2-D; N-D: Gamma_T after
the erosion below, with a normal transverse to the one at the stall point, ``_transverse``,
and the smoothed ``chi_T`` = 1 there to ``CHI_OFF``, ``_lac_off``) closest to the target's
field point; ``xi_n`` = the Gamma_0 sample
on the far side: starting from the Gamma_0 sample nearest to the start's field point (where
the motion meets Gamma_0) and walking away from ``xi_r`` along the longer arc, the last
Gamma_0 sample (2-D); in N-D the Gamma_0 sample farthest from ``xi_r``. Both are overridable
from the scenario (``Obstacle.xi_r``, ``Obstacle.xi_n``).

N-D: the samples of Gamma always include the feet of the start's field point and of the
point where the PD-only motion first enters the band (``gains.key_points``): random samples
once missed the small patch where the SPF stalls. The random ones are exact draws from Gamma's
area measure (``gains.gamma_samples``, :mod:`~vpf_sym.control._gamma_samples`; ``area_samples``
is re-exported here): far points projected onto a box land on its corners and edges only, which
left a start on the box's axis with a Gamma_0 of the key points alone and an LAC gain of 0.
N-D labels come back with Gamma_T eroded by ``ERODE * delta`` (``erode_gamma_t``), as the 2-D
labels are in ``smooth_labels_periodic``.

Release level: released *on* Gamma, the full-strength PPC launches the motion through the band
and the overshoot decides the class, not the rest state an arriving motion reaches (at the
outer edge of the band, where ``alpha1 V2n m`` balances the drift); releasing at ``0.9 delta``
classifies the rest states. The switch-off ``chi_T`` is the Gamma_T indicator *eroded* by
``delta`` and then smoothed: at the Gamma_0/Gamma_T border the tangential drift vanishes, so a
LAC fading there would leave an equilibrium on the border; it fades inside Gamma_T instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpf_sym.control._gamma_samples import area_samples as area_samples  # re-export
from vpf_sym.control._rollout import rollout
from vpf_sym.control._smooth import smoothstep
from vpf_sym.control.fields import BandField, RadialBandField
from vpf_sym.control.gains import _Dyn, gamma_samples, key_points

HORIZON = 30.0  # longest horizon [s]; used: clip(3 max(kd/kp), 2, HORIZON) (slow PD modes)
DT = 0.05  # step [s] (damping implicit: stable for any link inertia)
RELEASE = 0.9  # release level q_n / delta (where an arriving motion comes to rest)
FAR = 4.0  # reaching this many band widths from Gamma counts as swept away (Gamma_T)
FINAL = 1.25  # ... or being this far at the horizon
REST_SPEED = 5e-3  # [field units/s] ...
REST_TIME = 1.0  # [s] ... slower than this for this long, in the band: at rest (Gamma_0)
N_SAMPLES_2D = 36
N_SAMPLES_ND = 64
ERODE = 1.0  # N-D Gamma_T erosion radius / delta (as the 2-D erode=delta of controller.py)
MIN_SINE = 0.5  # |P_n g| at the stall point >= sin 30 deg: the LAC there at >= half strength
CHI_OFF = 1e-6  # N-D xi_r: chi_T >= 1 - CHI_OFF there where a candidate allows (LAC off)


@dataclass(frozen=True)
class Partition:
    """Sampled partition: points (k, dim) of Gamma, labels (k,) 1 = Gamma_T, 0 = Gamma_0,
    2-D parameters (k,) or None, and the chosen ``xi_r``, ``xi_n`` (dim,)."""

    points: np.ndarray
    labels: np.ndarray
    params: np.ndarray | None
    xi_r: np.ndarray
    xi_n: np.ndarray


def classify(field: BandField, gains: dict, scenario, robot, pd, space, dim, frame,
             seed: int = 0) -> tuple:
    """Labels of sample points of Gamma (see module docstring)."""
    rng = np.random.default_rng(seed)
    k = N_SAMPLES_2D if dim == 2 else N_SAMPLES_ND
    keys = key_points(field, scenario, robot, pd, space, dim, frame)
    p, n, s = gamma_samples(field, k, rng, keys)
    dyn = _Dyn(robot, pd, space, dim, frame)
    q0, reach = [], []
    seed_q = np.asarray(scenario.target, dtype=float)
    for x in p + RELEASE * field.delta * n:
        q = dyn.config(x, seed_q)
        reach.append(q is not None)
        if q is not None:
            seed_q = q
            q0.append(q.copy())
    reach_arr = np.array(reach)
    if not q0:  # nothing reachable: no partition needed (LAC off)
        return p, np.ones(len(p)), s
    Q0 = np.array(q0)
    x_goal = (np.asarray(scenario.target, dtype=float) if space == "joint"
              else robot.fk(np.asarray(scenario.target, dtype=float), frame)[:dim])
    rest_time = np.zeros(len(Q0))

    def stop(X, V, q, dt):
        out = np.zeros(len(X), dtype=int)
        near_goal = np.linalg.norm(X - x_goal, axis=1) < 0.5 * field.delta
        out[(q >= FAR * field.delta) | near_goal] = 1
        still = (np.linalg.norm(V, axis=1) < REST_SPEED) & (q < field.delta)
        rest_time[:] = np.where(still, rest_time + dt, 0.0)
        out[(out == 0) & (rest_time >= REST_TIME)] = 2  # at rest in the band: Gamma_0
        return out

    # semi-implicit in the damping (see _rollout): the step follows the slow PD motion;
    # horizon ~ 3 slow PD times
    horizon = float(np.clip(3.0 * np.max(pd.kd / pd.kp), 2.0, HORIZON))
    code, Q, _ = rollout(robot, Q0, pd, field, gains, space, dim, frame, horizon, DT, stop)
    X = Q if space == "joint" else np.array([robot.fk(q, frame)[:dim] for q in Q])
    labels = np.ones(len(p))  # unreachable samples: Gamma_T (LAC off there)
    labels[reach_arr] = ((code == 1) | (field.signed_distance(X) >= FINAL * field.delta))
    if s is None:
        labels = erode_gamma_t(p, labels, ERODE * field.delta)
    return p, labels, s


def erode_gamma_t(points, labels, radius: float) -> np.ndarray:
    """N-D labels (k,) with Gamma_T eroded by ``radius``: Gamma_T samples closer than
    ``radius`` to a Gamma_0 sample become Gamma_0 (the 2-D ``smooth_labels_periodic(erode=)``
    on scattered samples; the kernel threshold of ``chi_T`` alone erodes by a fraction of the
    sample spacing only, and the LAC faded out *on* the Gamma_0 side of the border, where
    it left an equilibrium)."""
    zero = labels < 0.5
    if not np.any(zero) or radius <= 0:
        return labels
    d = np.linalg.norm(points[:, None, :] - points[None, zero, :], axis=2).min(axis=1)
    return np.where(zero | (d < radius), 0.0, labels)


def choose_cuts(field: BandField, points, labels, params, x_start, x_target,
                xi_r=None, xi_n=None) -> tuple[np.ndarray, np.ndarray]:
    """``xi_r`` and ``xi_n`` (dim,) from the labelled samples (module docstring)."""
    k = len(points)
    T = labels > 0.5
    if xi_r is None:
        if params is not None and k >= 3:
            interior = T & np.roll(T, 1) & np.roll(T, -1)
            cand = np.flatnonzero(interior) if np.any(interior) else np.flatnonzero(T)
        else:
            cand = np.flatnonzero(T)
        if len(cand) == 0:
            cand = np.arange(k)
        if params is None and np.any(~T):
            cand = _transverse(field, points, T, cand, x_start)
            cand = _lac_off(field, points, T, cand)
        i_r = int(cand[np.argmin(np.linalg.norm(points[cand] - x_target, axis=1))])
        xi_r = points[i_r]
    else:
        xi_r = np.asarray(xi_r, dtype=float)
        i_r = int(np.argmin(np.linalg.norm(points - xi_r, axis=1)))
    if xi_n is not None:
        return xi_r, np.asarray(xi_n, dtype=float)
    zero = np.flatnonzero(~T)
    if len(zero) == 0:  # no Gamma_0: LAC is off everywhere; any far point
        return xi_r, points[int(np.argmax(np.linalg.norm(points - xi_r, axis=1)))]
    if params is None:
        return xi_r, points[zero[np.argmax(np.linalg.norm(points[zero] - xi_r, axis=1))]]
    i_s = int(zero[np.argmin(np.linalg.norm(points[zero] - x_start, axis=1))])
    fwd = (i_r - i_s) % k  # steps from the stall side to xi_r going forward
    step = -1 if fwd <= k - fwd else 1  # walk the longer way round
    i, last = i_s, i_s
    for _ in range(k):
        i = (i + step) % k
        if i == i_r:
            break
        if not T[i]:
            last = i
    return xi_r, points[last]


def lac_width(field: BandField) -> float:
    """Width of the N-D ``chi_T`` kernel (``fields._kernel_chi``) that ``controller._with_lac``
    sets: half the ball's radius, else half the band."""
    return 0.5 * float(field.region.radius if isinstance(field, RadialBandField)  # type: ignore[attr-defined]
                       else field.delta)


def _lac_off(field: BandField, points, T, cand) -> np.ndarray:
    """N-D: the ``xi_r`` candidates where the LAC is off, ``chi_T >= 1 - CHI_OFF`` (the kernel
    of ``fields._kernel_chi`` over the labelled samples; MATH.md §6: a LAC left on next to
    ``xi_r`` makes an equilibrium there). The eroded Gamma_T border is ``ERODE * delta`` = two
    kernel widths from Gamma_0, where one Gamma_0 sample still leaves ``1 - chi_T ~ 3e-4``.
    Else the candidates of the largest ``chi_T``."""
    w2 = lac_width(field) ** 2
    d2 = np.sum((points[cand][:, None, :] - points[None]) ** 2, axis=2)
    wk = np.exp(-d2 / w2)
    avg = (wk @ T.astype(float)) / np.maximum(wk.sum(axis=1), 1e-300)
    chi = smoothstep((avg - 0.75) / 0.25)
    ok = chi >= 1.0 - CHI_OFF
    return cand[ok] if np.any(ok) else cand[chi >= chi.max()]


def _transverse(field: BandField, points, T, cand, x_start) -> np.ndarray:
    """N-D: the ``xi_r`` candidates whose normal ``g`` is transverse to the normal at the
    stall point (the Gamma_0 sample nearest the start): the projected goal direction
    ``P_n g`` (MATH.md §7) vanishes where ``Q_n = +-g``, so a ``g`` (anti)parallel to the
    normal there leaves no LAC where the motion rests (a box's back-face centre for a start
    on its axis: ``Q_n = -g`` over the whole front face). All of ``cand`` if none is."""
    zero = np.flatnonzero(~T)
    i_s = int(zero[np.argmin(np.linalg.norm(points[zero] - x_start, axis=1))])
    nrm = field.region.normal(points[np.concatenate([[i_s], cand])])
    cos = nrm[1:] @ nrm[0]
    ok = np.sqrt(np.maximum(1.0 - cos**2, 0.0)) >= MIN_SINE
    return cand[ok] if np.any(ok) else cand


def smooth_labels_periodic(params: np.ndarray, labels: np.ndarray, period: float,
                           width: float, erode: float = 0.0,
                           n: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed ``chi_T`` (n,) on a periodic grid (n,): nearest-sample labels, Gamma_T eroded
    by ``erode``, convolved with a Hann window of total width ``2 width`` (exactly 0 or 1 away
    from transitions)."""
    grid = np.arange(n) * period / n
    d = np.abs(np.mod(grid[:, None] - params[None] + 0.5 * period, period) - 0.5 * period)
    raw = labels[np.argmin(d, axis=1)]
    k = int(round(erode / (period / n)))
    if k > 0 and np.any(raw < 0.5):
        zero = raw < 0.5
        grown = zero.copy()
        for sh in range(1, k + 1):
            grown |= np.roll(zero, sh) | np.roll(zero, -sh)
        raw = np.where(grown, 0.0, raw)
    half = max(1, int(round(width / (period / n))))
    win = np.hanning(2 * half + 1)
    win /= win.sum()
    ext = np.concatenate([raw[-half:], raw, raw[:half]])
    chi = np.convolve(ext, win, mode="valid")
    return grid, np.clip(chi, 0.0, 1.0)
