"""Boundary conditions: user specifications turned into per-node Dirichlet/Neumann data.

Each of ``dirichlet`` and ``neumann`` (arguments of :func:`vpf_sym.bem.solve`) is

- ``None``;
- a callable ``fn(points (m, N)) -> (m,)``: that condition on **every** boundary;
- a dict keyed by boundary: ``"outer"``, ``"holes"`` (all holes), an int ``i`` (hole i, in the
  order given to :class:`~vpf_sym.bem.Domain`) or the :class:`~vpf_sym.bem.Boundary` object.
  A value is a float, a callable, or a pair ``(value, mask)`` restricting it to some elements:
  ``mask`` is a boolean array ``(n_elements,)`` or a callable ``points (m, N) -> bool (m,)``
  evaluated at the element nodes. Mixed problems on one boundary give complementary masks to
  ``dirichlet`` and ``neumann``.

Every node must receive exactly one condition. Neumann data are ``d V / d nu`` with ``nu`` the
outward normal **of the domain**: on a hole it points into the hole (MATH.md §8).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from vpf_sym.bem.domain import Domain
from vpf_sym.exceptions import InputError

__all__ = ["NodeData", "node_data"]


@dataclass(frozen=True)
class NodeData:
    """Per-node boundary data of a domain, in the order of ``domain.boundaries``.

    Attributes:
        dirichlet: True where V is given (the flux is unknown), shape ``(n,)``.
        values: given V at Dirichlet nodes (0 elsewhere), ``(n,)``.
        fluxes: given dV/dnu at Neumann nodes (0 elsewhere), ``(n,)``.
        excess: per boundary, for element kinds with quadrature rules (triangles, patches):
            the given data minus its node value at the far and near quadrature points,
            ``(flux_far, value_far, flux_near, value_near)``, shapes ``(n_b, q)`` / ``(n_b, p)``,
            zero where the quantity is unknown; ``None`` for 2-D kinds. It lets known data
            enter [15]-[17] at full quadrature accuracy instead of as element constants.
    """

    dirichlet: np.ndarray
    values: np.ndarray
    fluxes: np.ndarray
    excess: tuple


def _names(domain: Domain) -> list[str]:
    return ["outer", *[f"hole {i}" for i in range(len(domain.holes))]]


def _key_to_indices(domain: Domain, key) -> list[int]:
    if isinstance(key, str):
        if key == "outer":
            return [0]
        if key == "holes":
            return list(range(1, len(domain.boundaries)))
        raise InputError(
            f"unknown boundary key {key!r}: use 'outer', 'holes', a hole index or a Boundary"
        )
    if isinstance(key, int | np.integer) and not isinstance(key, bool):
        if not 0 <= key < len(domain.holes):
            raise InputError(
                f"hole index {key} out of range: the domain has {len(domain.holes)} holes"
            )
        return [int(key) + 1]
    for i, b in enumerate(domain.boundaries):
        if key is b or getattr(b, "base", None) is key:  # P1 boundaries: their P0 base too
            return [i]
    raise InputError(f"boundary key {key!r} is not a boundary of this domain")


def _evaluate(value, points: np.ndarray, what: str) -> np.ndarray:
    if callable(value):
        try:
            out = np.asarray(value(points), dtype=float)
        except (TypeError, ValueError) as e:
            raise InputError(f"{what}: the function must map points (m, N) to numbers (m,)") from e
        if out.shape == ():
            out = np.full(len(points), float(out))
        if out.shape != (len(points),):
            raise InputError(
                f"{what}: the function returned shape {out.shape}, need ({len(points)},)"
            )
    else:
        try:
            out = np.full(len(points), float(value))
        except (TypeError, ValueError) as e:
            raise InputError(f"{what}: value must be a number or a callable, got {value!r}") from e
    if not np.all(np.isfinite(out)):
        raise InputError(f"{what}: boundary data must be finite")
    return out


def _mask(mask, points: np.ndarray, what: str) -> np.ndarray:
    m = mask(points) if callable(mask) else mask
    arr = np.asarray(m)
    if arr.shape != (len(points),) or arr.dtype != bool:
        raise InputError(f"{what}: mask must be a boolean array of shape ({len(points)},)")
    return arr


def _normalise(spec, domain: Domain, label: str) -> list[tuple[int, object, object]]:
    if spec is None:
        return []
    if callable(spec) and not isinstance(spec, Mapping):
        return [(i, spec, None) for i in range(len(domain.boundaries))]
    if not isinstance(spec, Mapping):
        raise InputError(f"{label} must be None, a callable or a dict keyed by boundary")
    out: list[tuple[int, object, object]] = []
    for key, val in spec.items():
        value, mask = val if isinstance(val, tuple) else (val, None)
        out.extend((i, value, mask) for i in _key_to_indices(domain, key))
    return out


def node_data(domain: Domain, dirichlet=None, neumann=None) -> NodeData:
    """Resolve ``dirichlet`` / ``neumann`` specifications (see the module doc) into node data.

    Raises:
        InputError: a boundary or element with no condition or with both, a bad key, mask or
            value.
    """
    names = _names(domain)
    sizes = [b.size for b in domain.boundaries]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    n = int(offsets[-1])
    is_dir = np.zeros(n, dtype=bool)
    covered = np.zeros(n, dtype=int)
    values, fluxes = np.zeros(n), np.zeros(n)
    excess = [
        tuple(np.zeros(a.shape[:2]) for a in (b.quad_points,) * 2 + (b.near_points,) * 2)
        if b.kind in ("triangles", "patches") else None
        for b in domain.boundaries
    ]  # fmt: skip
    for label, spec, target in (("dirichlet", dirichlet, values), ("neumann", neumann, fluxes)):
        for i, value, mask in _normalise(spec, domain, label):
            b = domain.boundaries[i]
            what = f"{label} on {names[i]}"
            sel = np.ones(b.size, dtype=bool) if mask is None else _mask(mask, b.nodes, what)
            if not sel.any():
                continue
            idx = offsets[i] + np.nonzero(sel)[0]
            node_vals = _evaluate(value, b.nodes[sel], what)
            target[idx] = node_vals
            covered[idx] += 1
            if label == "dirichlet":
                is_dir[idx] = True
            ex = excess[i]
            if ex is not None:
                for slot, pts in ((0, b.quad_points), (2, b.near_points)):
                    p = pts[sel]
                    vals = _evaluate(value, p.reshape(-1, b.dim), what).reshape(p.shape[:2])
                    ex[slot + (label == "dirichlet")][sel] = vals - node_vals[:, None]
    for i, name in enumerate(names):
        part = covered[offsets[i] : offsets[i + 1]]
        if np.any(part == 0):
            raise InputError(
                f"{name} has {int(np.sum(part == 0))} elements without a boundary condition: "
                "give them in dirichlet= or neumann="
            )
        if np.any(part > 1):
            raise InputError(
                f"{name} has {int(np.sum(part > 1))} elements with more than one condition: "
                "make the dirichlet and neumann masks complementary"
            )
    return NodeData(dirichlet=is_dir, values=values, fluxes=fluxes, excess=tuple(excess))
