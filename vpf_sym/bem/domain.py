"""The :class:`Domain`: the open region inside an outer boundary and outside its holes.

The main case is the band ``A_delta`` between an obstacle boundary ``Gamma`` (the hole) and the
outer boundary ``Gamma_delta`` (MATH.md §3, §8).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from vpf_sym._validate import as_points
from vpf_sym.bem.boundary import Boundary
from vpf_sym.exceptions import GeometryError

__all__ = ["Domain"]


@dataclass(frozen=True, eq=False)
class Domain:
    """Region bounded by ``outer`` and the ``holes`` inside it.

    Args:
        outer: the enclosing boundary.
        holes: boundaries strictly inside ``outer``, pairwise disjoint (possibly none).

    Raises:
        GeometryError: dimension mismatch, a boundary with inward normals, a hole not inside the
            outer boundary, or two overlapping holes.
    """

    outer: Boundary
    holes: Sequence[Boundary] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not isinstance(self.outer, Boundary):
            raise GeometryError(f"outer must be a bem Boundary, got {type(self.outer).__name__}")
        holes = tuple(self.holes)
        object.__setattr__(self, "holes", holes)
        for i, b in enumerate(holes):
            if not isinstance(b, Boundary):
                raise GeometryError(f"hole {i} must be a bem Boundary, got {type(b).__name__}")
            if b.dim != self.outer.dim:
                raise GeometryError(
                    f"hole {i} is {b.dim}-D but the outer boundary is {self.outer.dim}-D"
                )
        for name, b in [("outer", self.outer), *[(f"hole {i}", b) for i, b in enumerate(holes)]]:
            centre = np.sum(b.nodes * b.weights[:, None], axis=0) / b.measure
            flux = np.sum(b.weights * np.einsum("ij,ij->i", b.normals, b.nodes - centre))
            if flux <= 0:
                raise GeometryError(f"{name} has inward normals: reverse its orientation")
        for i, b in enumerate(holes):
            if np.any(self.outer.level(b.nodes) >= 0):
                raise GeometryError(f"hole {i} is not strictly inside the outer boundary")
            for j in range(i):
                if np.any(holes[j].level(b.nodes) <= 0) or np.any(b.level(holes[j].nodes) <= 0):
                    raise GeometryError(f"holes {j} and {i} overlap: holes must be disjoint")

    @property
    def dim(self) -> int:
        """Space dimension N."""
        return self.outer.dim

    @property
    def boundaries(self) -> tuple[Boundary, ...]:
        """``(outer, *holes)``: the order of the unknowns."""
        return (self.outer, *self.holes)

    @property
    def size(self) -> int:
        """Total number of boundary nodes (unknowns)."""
        return sum(b.size for b in self.boundaries)

    def level(self, points) -> np.ndarray:
        """Signed level ``(m,)`` of the domain: < 0 inside, > 0 outside, ~distance near Gamma."""
        p = as_points("points", points, self.dim)
        lv = self.outer.level(p)
        for b in self.holes:
            lv = np.maximum(lv, -b.level(p))
        return lv

    def contains(self, points) -> np.ndarray:
        """Boolean ``(m,)``: point strictly inside the domain (exact shapes, see ``level``)."""
        return self.level(points) < 0

    def domain_normals(self, index: int) -> np.ndarray:
        """Unit normals of boundary ``index`` pointing out of the domain (flipped on holes)."""
        b = self.boundaries[index]
        return b.normals if index == 0 else -b.normals
