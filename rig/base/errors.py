"""Every error a user of dd_rig can be shown: one module, one base class.

Each ``str()`` is one line meant for the user; ``rig`` prints it after ``rig: error:``
and exits with code 2 (a malformed input the user can fix).
"""

from __future__ import annotations

__all__ = ["AnalysisError", "BagError", "ConfigError", "LawError", "RigError"]


class RigError(Exception):
    """Base of the errors ``rig`` reports as one line and exit code 2."""


class ConfigError(RigError, ValueError):
    """A malformed configuration; ``str()`` is one line naming the file, the key and the problem."""

    def __init__(self, path, key: str, problem: str):
        self.path, self.key, self.problem = str(path), key, problem
        super().__init__(f"{path}: {key}: {problem}")


class BagError(RigError):
    """A bag that cannot be used as asked."""


class AnalysisError(BagError):
    """A bag that lacks what an index needs (``rig analyze``); ``str()`` is one line naming the topic."""


class LawError(RigError):
    """A user control law that gave no usable torque in the batch engine (``str()``: the law, the sample, why)."""
