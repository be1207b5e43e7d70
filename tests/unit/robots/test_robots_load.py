"""``vpf_sym.robots.load`` and ``Robot``: catalogue, coordinates, locks, pickling, errors."""

import pickle
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from vpf_sym.exceptions import (
    InputError,
    RobotError,
    UnknownRobotError,
    UnsupportedJointError,
    UrdfError,
    VpfError,
)
from vpf_sym.robots import Robot, SymbolicDynamics, available_robots, load

EXPECTED_DOF = {
    "ur5": 6, "ur10": 6, "panda": 7, "talos_arm": 7, "z1": 7, "kinova": 6,
    "double_pendulum": 2, "polar": 2,
}

LINK = (
    '<link name="{0}"><inertial><mass value="1"/>'
    '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
)


def urdf_with_joint(tmp_path: Path, joint_type: str) -> Path:
    """A two-link URDF whose first joint has ``joint_type``, followed by a revolute joint."""
    text = (
        '<robot name="tiny">' + '<link name="world"/>' + LINK.format("a") + LINK.format("b")
        + f'<joint name="base_joint" type="{joint_type}"><parent link="world"/>'
        '<child link="a"/><axis xyz="0 0 1"/></joint>'
        '<joint name="elbow" type="revolute"><parent link="a"/><child link="b"/>'
        '<origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="10" velocity="2"/></joint></robot>'
    )
    path = tmp_path / f"tiny_{joint_type}.urdf"
    path.write_text(text)
    return path


def test_catalogue_lists_every_builtin_with_its_dof():
    rows = available_robots()
    assert {r.name: r.dof for r in rows} == EXPECTED_DOF
    for r in rows:
        assert r.source.startswith(("example-robot-data", "vpf_sym")), r
        assert load(r.name).urdf_path.is_file()


def test_robot_attributes_have_consistent_shapes():
    robot = load("ur5")
    assert isinstance(robot, Robot) and robot.nq == 6
    assert robot.joint_names[0] == "shoulder_pan_joint" and len(robot.joint_names) == 6
    for a in (robot.lower, robot.upper, robot.velocity_limit, robot.effort_limit):
        assert a.shape == (6,) and not a.flags.writeable
    assert np.all(robot.lower < robot.upper)
    assert robot.ee_frame == "tool0" and robot.ee_frame in robot.frame_names
    q0 = robot.neutral()
    assert q0.shape == (6,) and np.all((robot.lower <= q0) & (q0 <= robot.upper))
    assert robot.D(q0).shape == (6, 6) and robot.c(q0, q0).shape == (6,)
    assert robot.fk(q0).shape == (3,) and robot.jacobian(q0).shape == (3, 6)
    assert isinstance(robot.symbolic(), SymbolicDynamics)


def test_neutral_is_zero_clipped_into_the_limits():
    kinova = load("kinova")  # joint 2 is limited to [0.82, 5.46] rad
    np.testing.assert_array_equal(kinova.neutral(), np.clip(0.0, kinova.lower, kinova.upper))
    assert kinova.neutral()[1] == kinova.lower[1] > 0
    assert load("polar").neutral()[1] == load("polar").lower[1]


def test_continuous_joints_have_one_angle_and_no_limits():
    kinova = load("kinova")
    assert kinova.nq == 6 and kinova.model.nq == 9 and kinova.model.nv == 6
    cont = [i for i, t in enumerate(kinova.joint_types) if t == "continuous"]
    assert cont == [0, 3, 5]
    assert np.all(np.isinf(kinova.lower[cont])) and np.all(np.isinf(kinova.upper[cont]))
    q = np.linspace(0.1, 0.6, 6)
    qp = kinova.to_pinocchio(q)
    np.testing.assert_allclose(qp[:2], [np.cos(0.1), np.sin(0.1)], rtol=1e-15)
    # an angle and the same angle plus a full turn are the same configuration
    q2 = q.copy()
    q2[cont] += 2 * np.pi
    np.testing.assert_allclose(kinova.D(q2), kinova.D(q), atol=1e-14)


def test_unspecified_urdf_limits_become_infinite():
    pendulum = load("double_pendulum")  # its URDF writes lower = upper = velocity = effort = 0
    for a in (pendulum.upper, pendulum.velocity_limit, pendulum.effort_limit):
        assert np.all(np.isinf(a))


def test_panda_fingers_are_locked_by_default_and_can_be_unlocked():
    locked, free = load("panda"), load("panda", locked_joints=[])
    assert locked.nq == 7 and "panda_finger_joint1" not in locked.joint_names
    assert free.nq == 9 and free.joint_types[-2:] == ["prismatic", "prismatic"]
    # the locked model is the free one at zero finger opening
    q = np.random.default_rng(0).uniform(locked.lower, locked.upper)
    np.testing.assert_allclose(locked.D(q), free.D(np.r_[q, 0.0, 0.0])[:7, :7], atol=1e-14)


def test_locking_at_a_value_fixes_that_value():
    full = load("ur5")
    reduced = load("ur5", locked_joints={"elbow_joint": 0.5})
    assert reduced.nq == 5 and "elbow_joint" not in reduced.joint_names
    q = np.array([0.1, -0.7, 0.3, 0.2, -0.4])
    np.testing.assert_allclose(reduced.fk(q), full.fk(np.insert(q, 2, 0.5)), atol=1e-15)
    kinova = load("kinova")  # a continuous joint is locked at an angle too
    wristless = load("kinova", locked_joints={"j2s6s200_joint_6": 0.3})
    q = kinova.neutral()[:5] + 0.2
    np.testing.assert_allclose(wristless.D(q), kinova.D(np.r_[q, 0.3])[:5, :5], atol=1e-15)
    np.testing.assert_allclose(
        wristless.fk(q, "j2s6s200_end_effector"), kinova.fk(np.r_[q, 0.3]), atol=1e-15
    )


def test_unknown_locked_joint_names_the_valid_ones():
    with pytest.raises(InputError, match="'wrist_9'.*valid names are shoulder_pan_joint"):
        load("ur5", locked_joints=["wrist_9"])
    with pytest.raises(InputError, match="within"):
        load("ur5", locked_joints={"elbow_joint": 4.0})  # limit is pi
    with pytest.raises(InputError, match="list of joint names"):
        load("ur5", locked_joints="elbow_joint")


def test_options_are_checked():
    with pytest.raises(InputError, match="no option 'mass'.*none"):
        load("ur5", mass=2.0)
    with pytest.raises(InputError, match="no option 'length'.*mass"):
        load("polar", length=2.0)
    with pytest.raises(InputError, match="mass.*> 0"):
        load("polar", mass=-1.0)


def test_pickle_round_trip_rebuilds_the_same_robot():
    robot = load("polar", mass=2.0)
    robot.symbolic()  # the cache must not be in the way
    clone = pickle.loads(pickle.dumps(robot))
    assert clone.name == "polar" and clone.spec == robot.spec
    q, dq = np.array([0.3, 1.5]), np.array([0.2, -0.1])
    np.testing.assert_array_equal(clone.D(q), robot.D(q))
    np.testing.assert_array_equal(clone.c(q, dq), robot.c(q, dq))
    np.testing.assert_array_equal(clone.symbolic().D(q).full(), robot.symbolic().D(q).full())
    panda = pickle.loads(pickle.dumps(load("panda", locked_joints={"panda_joint7": 0.1})))
    assert panda.nq == 8


def test_numeric_calls_from_several_threads_agree():
    robot = load("panda")
    Q = np.random.default_rng(3).uniform(robot.lower, robot.upper, (64, robot.nq))
    expected = [robot.D(q) for q in Q]
    with ThreadPoolExecutor(max_workers=4) as pool:
        got = list(pool.map(robot.D, Q))
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_array_equal(a, b)


def test_symbolic_twin_is_cached():
    a, b = load("ur10"), load("ur10")
    assert a.symbolic() is a.symbolic()
    assert a.symbolic().D is b.symbolic().D  # one build per process for the same recipe
    assert a.symbolic("wrist_3_link").fk is not a.symbolic().fk


def test_unknown_name_lists_close_matches():
    with pytest.raises(UnknownRobotError, match="did you mean ur5, ur10") as e:
        load("ur6")
    assert isinstance(e.value, RobotError) and "\n" not in str(e.value)
    with pytest.raises(UnknownRobotError, match="did you mean panda"):
        load("pamda")
    with pytest.raises(UnknownRobotError, match="known: ur5"):
        load("zzzzzzzzzz")


def test_missing_and_malformed_urdf_give_path_and_reason(tmp_path):
    missing = tmp_path / "nothing.urdf"
    with pytest.raises(UrdfError, match=r"nothing\.urdf.*no such file"):
        load(missing)
    garbage = tmp_path / "garbage.urdf"
    garbage.write_text("this is <not xml")
    with pytest.raises(UrdfError, match=r"garbage\.urdf.*not valid XML") as e:
        load(str(garbage))
    assert e.value.path == str(garbage) and "\n" not in str(e.value)
    wrong_root = tmp_path / "root.urdf"
    wrong_root.write_text("<sdf/>")
    with pytest.raises(UrdfError, match="<sdf>"):
        load(wrong_root)
    broken = tmp_path / "broken.urdf"
    broken.write_text(
        '<robot name="b"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
        '<child link="missing_link"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
        "</joint></robot>"
    )
    with pytest.raises(UrdfError, match="broken.urdf") as e:
        load(broken)
    assert "missing_link" in e.value.reason and "\n" not in str(e.value)


@pytest.mark.parametrize("joint_type, pin_type", [("floating", "FreeFlyer"), ("planar", "Planar")])
def test_unsupported_joint_names_joint_and_type(tmp_path, joint_type, pin_type):
    path = urdf_with_joint(tmp_path, joint_type)
    with pytest.raises(UnsupportedJointError, match=f"'base_joint'.*{joint_type}.*{pin_type}") as e:
        load(path)
    assert e.value.joint == "base_joint" and joint_type in e.value.joint_type
    # locking the offending joint makes the rest usable
    robot = load(path, locked_joints=["base_joint"])
    assert robot.nq == 1 and robot.joint_names == ["elbow"]
    assert robot.symbolic().D.size_out(0) == (1, 1)


def test_wrong_shapes_are_value_errors_naming_the_shape():
    robot = load("ur5")
    with pytest.raises(InputError, match=r"q must have shape \(6,\), got shape \(5,\)"):
        robot.D(np.zeros(5))
    with pytest.raises(ValueError, match=r"dq must have shape \(6,\)"):
        robot.c(np.zeros(6), np.zeros((6, 1)))
    with pytest.raises(InputError, match="finite"):
        robot.g(np.full(6, np.nan))
    with pytest.raises(InputError, match=r"u must have shape \(6,\)"):
        robot.forward_dynamics(np.zeros(6), np.zeros(6), [1.0])
    with pytest.raises(InputError, match="no frame 'tool1': did you mean tool0"):
        robot.fk(np.zeros(6), frame="tool1")
    with pytest.raises(InputError, match="no frame"):
        robot.symbolic("tool1")


def test_errors_share_the_root():
    for cls in (InputError, UnknownRobotError, UrdfError, UnsupportedJointError):
        assert issubclass(cls, VpfError)
