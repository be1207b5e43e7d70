"""Boundaries, domains and boundary conditions of vpf_sym.bem: measures, normals, errors."""

import math

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _mesh
from vpf_sym.exceptions import BemError, GeometryError, InputError

# Nystrom: spectral (1e-12); icosphere f=8: inscribed facets, O(1/f^2) ~ 1.6e-2; patches: 3-point
# tensor Gauss of the exact Gram determinant on cells ~0.5 rad wide, error ~ 0.25^6 / 6! x 10
AREA_TOL = {2: 1e-12, 3: 2e-2, 4: 2e-4, 5: 2e-4}


def _sphere_area(dim, r):
    return 2 * math.pi ** (dim / 2) / math.gamma(dim / 2) * r ** (dim - 1)


@pytest.mark.parametrize(("dim", "res"), [(2, 64), (3, 8), (4, 4), (5, 3)])
def test_sphere_measure_and_normals(dim, res):
    b = bem.sphere(np.full(dim, 0.5), 1.5, res)
    assert b.measure == pytest.approx(_sphere_area(dim, 1.5), rel=AREA_TOL[dim])
    np.testing.assert_allclose(np.linalg.norm(b.normals, axis=1), 1.0, rtol=1e-12)
    radial = (b.nodes - 0.5) / np.linalg.norm(b.nodes - 0.5, axis=1, keepdims=True)
    assert np.min(np.sum(radial * b.normals, axis=1)) > 0.9  # outward
    assert b.dim == dim


@pytest.mark.parametrize("dim", [2, 3, 4, 5])
def test_box_measure_is_exact(dim):
    lo, hi = -np.arange(1, dim + 1) * 0.3, np.arange(1, dim + 1) * 0.5
    b = bem.box(lo, hi, 4)
    side = hi - lo
    want = sum(np.prod(np.delete(side, k)) for k in range(dim)) * 2
    assert b.measure == pytest.approx(want, rel=1e-12)
    centre = (lo + hi) / 2
    assert np.all(np.sum((b.nodes - centre) * b.normals, axis=1) > 0)


def test_ellipsoid_and_rounded_rectangle_perimeters():
    e = bem.ellipsoid([0.0, 0.0], [2.0, 1.0], 128)
    assert e.measure == pytest.approx(9.688448220547675, rel=1e-12)  # 4 a E(1 - b^2/a^2)
    rr = bem.rounded_rectangle([-1.0, -0.2], [1.0, 0.2], 0.1, 200)
    assert rr.measure == pytest.approx(2 * (2.0 + 0.4) + 2 * np.pi * 0.1, rel=1e-12)


def test_trimesh_accepts_closed_mesh_and_rejects_bad_ones():
    v, f = _mesh.icosphere(2)
    b = bem.trimesh(v, f)
    assert b.kind == "triangles" and b.size == 80
    with pytest.raises(GeometryError, match="inward"):
        bem.trimesh(v, f[:, ::-1])
    with pytest.raises(GeometryError, match="open"):
        bem.trimesh(v, f[1:])
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]
    with pytest.raises(GeometryError, match="orient"):
        bem.trimesh(v, flipped)
    with pytest.raises(InputError, match="faces"):
        bem.trimesh(v, f.astype(float))


def test_polygon_errors():
    with pytest.raises(GeometryError, match="clockwise"):
        bem.polygon([[0, 0], [0, 1], [1, 1], [1, 0]])
    with pytest.raises(GeometryError, match="self-intersecting"):
        bem.polygon([[0, 0], [1, 1], [1, 0], [0, 1]])
    with pytest.raises(GeometryError, match="at least 3"):
        bem.polygon([[0, 0], [1, 1]])
    with pytest.raises(GeometryError, match="repeated"):
        bem.polygon([[0, 0], [1, 0], [1, 0], [0, 1]])
    square = bem.polygon([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], max_panel=0.1)
    assert square.size == 40 and square.measure == pytest.approx(4.0)


def test_constructor_input_errors():
    with pytest.raises(InputError, match="radius"):
        bem.sphere([0, 0], -1.0, 16)
    with pytest.raises(InputError, match="resolution"):
        bem.sphere([0, 0, 0], 1.0, 0)
    with pytest.raises(InputError, match="lower < upper"):
        bem.box([0, 0], [1, -1], 4)
    with pytest.raises(InputError, match="center"):
        bem.sphere([0.0] * 9, 1.0, 2)


def test_domain_errors():
    outer = bem.sphere([0, 0], 2.0, 64)
    with pytest.raises(GeometryError, match="not strictly inside"):
        bem.Domain(outer=outer, holes=[bem.sphere([3.0, 0.0], 0.5, 32)])
    with pytest.raises(GeometryError, match="2-D"):
        bem.Domain(outer=outer, holes=[bem.sphere([0, 0, 0], 0.5, 2)])
    with pytest.raises(GeometryError, match="overlap"):
        bem.Domain(
            outer=outer, holes=[bem.sphere([0.2, 0], 0.5, 32), bem.sphere([-0.2, 0], 0.5, 32)]
        )
    b = bem.sphere([0, 0], 0.5, 32)
    inward = bem.Boundary(kind=b.kind, nodes=b.nodes, normals=-b.normals, weights=b.weights,
                          region=b.region, h=b.h, speed=b.speed, accel=b.accel)  # fmt: skip
    with pytest.raises(GeometryError, match="inward normals"):
        bem.Domain(outer=outer, holes=[inward])


def _annulus():
    return bem.Domain(outer=bem.sphere([0, 0], 2.0, 32), holes=[bem.sphere([0, 0], 1.0, 32)])


def test_boundary_condition_errors():
    dom = _annulus()
    with pytest.raises(InputError, match="hole 0 has 32 elements without"):
        bem.solve(dom, dirichlet={"outer": 0.0})
    with pytest.raises(InputError, match="more than one condition"):
        bem.solve(dom, dirichlet=lambda p: p[:, 0], neumann={"outer": 0.0})
    with pytest.raises(InputError, match="unknown boundary key"):
        bem.solve(dom, dirichlet={"inner": 0.0})
    with pytest.raises(InputError, match="out of range"):
        bem.solve(dom, dirichlet={"outer": 0.0, 1: 1.0})
    with pytest.raises(InputError, match="mask"):
        bem.solve(dom, dirichlet={"outer": 0.0, 0: (1.0, np.ones(3, dtype=bool))})
    with pytest.raises(InputError, match="returned shape"):
        bem.solve(dom, dirichlet=lambda p: p)
    with pytest.raises(BemError, match="pure Neumann"):
        bem.solve(dom, neumann={"outer": 1.0, "holes": 1.0})


def test_boundary_keys_by_object_and_holes():
    dom = _annulus()
    a = bem.solve(dom, dirichlet={dom.outer: 0.0, dom.holes[0]: 1.0})
    b = bem.solve(dom, dirichlet={"outer": 0.0, "holes": 1.0})
    np.testing.assert_allclose(a.boundary_flux, b.boundary_flux, rtol=1e-12)


def test_points_outside_or_on_boundary_are_refused():
    sol = bem.solve(_annulus(), dirichlet={"outer": 0.0, 0: 1.0})
    with pytest.raises(InputError, match="outside the domain or on its boundary"):
        sol.potential([[0.0, 0.0]])
    with pytest.raises(InputError, match="outside the domain or on its boundary"):
        sol.gradient([[1.0, 0.0], [1.5, 0.0]])
    with pytest.raises(InputError, match="shape"):
        sol.potential(np.ones((3, 3)))
    assert sol.potential([1.5, 0.0]).shape == (1,)
    assert sol.gradient(np.array([[1.5, 0.0], [0.0, 1.2]])).shape == (2, 2)


def test_solution_pickles_and_contains():
    import pickle

    dom = bem.Domain(outer=bem.sphere([0, 0], 2.0, 32),
                     holes=[bem.rounded_rectangle([-0.5, -0.2], [0.5, 0.2], 0.1, 64)])  # fmt: skip
    sol = bem.solve(dom, dirichlet={"outer": 0.0, 0: 1.0})
    back = pickle.loads(pickle.dumps(sol))
    p = np.array([[1.0, 1.0], [0.0, 0.5], [0.0, 0.0], [3.0, 0.0]])
    np.testing.assert_array_equal(dom.contains(p), [True, True, False, False])
    np.testing.assert_allclose(back.potential(p[:2]), sol.potential(p[:2]), rtol=1e-15)


def test_unchecked_evaluation_matches_checked_and_skips_the_test():
    sol = bem.solve(_annulus(), dirichlet={"outer": 0.0, 0: 1.0})
    p = np.array([[1.5, 0.0], [0.0, -1.3], [1.1, 1.1]])
    v, g = sol.evaluate(p)
    v_u, g_u = sol.evaluate(p, check=False)
    np.testing.assert_array_equal(v_u, v)
    np.testing.assert_array_equal(g_u, g)
    np.testing.assert_array_equal(sol.potential(p, check=False), v)
    np.testing.assert_array_equal(sol.gradient(p, check=False), g)
    # a point in the hole is refused when checked; unchecked it gives the exterior value ~0
    assert abs(float(sol.potential([[0.0, 0.0]], check=False)[0])) < 1e-6
    with pytest.raises(InputError, match="shape"):
        sol.potential(np.ones((3, 3)), check=False)


def test_patch_rule_points_carry_exact_normals():
    """N >= 4 curved patches: the normal at every rule point is that of the sphere there."""
    c = np.array([0.1, -0.2, 0.0, 0.3])
    b = bem.sphere(c, 1.5, 2)
    for near in (False, True):
        pts = b.near_points if near else b.quad_points
        exact = (pts - c) / 1.5
        np.testing.assert_allclose(b.point_normals(near), exact, atol=1e-12)
    flat = bem.box([-1.0] * 4, [1.0] * 4, 2)
    np.testing.assert_allclose(flat.point_normals()[:, 0], flat.normals, atol=0)
