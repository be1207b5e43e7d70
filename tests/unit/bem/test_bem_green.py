"""Fundamental solution and kernels of vpf_sym.bem.green against definitions and differences."""

import math

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.exceptions import InputError

FD_STEP = 1e-4  # central differences: truncation ~ h^2 |f'''| ~ 1e-8 at |d| ~ 1
FD_TOL = 1e-6  # relative: truncation 1e-8 plus roundoff eps/h^2 ~ 1e-8, with margin
LAPLACE_TOL = 1e-4  # 5-point second differences with h = 1e-3: ~h^2 f'''' + eps/h^2 ~ 1e-6 rel


def _points(dim, rng, m=5):
    return rng.normal(size=(m, dim)) + 0.5


@pytest.mark.parametrize("dim", range(2, 9))
def test_fundamental_solution_matches_closed_form(dim):
    r = np.array([0.3, 1.0, 2.5])
    d = np.zeros((3, dim))
    d[:, 0] = r
    area = 2 * math.pi ** (dim / 2) / math.gamma(dim / 2)
    want = -np.log(r) / (2 * np.pi) if dim == 2 else r ** (2 - dim) / ((dim - 2) * area)
    np.testing.assert_allclose(bem.fundamental(d), want, rtol=1e-14, err_msg=f"N={dim}")
    assert bem.sphere_area(dim) == pytest.approx(area, rel=1e-15)


@pytest.mark.parametrize("dim", range(2, 9))
def test_flux_of_phi_through_sphere_is_minus_one(dim):
    """Phi'(r) |S^{N-1}| r^{N-1} = -1 (-Delta Phi = delta): checks the constants."""
    r = 0.7
    d = np.zeros((1, dim))
    d[0, 0] = r
    radial = bem.fundamental_gradient(d)[0, 0]
    assert radial * bem.sphere_area(dim) * r ** (dim - 1) == pytest.approx(-1.0, rel=1e-13)


@pytest.mark.parametrize("dim", [2, 3, 4, 6, 8])
def test_gradients_match_finite_differences(dim):
    rng = np.random.default_rng(dim)
    d = _points(dim, rng)
    nu = rng.normal(size=dim)
    nu /= np.linalg.norm(nu)
    eye = np.eye(dim) * FD_STEP
    fd_phi = np.stack(
        [(bem.fundamental(d + e) - bem.fundamental(d - e)) / (2 * FD_STEP) for e in eye], axis=1
    )
    fd_dl = np.stack(
        [(bem.double_layer(d + e, nu) - bem.double_layer(d - e, nu)) / (2 * FD_STEP) for e in eye],
        axis=1,
    )
    scale = np.abs(fd_phi).max()
    np.testing.assert_allclose(bem.fundamental_gradient(d), fd_phi, atol=FD_TOL * scale)
    np.testing.assert_allclose(
        bem.double_layer_gradient(d, nu), fd_dl, atol=FD_TOL * np.abs(fd_dl).max()
    )
    # d_nu_y Phi(x - y) = -nu . grad_x Phi
    np.testing.assert_allclose(bem.double_layer(d, nu), -(bem.fundamental_gradient(d) @ nu))


@pytest.mark.parametrize("dim", [2, 3, 5, 8])
def test_fundamental_solution_is_harmonic(dim):
    rng = np.random.default_rng(10 + dim)
    d = _points(dim, rng, 3)
    h = 1e-3
    lap = (
        sum(
            bem.fundamental(d + h * e) - 2 * bem.fundamental(d) + bem.fundamental(d - h * e)
            for e in np.eye(dim)
        )
        / h**2
    )
    scale = np.abs(bem.fundamental(d)).max() / np.min(np.linalg.norm(d, axis=1)) ** 2
    assert np.abs(lap).max() < LAPLACE_TOL * scale


def test_dimension_out_of_range_is_refused():
    with pytest.raises(InputError, match="dimension"):
        bem.fundamental(np.ones((2, 9)))
    with pytest.raises(InputError, match="dimension"):
        bem.sphere_area(1)
