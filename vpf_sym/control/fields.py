"""Band fields of one obstacle: ``V1n, Q_n, V2n, V2t`` and the LAC direction ``Q_t`` (MATH.md §7).

Field space is task space (gripper position) or joint space. Three kinds, chosen by
:func:`build_band_field`:

* :class:`~vpf_sym.control._planar.PlanarBandField` (2-D box, polygon, ellipse): ``V1n`` and
  ``V2n`` from boundary elements in the band, tabulated on a grid in normal coordinates.
* :class:`RadialBandField` (ball, any N): the exact shell solutions ``A + B r^(2-N)``
  (``A + B ln r`` in 2-D), which the BEM reproduces (tested).
* :class:`~vpf_sym.control._spatial.SpatialBandField` (3-D box/ellipsoid, the default
  ``[steering] fields = "harmonic"``): BEM solutions in the band, tabulated on a chart.
* :class:`OffsetBandField` (box/ellipsoid with N >= 3 and ``fields = "distance"``, and the
  N >= 4 fallback for ``"harmonic"``): distance-based fields (``Q_n = e_n``,
  ``V1n = C (1 - q_n/delta)``, linear ``V2n`` ramp): not harmonic, a documented
  approximation.

Common to all: ``V2t = min(1, 2 V1n/C)``, which *is* the harmonic function of (28) (1 on
``Gamma`` and on ``Gamma' = {V1n = C/2}``, 0 on ``Gamma_delta``) by uniqueness; the band
coordinate ``q_n`` is the signed distance to ``Gamma`` (for boxes and polygons in 2-D, ``Gamma``
is the obstacle inflated by ``rho`` so it is C^1,1).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from vpf_sym._validate import as_points
from vpf_sym.control import _smooth
from vpf_sym.control.obstacles import Ball, Region

__all__ = ["BandField", "FieldSample", "OffsetBandField", "RadialBandField", "NdLac"]

C_V1N = 1.0  # Dirichlet value of V1n on Gamma (the scale is immaterial: only -grad/|grad| used)


class FieldSample(NamedTuple):
    """All quantities the steering law needs at points x (m, dim)."""

    q: np.ndarray  # (m,) band coordinate q_n
    Qn: np.ndarray  # (m, dim)
    V2n: np.ndarray  # (m,)
    V2t: np.ndarray  # (m,)
    Qt: np.ndarray | None  # (m, dim) LAC direction toward xi_r (None: no LAC set)
    chi_T: np.ndarray  # (m,) 1 over Gamma_T (LAC off), 0 over Gamma_0
    eta: np.ndarray  # (m,) clamping partition: 1 over Gamma_0, 0 over Gamma_T


@dataclass(frozen=True)
class NdLac:
    """N-D LAC data: ``xi_r``, ``xi_n`` on Gamma, sampled partition (directions/labels)."""

    xi_r: np.ndarray
    xi_n: np.ndarray | None
    construction: str  # "projected" | "skew"
    samples: np.ndarray  # (k, dim) points of Gamma
    labels: np.ndarray  # (k,) 1.0 = Gamma_T, 0.0 = Gamma_0
    width: float  # kernel width of the smoothed partition [field units]
    eps: float  # regularisation of |P_n g| [-]
    g: np.ndarray | None = None  # goal direction e_n(xi_r) for "projected"
    skew: np.ndarray | None = None  # (dim, dim) antisymmetric W for "skew"


class BandField:
    """Fields of one obstacle in its band ``A_delta`` (MATH.md §7).

    Attributes:
        region: the obstacle region ``A`` (clearances are measured to it).
        dim: field-space dimension.
        delta: band width; delta_d: width of the full-strength sub-band.
        rho: inflation of ``A`` that defines ``Gamma`` (0 for smooth shapes).
        key: cache key (geometry and band parameters).
    """

    region: Region
    dim: int
    delta: float
    delta_d: float
    rho: float
    key: tuple

    # ---- implemented by subclasses --------------------------------------------------------
    def _band_coords(self, x: np.ndarray):
        raise NotImplementedError

    def sample(self, x) -> FieldSample:
        """Every steering quantity at points ``x`` (m, dim) in one pass (for the control loop)."""
        raise NotImplementedError

    def grad_V1n(self, x) -> np.ndarray:
        """``grad V1n`` (m, dim) (points into the obstacle)."""
        raise NotImplementedError

    def V1n(self, x) -> np.ndarray:
        """``V1n`` (m,): harmonic, ``C`` on Gamma, 0 on Gamma_delta (MATH.md (24))."""
        raise NotImplementedError

    @property
    def xi_r(self):
        """The LAC's reference point on Gamma (in Gamma_T), or None before ``with_lac``."""
        lac = getattr(self, "lac", None)
        return None if lac is None else lac.xi_r

    @property
    def xi_n(self):
        """The LAC's cut point on Gamma (in Gamma_0), or None before ``with_lac``."""
        lac = getattr(self, "lac", None)
        return None if lac is None else lac.xi_n

    # ---- common ------------------------------------------------------------------------------
    def _pts(self, x) -> np.ndarray:
        return as_points("x", x, self.dim)

    def signed_distance(self, x) -> np.ndarray:
        """Band coordinate ``q_n`` (m,): signed distance to ``Gamma`` (negative inside)."""
        return self.sample(x).q

    def in_band(self, x) -> np.ndarray:
        """(m,) bool: ``0 < q_n < delta`` (the open band ``A_delta``)."""
        q = self.signed_distance(x)
        return (q > 0) & (q < self.delta)

    def Qn(self, x) -> np.ndarray:
        """``Q_n = -grad V1n/|grad V1n|`` (m, dim), MATH.md [13]; ``= e_n`` on Gamma."""
        return self.sample(x).Qn

    def V2n(self, x) -> np.ndarray:
        """``V2n`` (m,): 1 in ``A_delta_d``, harmonic ramp to 0 on Gamma_delta (MATH.md (25))."""
        return self.sample(x).V2n

    def V2t(self, x) -> np.ndarray:
        """``V2t = min(1, 2 V1n/C)`` (m,) (MATH.md (28))."""
        return self.sample(x).V2t

    def Qt(self, x) -> np.ndarray:
        """LAC direction (m, dim), unit where defined, pointing toward ``xi_r`` (MATH.md [14])."""
        s = self.sample(x)
        if s.Qt is None:
            raise ValueError("no LAC configured for this field: call with_lac(...) first")
        return s.Qt

    def blind_Qt(self, x, sense: float = 1.0, plane: np.ndarray | None = None) -> np.ndarray:
        """Blind-LAC direction (Fig. 8): 2-D ``sense * R90 Q_n``; N-D ``W Q_n/|W Q_n|`` with
        ``W = b a^T - a b^T`` for the orthonormal pair ``plane = (a, b)`` (2, dim)."""
        Qn = self.sample(x).Qn
        return blind_direction(Qn, sense, plane)


def blind_direction(Qn: np.ndarray, sense: float, plane: np.ndarray | None) -> np.ndarray:
    """``sense * R90 Qn`` (2-D) or ``W Qn/|W Qn|`` (N-D, ``W = b a^T - a b^T``), (m, dim)."""
    if Qn.shape[1] == 2 and plane is None:
        return sense * np.stack([-Qn[:, 1], Qn[:, 0]], axis=1)
    if plane is None:
        raise ValueError("N-D blind LAC needs a circulation plane (a, b)")
    a, b = plane
    wq = b[None] * (Qn @ a)[:, None] - a[None] * (Qn @ b)[:, None]
    nrm = np.linalg.norm(wq, axis=1, keepdims=True)
    return sense * wq / np.sqrt(nrm**2 + 1e-4)


def _kernel_chi(lac: NdLac, x: np.ndarray) -> np.ndarray:
    """Kernel-smoothed partition label at the projection direction of ``x`` (m,)."""
    d2 = np.sum((x[:, None, :] - lac.samples[None]) ** 2, axis=2)
    w = np.exp(-d2 / lac.width**2)
    avg = (w @ lac.labels) / np.maximum(w.sum(axis=1), 1e-300)
    return _smooth.smoothstep((avg - 0.75) / 0.25)  # off only well inside Gamma_T (eroded)


def projected_goal(Qn: np.ndarray, g: np.ndarray, eps: float) -> np.ndarray:
    """``P_n g / sqrt(|P_n g|^2 + eps^2)`` with ``P_n = I - Qn Qn^T`` (m, dim): exactly ⊥ Qn."""
    pg = g[None] - (Qn @ g)[:, None] * Qn
    return pg / np.sqrt(np.sum(pg**2, axis=1, keepdims=True) + eps**2)


class _NdLacMixin:
    """Shared N-D LAC evaluation for the radial and offset fields."""

    lac: NdLac | None

    def _lac_eval(self, x, Qn, q):
        m = len(x)
        if self.lac is None:
            return None, np.zeros(m), np.zeros(m)
        lac = self.lac
        if lac.construction == "skew" and lac.skew is not None:
            wq = Qn @ lac.skew.T
            qt = wq / np.sqrt(np.sum(wq**2, axis=1, keepdims=True) + lac.eps**2)
        else:
            qt = projected_goal(Qn, lac.g, lac.eps)
        # partition is constant along normal rays: evaluate at the foot point on Gamma
        foot = x - np.maximum(q, 0.0)[:, None] * Qn
        chi = _kernel_chi(lac, foot)
        return qt, chi, 1.0 - chi

    def with_lac(self, lac: NdLac):
        return replace(self, lac=lac)  # type: ignore[type-var]


@dataclass(frozen=True)
class RadialBandField(_NdLacMixin, BandField):
    """Ball ``|x - c| <= R``: exact shell fields (MATH.md §8 test (i)).

    ``V1n = A + B r^(2-N)`` on ``R < r < R + delta`` (2-D ``A + B ln r``) with ``V1n(R) = C``,
    ``V1n(R + delta) = 0``; ``Q_n = e_n`` (radial); ``V2n`` the same form on
    ``R + delta_d < r < R + delta``, 1 inside.
    """

    region: Ball
    delta: float
    delta_d: float
    lac: NdLac | None = None
    rho: float = 0.0
    key: tuple = field(default=())

    @property
    def dim(self) -> int:  # type: ignore[override]
        return self.region.dim

    def outside(self, x: np.ndarray) -> bool:
        """Cheap test for one point ``x`` (dim,): certainly outside the closed band."""
        d = x - np.asarray(self.region.center)
        return float(d @ d) >= (self.region.radius + self.delta) ** 2

    def _shell(self, r: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
        """Value and radial derivative of the shell solution, 1 at r=a, 0 at r=b."""
        n = self.dim
        if n == 2:
            B = 1.0 / np.log(a / b)
            return B * (np.log(r) - np.log(b)), B / r
        B = 1.0 / (a ** (2 - n) - b ** (2 - n))
        return B * (r ** (2 - n) - b ** (2 - n)), (2 - n) * B * r ** (1 - n)

    def _radial(self, x):
        d = x - np.asarray(self.region.center)
        r = np.linalg.norm(d, axis=1)
        e = d / np.maximum(r, 1e-300)[:, None]
        return r, e

    def V1n(self, x) -> np.ndarray:
        x = self._pts(x)
        r, _ = self._radial(x)
        R = self.region.radius
        rc = np.clip(r, R, R + self.delta)
        return C_V1N * self._shell(rc, R, R + self.delta)[0]

    def grad_V1n(self, x) -> np.ndarray:
        x = self._pts(x)
        r, e = self._radial(x)
        R = self.region.radius
        rc = np.clip(r, R, R + self.delta)
        return C_V1N * self._shell(rc, R, R + self.delta)[1][:, None] * e

    def sample(self, x) -> FieldSample:
        x = self._pts(x)
        r, e = self._radial(x)
        R = self.region.radius
        q = r - R
        rc = np.clip(r, R, R + self.delta)
        v1 = self._shell(rc, R, R + self.delta)[0]
        a = R + self.delta_d
        v2 = np.where(r <= a, 1.0, self._shell(np.clip(r, a, R + self.delta), a, R + self.delta)[0])
        qt, chi, eta = self._lac_eval(x, e, q)
        return FieldSample(q, e, v2, np.minimum(1.0, 2.0 * v1), qt, chi, eta)


@dataclass(frozen=True)
class OffsetBandField(_NdLacMixin, BandField):
    """Distance-based fields for non-spherical N-D obstacles (N >= 3): an approximation.

    ``q_n`` = signed distance to ``Gamma`` = ``A`` inflated by ``rho``; ``Q_n = e_n``;
    ``V1n = C (1 - q_n/delta)``; ``V2n`` = 1 for ``q_n <= delta_d``, linear to 0 at ``delta``.
    These are not harmonic; they keep the properties the steering law needs (``Q_n = e_n``
    on Gamma, magnitudes 1 -> 0 continuously across the band). ``note`` says why this field
    stands in for a harmonic one that was asked for (shown by ``repr``; empty if none).
    """

    region: Region
    delta: float
    delta_d: float
    rho: float = 0.0
    lac: NdLac | None = None
    key: tuple = field(default=())
    note: str = ""

    def __repr__(self) -> str:
        why = f"; {self.note}" if self.note else ""
        return (f"OffsetBandField({type(self.region).__name__} '{self.region.name}', "
                f"{self.dim}-D, distance-based (Q_n = e_n, not harmonic){why}, "
                f"delta={self.delta:g}, rho={self.rho:g})")

    @property
    def dim(self) -> int:  # type: ignore[override]
        return self.region.dim

    def V1n(self, x) -> np.ndarray:
        q = self.region.signed_distance(self._pts(x)) - self.rho
        return C_V1N * np.clip(1.0 - q / self.delta, 0.0, 1.0)

    def grad_V1n(self, x) -> np.ndarray:
        x = self._pts(x)
        return -C_V1N / self.delta * self.region.normal(x)

    def sample(self, x) -> FieldSample:
        x = self._pts(x)
        d, _, e = self.region.closest(x)
        q = d - self.rho
        v1 = np.clip(1.0 - q / self.delta, 0.0, 1.0)
        v2 = _smooth.ramp_down(q, self.delta_d, self.delta, kind="linear")
        qt, chi, eta = self._lac_eval(x, e, q)
        return FieldSample(q, e, v2, np.minimum(1.0, 2.0 * v1), qt, chi, eta)
