"""Mirror-symmetric solves (:mod:`vpf_sym.bem._mirror`): against the full-boundary solve.

P0 on the orthant patches with the kernel summed over the 2^N images must give the same linear
system as the whole boundary (up to the adaptive rule's split decisions, see SAME_TOL), so its
boundary fluxes equal the full solve's at the orthant nodes. The
representation formula of the mirror solution is checked by finite differences of its own
potential and by the radial closed form of a spherical shell.
"""

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _fareval, _patches, _regions
from vpf_sym.bem._levelmaps import RoundedBoxLevel, RoundedBoxMap, rounded_box_counts
from vpf_sym.bem._mirror import reflections, solve_mirror
from vpf_sym.bem.shapes import _patches_boundary
from vpf_sym.exceptions import GeometryError, InputError

pytest.importorskip("numba")

SAME_TOL = 1e-6  # fluxes, mirror vs full (relative to their max): the same kernels, but the
# adaptive rule measures a piece by its main diagonal, which a reflection maps to another
# diagonal of the curved cell, so a few split decisions differ: measured 1.3e-11 (sphere),
# 1.7e-7 (rounded box); 5x margin. A wrong image sum errs O(1).
RADIAL_TOL = 2e-4  # N = 4 shell res 4, V against (r^-2 - 4^-1)/(1 - 4^-1): measured 4.9e-5
# (the full solve's own evaluation is not reflection-symmetric at the 3e-5 level); 4x margin
SAME_EVAL_TOL = 1e-12  # value path vs gradient path: the same terms summed in another order
# (~1e4 terms per target, relative rounding ~ n eps = 2e-12 of sum |t| ~ max |V|); measured 1e-15
SHELL_TOL = {5: 4e-3, 6: 3e-3}  # res 2 shells (1 cell per orthant axis) vs the closed form at
# 1.15 < r < 1.6: measured 1.9e-3 (N = 5), 1.2e-3 (N = 6), P0 discretisation; ~2x margin
FD_STEP = 1e-4  # central differences: error ~ h^2 |V'''| ~ 1e-8, rounding ~ 1e-16 / h
FD_TOL = 1e-5  # ... so 1e-5 absolute (|grad V| ~ 1) leaves a 100x margin
N4 = 4
CENTRE = np.array([0.1, -0.2, 0.3, 0.05])


@pytest.fixture(autouse=True)
def _kernels_on(monkeypatch):
    monkeypatch.delenv(_fareval.ENV_SWITCH, raising=False)


def _sphere(r: float, orthant: bool, res: int = 4):
    return _patches_boundary(N4, np.full(N4, res), _patches.sphere_map(CENTRE, np.full(N4, r)),
                             _regions.Ball(CENTRE, r), orthant=orthant)


def _rounded(r: float, orthant: bool):
    half = np.array([0.3, 0.25, 0.35, 0.3])
    lo, hi = CENTRE - half, CENTRE + half
    counts, b = rounded_box_counts(lo, hi, r, 0.4, 1)  # 2 flat cells: even counts
    return _patches_boundary(N4, counts, RoundedBoxMap(lo, hi, r, b), RoundedBoxLevel(lo, hi, r),
                             orthant=orthant)


def _orthant_nodes_index(full: bem.Domain, part: bem.Domain) -> np.ndarray:
    nf = np.concatenate([b.nodes for b in full.boundaries])
    nm = np.concatenate([b.nodes for b in part.boundaries])
    d = np.linalg.norm(nf[None] - nm[:, None], axis=2)
    idx = np.argmin(d, axis=1)
    assert np.max(d[np.arange(len(nm)), idx]) < 1e-12  # the orthant nodes are full-mesh nodes
    return idx


@pytest.mark.parametrize("shape", ["sphere", "rounded box"])
def test_p0_mirror_solve_reproduces_the_full_solve(shape):
    make = _sphere if shape == "sphere" else _rounded
    inner, outer = (1.0, 2.0) if shape == "sphere" else (0.03, 0.33)
    data = {"outer": 0.0, "holes": 1.0}
    full_dom = bem.Domain(outer=make(outer, False), holes=[make(inner, False)])
    part_dom = bem.Domain(outer=make(outer, True), holes=[make(inner, True)])
    full = bem.solve(full_dom, dirichlet=data)
    mir = solve_mirror(part_dom, CENTRE, dirichlet=data)
    assert mir.diagnostics.unknowns * 2**N4 == full.diagnostics.unknowns
    idx = _orthant_nodes_index(full_dom, part_dom)
    scale = np.abs(full.boundary_flux).max()
    assert np.abs(full.boundary_flux[idx] - mir.base.boundary_flux).max() < SAME_TOL * scale


def test_mirror_solution_on_a_shell_radial_value_and_gradient():
    """V = (r^(2-N) - 2^(2-N)) / (1 - 2^(2-N)) between radii 1 and 2; grad V by central
    differences of the mirror potential itself (the image-summed gradient)."""
    dom = bem.Domain(outer=_sphere(2.0, True), holes=[_sphere(1.0, True)])
    sol = solve_mirror(dom, CENTRE, dirichlet={"outer": 0.0, "holes": 1.0})
    rng = np.random.default_rng(11)
    d = rng.normal(size=(30, N4))
    d /= np.linalg.norm(d, axis=1)[:, None]
    r = rng.uniform(1.2, 1.8, 30)
    x = CENTRE + d * r[:, None]
    exact = (r ** (2 - N4) - 2.0 ** (2 - N4)) / (1 - 2.0 ** (2 - N4))
    v, g = sol.evaluate(x)
    assert np.abs(v - exact).max() < RADIAL_TOL
    assert g is not None
    fd = np.empty_like(g)
    for j in range(N4):
        e = np.zeros(N4)
        e[j] = FD_STEP
        fd[:, j] = (sol.potential(x + e) - sol.potential(x - e)) / (2 * FD_STEP)
    assert np.abs(g - fd).max() < FD_TOL
    np.testing.assert_allclose(sol.gradient(x), g)


def test_reflections_and_bad_input():
    sig = reflections(3)
    assert sig.shape == (8, 3) and np.all(sig[0] == 1) and len({tuple(s) for s in sig}) == 8
    with pytest.raises(GeometryError, match="even cell count"):
        _patches_boundary(N4, np.full(N4, 3), _patches.sphere_map(CENTRE, np.ones(N4)),
                          _regions.Ball(CENTRE, 1.0), orthant=True)
    dom = bem.Domain(outer=_sphere(2.0, True, 2), holes=[_sphere(1.0, True, 2)])
    with pytest.raises(GeometryError, match="positive orthant about centre"):
        solve_mirror(dom, CENTRE + 0.5, dirichlet={"outer": 0.0, "holes": 1.0})
    full = bem.Domain(outer=_sphere(2.0, False, 2), holes=[_sphere(1.0, False, 2)])
    with pytest.raises(GeometryError, match="positive orthant"):
        solve_mirror(full, CENTRE, dirichlet={"outer": 0.0, "holes": 1.0})
    with pytest.raises(InputError, match="Dirichlet data"):
        solve_mirror(dom, CENTRE, neumann={"outer": 0.0, "holes": 0.0})
    with pytest.raises(InputError, match="order must be"):
        solve_mirror(dom, CENTRE, dirichlet={"outer": 0.0, "holes": 1.0}, order=2)


@pytest.mark.parametrize("dim", [5, 6])
def test_mirror_value_path_equals_the_full_path(dim):
    """``represent(gradient=False)`` (the table fill: :mod:`vpf_sym.bem._mirror_eval`, value-only
    kernels of ``_jitmirror`` and ``_jitpatch``) = the values of the gradient path (the
    ``Solution.represent`` sums at the images) to rounding (SAME_EVAL_TOL), at points from
    near Gamma (every subdivision level) to mid band; and the radial closed form of the shell
    (constant data: the fast path applies) to the discretisation error (SHELL_TOL)."""
    from vpf_sym.bem import _mirror_eval

    c = np.linspace(-0.2, 0.3, dim)

    def shell(r):
        return _patches_boundary(dim, np.full(dim, 2), _patches.sphere_map(c, np.full(dim, r)),
                                 _regions.Ball(c, r), orthant=True)

    sol = solve_mirror(bem.Domain(outer=shell(2.0), holes=[shell(1.0)]), c,
                       dirichlet={"outer": 0.0, "holes": 1.0})  # fmt: skip
    rng = np.random.default_rng(dim)
    d = rng.normal(size=(60, dim))
    d /= np.linalg.norm(d, axis=1)[:, None]
    r = rng.uniform(1.02, 1.6, 60)
    x = c + d * r[:, None]
    fast = _mirror_eval.values(sol.base, sol.centre, reflections(dim), x)
    assert fast is not None
    np.testing.assert_allclose(sol.represent(x, gradient=False)[0], fast, rtol=0, atol=0)
    full = sol.represent(x, gradient=True)[0]
    assert np.abs(fast - full).max() <= SAME_EVAL_TOL * np.abs(full).max()
    exact = (r ** (2 - dim) - 2.0 ** (2 - dim)) / (1 - 2.0 ** (2 - dim))
    mid = r > 1.15
    assert np.abs(fast - exact)[mid].max() < SHELL_TOL[dim]
