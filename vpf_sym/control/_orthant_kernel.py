"""Glue between the N-D orthant table fields and their compiled kernel (private).

:func:`sample1_compiled` is the control loop's one-point ``sample`` of a field on the orthant
chart (:mod:`~vpf_sym.control._orthant_chart`), the compiled kernel of :mod:`._jit_orthant`
(same arithmetic as ``NdSpatialBandField._sample1``, 10-15x faster at N = 5, 6; MATH.md [13]
for ``Q_n``, issue #4); it returns None where numba is absent or ``VPF_SYM_JIT=0``, and the
caller keeps the Python path. The kernel's arguments are packed once per field
(:func:`packed_chart`); the kernel module is imported lazily by name (:func:`_kernel`;
importing numba costs ~0.3 s) and ``JIT_ENV`` switches it off.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

import numpy as np

from vpf_sym.control.fields import C_V1N, FieldSample

JIT_ENV = "VPF_SYM_JIT"  # "0": Python paths only (as for the BEM kernels, bem._fareval)
_KERNEL: list = []  # the imported kernel module (or None), resolved on first use


def _kernel() -> ModuleType | None:
    """:mod:`._jit_orthant`, or None (numba missing or ``VPF_SYM_JIT=0``)."""
    if os.environ.get(JIT_ENV, "1") == "0":
        return None
    if not _KERNEL:
        try:
            _KERNEL.append(importlib.import_module("vpf_sym.control._jit_orthant"))
        except ImportError:  # numba not installed: the Python path
            _KERNEL.append(None)
    return _KERNEL[0]


def packed_chart(fld) -> tuple:
    """Kernel arguments of an ``NdSpatialBandField`` (cached on the field): ``fgeo``,
    ``igeo`` (the chart, band and LAC scalars, layout in :mod:`._jit_orthant`), the tables
    ``F1``, ``F2`` themselves (no copy) and the LAC arrays (empty without a LAC)."""
    got = fld.__dict__.get("_packed")
    if got is not None and got[0] is fld.lac:
        return got[1]
    ch, n, lac = fld.chart, fld.dim, fld.lac
    axes = getattr(fld.region, "semi_axes", None)
    mode = 0 if lac is None else 2 if (lac.construction == "skew" and lac.skew is not None) \
        else 1
    width, eps = (0.0, 0.0) if lac is None else (float(lac.width), float(lac.eps))
    fgeo = np.concatenate([
        [float(ch.L), float(fld.rho), float(fld.delta), float(fld.delta_d),
         float(fld.kappa1), float(fld.kappa2), width, eps, C_V1N],
        ch.c, ch.lo, ch.hi, ch.S, np.ones(n) if axes is None else np.asarray(axes, float),
        np.asarray(ch.breaks, float).ravel()]).astype(float)
    igeo = np.concatenate([[n, int(ch.kind == "box"), int(ch.sizes.max()), mode],
                           np.asarray(ch.cells).ravel()]).astype(np.int64)
    pts = np.zeros((0, n)) if lac is None else np.ascontiguousarray(lac.samples, float)
    lab = np.zeros(0) if lac is None else np.ascontiguousarray(lac.labels, float)
    g = np.zeros(n) if lac is None or lac.g is None else np.asarray(lac.g, float)
    W = np.zeros((n, n)) if mode != 2 else np.ascontiguousarray(lac.skew, float)
    args = (fgeo, igeo, np.ascontiguousarray(fld.F1, float),
            np.ascontiguousarray(fld.F2, float), pts, lab, g, W)
    object.__setattr__(fld, "_packed", (lac, args))
    return args


def sample1_compiled(fld, x: np.ndarray) -> FieldSample | None:
    """``FieldSample`` of an ``NdSpatialBandField`` at one point ``x`` (1, N) by the compiled
    kernel (same values as ``_sample1`` to ~1e-15 relative), or None without the kernel."""
    kern = _kernel()
    if kern is None:
        return None
    n = fld.dim
    out = kern.sample1(x[0], *packed_chart(fld))
    chi = out[4:5]
    if fld.lac is None:  # as _lac_eval: no Q_t, chi_T = eta = 0
        return FieldSample(out[0:1], out[5 + n:5 + 2 * n][None], out[2:3], out[3:4], None,
                           chi, np.zeros(1))
    return FieldSample(out[0:1], out[5 + n:5 + 2 * n][None], out[2:3], out[3:4],
                       out[5 + 2 * n:][None], chi, 1.0 - chi)
