"""The CasADi symbolic twin equals Pinocchio on every robot (D, c, g, fk, jacobian, ABA).

Independent references: Pinocchio's CRBA, RNEA (gravity-free model for c), generalised gravity,
ABA, frame placement and frame Jacobian, evaluated state by state; the twin is evaluated in batch
(``Function.map``). The robots cover revolute (RX, RY, RZ, unaligned, -z), continuous (RUBZ,
RUBY, unaligned: kinova and the test tree), prismatic (PX, PZ, unaligned: polar, unlocked panda
fingers, the test tree), fixed joints, locked joints and a branching tree.
"""

from pathlib import Path

import numpy as np
import pytest

from vpf_sym.robots import available_robots, load, random_states

# Both sides run the same O(nq) recursions in float64: differences are a few eps times the
# depth, ~1e-15 measured; 1e-10 (the bound) leaves five orders of margin.
REL_TOL = 1e-10
# Norm below which a reference counts as zero and the error is taken absolutely [SI units]
# (polar's g is exactly 0); no physical D, c, g, x or J entry here is that small.
ZERO_FLOOR = 1e-9
N_STATES = 100

TREE = Path(__file__).parent / "data" / "tree_unaligned.urdf"
CASES = {
    **{info.name: (info.name, {}) for info in available_robots()},
    "polar_m2.5": ("polar", {"mass": 2.5}),
    "panda_unlocked": ("panda", {"locked_joints": []}),
    "ur5_locked_wrist": ("ur5", {"locked_joints": {"wrist_3_joint": 0.7}}),
    "tree_unaligned": (str(TREE), {}),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    name, kwargs = CASES[request.param]
    robot = load(name, **kwargs)
    q, dq = random_states(robot, N_STATES, rng=sum(map(ord, request.param)))
    u = np.random.default_rng(1).standard_normal(q.shape) * 10.0
    return request.param, robot, q, dq, u


def _batch(f, *args: np.ndarray) -> np.ndarray:
    """Evaluate an SX Function on (n, k) row-stacked inputs; return (n, *output shape)."""
    n = args[0].shape[0]
    out = np.asarray(f.map(n)(*(a.T for a in args)), dtype=float)
    rows, cols = f.size_out(0)
    return out.reshape(rows, n, cols).transpose(1, 0, 2) if cols > 1 else out.T


def _max_rel_err(sym: np.ndarray, ref: np.ndarray) -> float:
    n = ref.shape[0]
    diff = np.linalg.norm((sym - ref).reshape(n, -1), axis=1)
    scale = np.maximum(np.linalg.norm(ref.reshape(n, -1), axis=1), ZERO_FLOOR)
    return float(np.max(diff / scale))


def test_twin_has_the_robot_dimensions(case):
    name, robot, *_ = case
    sym = robot.symbolic()
    assert sym.nq == robot.nq == len(robot.joint_names)
    for f in (sym.D, sym.c, sym.g, sym.fk, sym.jacobian, sym.forward_dynamics):
        assert f.is_a("SXFunction") and f.size_in(0) == (robot.nq, 1), name
    assert sym.D.size_out(0) == (robot.nq, robot.nq)
    assert sym.jacobian.size_out(0) == (3, robot.nq)
    assert sym.c.name_in() == ["q", "dq"] and sym.forward_dynamics.name_in() == ["q", "dq", "u"]


@pytest.mark.parametrize("quantity", ["D", "c", "g", "forward_dynamics"])
def test_dynamics_match_pinocchio(case, quantity):
    name, robot, q, dq, u = case
    f = getattr(robot.symbolic(), quantity)
    numeric = getattr(robot, quantity)
    args = {"D": (q,), "g": (q,), "c": (q, dq), "forward_dynamics": (q, dq, u)}[quantity]
    ref = np.array([numeric(*a) for a in zip(*args, strict=True)])
    err = _max_rel_err(_batch(f, *args), ref)
    assert err <= REL_TOL, f"{name}: {quantity} relative error {err:.2e}"


@pytest.mark.parametrize("which", ["ee", "last"])
def test_kinematics_match_pinocchio(case, which):
    name, robot, q, *_ = case
    frame = robot.ee_frame if which == "ee" else robot.frame_names[-1]
    sym = robot.symbolic(frame)
    x_ref = np.array([robot.fk(qi, frame) for qi in q])
    J_ref = np.array([robot.jacobian(qi, frame) for qi in q])
    ex = _max_rel_err(_batch(sym.fk, q), x_ref)
    eJ = _max_rel_err(_batch(sym.jacobian, q), J_ref)
    assert ex <= REL_TOL and eJ <= REL_TOL, f"{name}/{frame}: fk {ex:.2e}, jacobian {eJ:.2e}"


def test_twin_is_small(case):
    """Expression sizes stay sane (the certifier walks every instruction)."""
    name, robot, *_ = case
    counts = robot.symbolic().n_instructions
    # CRBA/RNEA are O(nq^2): measured <= 1600 instructions per function up to nq = 9.
    assert max(counts[k] for k in ("D", "c", "g")) <= 400 * robot.nq, (name, counts)
