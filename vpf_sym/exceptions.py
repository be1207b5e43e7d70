"""One root exception, :class:`VpfError`; leaves carry the offending data.

Every error raised for bad user input is a :class:`VpfError` subclass whose message is one line
naming what is wrong and how to fix it. The CLI prints that line and exits 2.
"""

from __future__ import annotations

__all__ = [
    "BemError",
    "CertificationError",
    "GeometryError",
    "InputError",
    "RobotError",
    "ScenarioError",
    "UnknownRobotError",
    "UnsupportedJointError",
    "UrdfError",
    "VpfError",
]


class VpfError(Exception):
    """Root of every error vpf_sym raises on purpose."""


class InputError(VpfError, ValueError):
    """A value given by the user has the wrong shape, is not finite, or is out of range."""


class RobotError(VpfError):
    """A robot could not be loaded or used."""


class UnknownRobotError(RobotError, KeyError):
    """A robot name is neither built in nor a path to a URDF file.

    Attributes:
        name: the name asked for.
        matches: close matches among the built-in names.
    """

    def __init__(self, name: str, matches: list[str], known: list[str]):
        self.name = name
        self.matches = matches
        hint = f"did you mean {', '.join(matches)}?" if matches else f"known: {', '.join(known)}"
        super().__init__(f"unknown robot '{name}': {hint} (or give a path to a .urdf file)")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class UrdfError(RobotError):
    """A URDF file is missing or malformed. Attributes: path, reason."""

    def __init__(self, path: str, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(f"cannot read URDF '{path}': {reason}")


class UnsupportedJointError(RobotError):
    """A joint type the symbolic twin does not support. Attributes: joint, joint_type."""

    def __init__(self, joint: str, joint_type: str):
        self.joint = joint
        self.joint_type = joint_type
        super().__init__(
            f"joint '{joint}' has unsupported type {joint_type}: only revolute, continuous, "
            "prismatic and fixed joints are supported (lock it with locked_joints=...)"
        )


class GeometryError(VpfError, ValueError):
    """A boundary, obstacle or band is malformed (open, self-intersecting, overlapping, ...)."""


class BemError(VpfError):
    """A boundary-element problem is ill-posed or failed to solve."""


class ScenarioError(VpfError, ValueError):
    """A scenario file or dictionary is malformed. Attributes: where (file or key path)."""

    def __init__(self, message: str, where: str | None = None):
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)


class CertificationError(VpfError):
    """A certification problem is ill-posed (empty or unbounded sets, band width <= 0, ...)."""
