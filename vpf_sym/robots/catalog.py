"""Built-in robots: where their URDF files are, their default frames, locks and options.

The arms come from the URDF files that the ``example-robot-data`` wheel installs under its cmeel
prefix (``.../cmeel.prefix/share/example-robot-data/robots``); they are read with Pinocchio's URDF
parser directly instead of through ``example-robot-data-loaders``, which pins an older
``example-robot-data``. The project's own descriptions (``polar``) live in the top-level
``robots/`` folder, installed as ``share/vpf_sym/robots`` by a wheel.
"""

from __future__ import annotations

import difflib
import functools
import importlib.metadata as metadata
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from vpf_sym.exceptions import RobotError, UnknownRobotError

__all__ = [
    "Builtin",
    "RobotInfo",
    "available_robots",
    "builtin",
    "builtin_names",
    "resolve_path",
    "source_label",
    "unknown_robot",
]

ERD = "example-robot-data"
PROJECT = "vpf_sym"


@dataclass(frozen=True)
class Builtin:
    """A built-in robot.

    Attributes:
        name: the name given to ``load``.
        package: distribution that ships the file (``example-robot-data`` or ``vpf_sym``).
        path: path of the URDF file inside that package's robot folder.
        ee_frame: default frame of ``fk`` and ``jacobian``.
        locked: joints locked (at 0, clipped into their limits) unless ``locked_joints`` is given.
        options: keyword options ``load`` accepts for this robot.
        configure: applies the options to the freshly read Pinocchio model (in place).
    """

    name: str
    package: str
    path: str
    ee_frame: str
    locked: tuple[str, ...] = ()
    options: tuple[str, ...] = ()
    configure: Callable[..., None] | None = None


def _configure_polar(model: pin.Model, mass: float = 1.0) -> None:
    """Polar: the body moved by joint ``r`` is a point mass ``mass`` [kg] at its frame origin."""
    model.inertias[model.getJointId("r")] = pin.Inertia(mass, np.zeros(3), np.zeros((3, 3)))


_BUILTINS = (
    Builtin("ur5", ERD, "ur_description/urdf/ur5_robot.urdf", "tool0"),
    Builtin("ur10", ERD, "ur_description/urdf/ur10_robot.urdf", "tool0"),
    Builtin(
        "panda",
        ERD,
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        locked=("panda_finger_joint1", "panda_finger_joint2"),
    ),
    Builtin("talos_arm", ERD, "talos_data/robots/talos_left_arm.urdf", "gripper_left_base_link"),
    Builtin("z1", ERD, "z1_description/urdf/z1.urdf", "gripperStator"),
    Builtin("kinova", ERD, "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    Builtin(
        "double_pendulum", ERD, "double_pendulum_description/urdf/double_pendulum.urdf", "link2"
    ),
    Builtin(
        "polar", PROJECT, "polar.urdf", "gripper", options=("mass",), configure=_configure_polar
    ),
)
_BY_NAME = {b.name: b for b in _BUILTINS}


class RobotInfo(NamedTuple):
    """One row of :func:`available_robots`: name, degrees of freedom, where the URDF comes from."""

    name: str
    dof: int
    source: str


def builtin_names() -> list[str]:
    """Names of the built-in robots, in catalogue order."""
    return [b.name for b in _BUILTINS]


def builtin(name: str) -> Builtin:
    """The catalogue entry of ``name``.

    Raises:
        UnknownRobotError: ``name`` is not built in; the message lists close matches.
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise unknown_robot(name) from None


def unknown_robot(name: str) -> UnknownRobotError:
    """The error for an unknown robot ``name``, listing the close built-in names."""
    names = builtin_names()
    return UnknownRobotError(name, difflib.get_close_matches(name, names, n=3, cutoff=0.5), names)


@functools.cache
def _erd_root() -> Path:
    marker = "share/example-robot-data/robots/"
    try:
        files = metadata.files(ERD) or []
    except metadata.PackageNotFoundError:
        files = []
    for f in files:
        s = str(f).replace("\\", "/")
        if marker in s:
            full = Path(str(f.locate()))
            return Path(str(full).replace("\\", "/").split(marker)[0]) / marker
    for entry in sys.path:  # e.g. a cmeel prefix on the path without wheel metadata
        candidate = Path(entry) / "cmeel.prefix" / marker
        if candidate.is_dir():
            return candidate
    raise RobotError(f"cannot find the {ERD} robot files: install them with pip install {ERD}")


@functools.cache
def _project_root() -> Path:
    marker = "share/vpf_sym/robots"
    package = Path(__file__).resolve().parents[1]  # .../vpf_sym
    candidates = [package.parent / "robots"]  # source tree or editable install
    try:
        files = metadata.files(PROJECT) or []
    except metadata.PackageNotFoundError:
        files = []
    candidates += [
        Path(str(f.locate())).parent for f in files if marker in str(f).replace("\\", "/")
    ]
    candidates += [Path(sys.prefix) / marker, package.parent / marker]  # venv; pip --target
    for candidate in candidates:
        if (candidate / "polar.urdf").is_file():
            return candidate.resolve()
    raise RobotError("cannot find vpf_sym's robot files (share/vpf_sym/robots): reinstall vpf_sym")


def resolve_path(entry: Builtin) -> Path:
    """Absolute path of the URDF file of a built-in robot."""
    root = _erd_root() if entry.package == ERD else _project_root()
    return root / entry.path


def source_label(entry: Builtin) -> str:
    """Human-readable origin of a built-in robot, e.g. ``example-robot-data 6.0.0: ur_...``."""
    try:
        version = metadata.version(entry.package)
    except metadata.PackageNotFoundError:
        version = "?"
    folder = "" if entry.package == ERD else "robots/"
    return f"{entry.package} {version}: {folder}{entry.path}"


@functools.cache
def available_robots() -> tuple[RobotInfo, ...]:
    """The built-in robots as ``(name, dof, source)`` rows (loads each model once)."""
    from vpf_sym.robots.loader import load

    return tuple(RobotInfo(b.name, load(b.name).nq, source_label(b)) for b in _BUILTINS)
