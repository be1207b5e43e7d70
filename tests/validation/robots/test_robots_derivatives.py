"""CasADi derivatives of the twin's D and c against central finite differences of Pinocchio.

``dD/dq``, ``dc/dq`` and ``dc/ddq`` from ``casadi.jacobian`` on the SX twin; references are
central differences ``(f(x + h e_k) - f(x - h e_k)) / 2h`` of the numeric (Pinocchio) functions,
so a wrong derivative and a twin that drifts from Pinocchio both fail.
"""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from vpf_sym.robots import available_robots, load, random_states

# Central-difference step [rad or m]: truncation h^2 |f'''| / 6 and rounding eps |f| / h balance
# near h = eps^(1/3) ~ 6e-6.
H = 1e-5
# Error bound relative to max(|f|, |f'|): h^2 |f'''| / 6 + eps / h with |f'''| <= ~100 max(|f|,
# |f'|) for arms of ~1 m and angles in rad: 2e-9 + 2e-11 (measured <= 1.1e-10).
FD_TOL = 1e-8
N_STATES = 5

TREE = Path(__file__).parent / "data" / "tree_unaligned.urdf"
NAMES = [info.name for info in available_robots()] + [str(TREE)]


@pytest.fixture(scope="module", params=NAMES, ids=lambda n: Path(n).stem)
def twin(request):
    robot = load(request.param)
    sym = robot.symbolic()
    q, dq = ca.SX.sym("q", robot.nq), ca.SX.sym("dq", robot.nq)
    D, c = ca.vec(sym.D(q)), sym.c(q, dq)
    derivatives = ca.Function(
        "derivatives",
        [q, dq],
        [ca.jacobian(D, q), ca.jacobian(c, q), ca.jacobian(c, dq)],
        ["q", "dq"],
        ["dD_dq", "dc_dq", "dc_ddq"],
    )
    return robot, derivatives


def _central(f, x: np.ndarray) -> np.ndarray:
    """(size of f, len(x)) central-difference Jacobian of f (vectorised column-major)."""
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = H
        cols.append((np.ravel(f(x + e), order="F") - np.ravel(f(x - e), order="F")) / (2 * H))
    return np.stack(cols, axis=1)


def _rel(exact: np.ndarray, fd: np.ndarray, value: np.ndarray) -> float:
    scale = max(np.max(np.abs(exact)), np.max(np.abs(value)), 1e-12)
    return float(np.max(np.abs(exact - fd)) / scale)


def test_derivatives_match_finite_differences(twin):
    robot, derivatives = twin
    Q, dQ = random_states(robot, N_STATES, rng=11)
    # keep q +- h inside the limits, where the model is smooth
    Q = np.clip(Q, robot.lower + 2 * H, robot.upper - 2 * H)
    worst = {"dD_dq": 0.0, "dc_dq": 0.0, "dc_ddq": 0.0}
    for q, dq in zip(Q, dQ, strict=True):
        out = derivatives(q=q, dq=dq)
        refs = {
            "dD_dq": (_central(robot.D, q), robot.D(q)),
            "dc_dq": (_central(lambda x, dq=dq: robot.c(x, dq), q), robot.c(q, dq)),
            "dc_ddq": (_central(lambda v, q=q: robot.c(q, v), dq), robot.c(q, dq)),
        }
        for key, (fd, value) in refs.items():
            worst[key] = max(worst[key], _rel(np.asarray(out[key]), fd, value))
    assert max(worst.values()) <= FD_TOL, f"{robot.name}: {worst}"
