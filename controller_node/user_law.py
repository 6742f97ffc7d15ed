"""Control laws of your own: the interface, the loading, and the registry of laws loaded.

A user law is a Python class named ``package.module:Class`` (importable), ``path/to/file.py:Class``
(a file; a relative path is taken from the current directory) or the name of an entry point in
the group :data:`ENTRY_POINT_GROUP` (``dd_rig.laws``). It goes wherever a built-in law goes: the
controller node (realtime and lockstep), the batch engine, ``rig run --law``, ``rig reproduce
--law``, ``rig sweep``. The interface (docs/your_controller.md)::

    from controller_node.user_law import ControlLaw, Param

    class PdGravity(ControlLaw):
        group = "pdg"                                        # parameters pdg.<name>
        parameters = (Param("kp_nm_per_rad", "double_array", 100.0, "Kp", units="N·m/rad", min=0.0, size="joints"),)

        def __init__(self, robot, params):                  # robot: RobotFacts, params: name → value
            self.kp, self.g = params["kp_nm_per_rad"], robot.gravity_nm

        def torque(self, q, qd, q_d, k, t):                 # (n,) arrays [rad, rad/s]; sample k, t = k·T [s]
            return self.kp * (q_d - q) + self.g(q)          # the unsaturated torque, shape (n,) [N·m]

The rig saturates what ``torque`` returns at the Table I limits
(:func:`rig.base.saturation.saturate`) and refuses what is not ``n`` finite numbers
(:mod:`controller_node.guarded`): a law cannot skip either. A class need not derive from
:class:`ControlLaw`; it needs ``parameters`` (a tuple of :class:`rig.base.params.Param`, may be
empty), ``group`` (optional: default the class name in lower case), ``__init__(robot, params)``
and ``torque(q, qd, q_d, k, t)``.

**A parameter set never imports code.** Laws are loaded at start-up only (:func:`load`: the
``law`` and ``laws`` a node or an experiment file names, ``rig run --law/--load-law``, and every
registered entry point, :func:`load_entry_points`); at runtime :func:`known` looks only into
:data:`REGISTRY`. Pure Python (numpy, importlib); no ROS import.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import re
import sys
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from rig.base.errors import ConfigError
from rig.base.params import Param

from .gravity import nominal_gravity
from .laws import GAIN_KEYS, LAWS

__all__ = ["ENTRY_POINT_GROUP", "REGISTRY", "ControlLaw", "LawSpec", "Param", "RobotFacts", "known", "load"]

#: The entry-point group of registered laws (``[options.entry_points] dd_rig.laws = name = module:Class``).
ENTRY_POINT_GROUP = "dd_rig.laws"
#: law name (as it was named) → :class:`LawSpec`, every user law this process loaded.
REGISTRY: dict = {}
#: Parameter groups a user law may not take (the built-in laws' and the node's own names).
RESERVED_GROUPS = frozenset(group for group, _ in GAIN_KEYS.values()) | {"law", "laws", "target_deg", "robot", "mode"}
_GROUP = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class RobotFacts:
    """What a law knows of the robot (all the controller knows).

    Attributes
    ----------
    n : int
        Number of joints.
    joint_names : tuple of str
    torque_limit_nm : ndarray, shape (n,)
        τ_max of Table I [N·m] (the rig clips the law's torque to ±τ_max).
    sample_period_s : float
        T [s] (2.5 ms on the BUAP arm).
    gravity : rig.base.gravity.Gravity
        The controller's nominal ĝ as data (kind and coefficients), for a law that compiles its own kernel.
    """

    n: int
    joint_names: tuple
    torque_limit_nm: np.ndarray
    sample_period_s: float
    gravity: object

    @classmethod
    def of(cls, robot: dict) -> RobotFacts:
        """The facts of a robot file (:func:`rig.base.robots.load_robot`)."""
        return cls(
            int(robot["n"]),
            tuple(robot["joint_names"]),
            np.array(robot["torque_limit_nm"], dtype=float),
            float(robot["sample_period_s"]),
            nominal_gravity(robot),
        )

    def gravity_nm(self, q_rad) -> np.ndarray:
        """ĝ(q), shape (n,) [N·m], of q shape (n,) [rad]: the nominal gravity the built-in laws compensate."""
        return self.gravity.torque_nm(q_rad)


class ControlLaw:
    """Base class of a user law (optional: any class with these members will do).

    Attributes
    ----------
    group : str
        Prefix of the law's ROS parameters (``<group>.<name>``); lower case, not a built-in group.
    parameters : tuple of rig.base.params.Param
        The law's parameters: name, type (``double``, ``int``, ``bool``, ``string``,
        ``double_array``), default, description, ``units``, ``min``/``max``, ``size="joints"``.
        A ``double_array`` default may be a list (one value per joint). Each becomes a runtime
        parameter of the controller node, checked against its row on every set.
    """

    group: str = ""
    parameters: tuple = ()

    def __init__(self, robot: RobotFacts, params: dict):
        self.robot, self.params = robot, params

    def torque(self, q, qd, q_d, k, t):
        """The unsaturated torque τ_raw [N·m], shape (n,).

        Parameters
        ----------
        q, qd : ndarray, shape (n,)
            Measured angle [rad] and backward-difference velocity [rad/s] of sample ``k``.
        q_d : ndarray, shape (n,)
            The target [rad].
        k : int
            Sample index (the estimates the controller has received since it started).
        t : float
            k·T [s].
        """
        raise NotImplementedError


@dataclass(frozen=True)
class LawSpec:
    """One loaded user law: its name, class, parameter group and its rows (``<group>.<name>``)."""

    name: str
    cls: type
    group: str
    rows: tuple

    def params_of(self, values: dict) -> dict:
        """The law's parameters (short name → value; arrays as float ndarrays) from the node's values."""
        out = {}
        for row in self.rows:
            value = values[row.name]
            out[row.name.split(".", 1)[1]] = np.array(value, dtype=float) if row.type == "double_array" else value
        return out


def known(name: str) -> bool:
    """Whether ``name`` is a built-in law or a user law already loaded (never imports)."""
    return name in LAWS or name in REGISTRY


def known_text() -> str:
    """The laws a runtime set may choose, as one line."""
    return ", ".join((*LAWS, *REGISTRY))


def load(name: str, where, key: str = "law") -> LawSpec | None:
    """Load the law ``name`` (start-up only) and register it; None for a built-in law.

    Raises ConfigError (``<where>: <key>: cannot load law '<name>': <why>``, one line) for a law
    that cannot be imported or does not have the interface.
    """
    if name in LAWS:
        return None
    if name in REGISTRY:
        return REGISTRY[name]
    try:
        cls = _import(name)
        spec = _spec(name, cls)
    except Exception as exc:  # whatever the import raised, it is one line for the user
        why = (str(exc).strip().splitlines() or [""])[0]
        raise ConfigError(where, key, f"cannot load law {name!r}: {type(exc).__name__}: {why}") from None
    for other in REGISTRY.values():
        if other.group == spec.group:
            raise ConfigError(where, key, f"law {name!r}: parameter group {spec.group!r} is {other.name!r}'s already")
    REGISTRY[name] = spec
    return spec


def load_named(values: dict, where, key_of=str) -> None:
    """Load every user law a node's or a file's ``law`` and ``laws`` (comma-separated) name.

    ``key_of``: parameter name → the key an error names (default the name itself). A ``law``
    that is neither ``module:Class`` nor an entry point is left to the ``law`` row's check.
    """
    law = values.get("law")
    if isinstance(law, str) and law and (":" in law or law in entry_point_names()):
        load(law, where, key_of("law"))
    laws = values.get("laws", "")
    for name in split_laws(laws if isinstance(laws, str) else ""):
        load(name, where, key_of("laws"))


def entry_point_names() -> tuple:
    """The names registered in :data:`ENTRY_POINT_GROUP`."""
    return tuple(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))


def load_entry_points(where) -> None:
    """Load every law registered in :data:`ENTRY_POINT_GROUP`."""
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        load(ep.name, where, f"entry point {ENTRY_POINT_GROUP}")


def split_laws(text: str) -> list:
    """``"a:B, c.py:D"`` → ``["a:B", "c.py:D"]``."""
    return [part.strip() for part in (text or "").split(",") if part.strip()]


def label(name: str) -> str:
    """A law's name fit for a folder name: ``examples/my_law.py:FilteredPd`` → ``FilteredPd``."""
    return re.sub(r"[^\w.-]+", "_", name.rpartition(":")[2] or name)


def rows() -> tuple:
    """Every loaded law's parameter rows."""
    return tuple(row for spec in REGISTRY.values() for row in spec.rows)


def _import(name: str):
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return ep.load()
    module_name, sep, attr = name.rpartition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"not a built-in law ({', '.join(LAWS)}), an entry point, or module:Class")
    if module_name.endswith(".py"):
        module = _import_file(Path(module_name))
    else:
        module = importlib.import_module(module_name)
    obj = module
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _import_file(path: Path):
    path = path.resolve()
    if not path.is_file():
        raise FileNotFoundError(f"no file {path}")
    module_name = "dd_rig_user_law_" + re.sub(r"\W", "_", path.stem)
    if module_name in sys.modules and getattr(sys.modules[module_name], "__file__", None) == str(path):
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # before exec, so that the law's classes pickle (sweep pools)
    spec.loader.exec_module(module)
    return module


def _spec(name: str, cls) -> LawSpec:
    if not isinstance(cls, type) or not callable(getattr(cls, "torque", None)):
        raise TypeError(f"{cls!r} is not a class with a torque(q, qd, q_d, k, t) method")
    group = getattr(cls, "group", "") or cls.__name__.lower()
    if not _GROUP.match(group) or group in RESERVED_GROUPS:
        raise ValueError(f"parameter group {group!r}: lower-case letters, digits, _; not a built-in's")
    params = tuple(getattr(cls, "parameters", ()) or ())
    return LawSpec(name, cls, group, tuple(_row(group, p) for p in params))


def _row(group: str, p) -> Param:
    """A law's parameter as a runtime row of the controller node, ``<group>.<name>``."""
    if not isinstance(p, Param):
        raise TypeError(f"parameters must be rig.base.params.Param rows, got {p!r}")
    changes = {"name": f"{group}.{p.name}", "runtime": True, "scope": "experiment"}
    if p.type == "double_array" and isinstance(p.default, (list, tuple)):
        default = [float(v) for v in p.default]
        changes.update(default=None, default_from=lambda robot, d=default: list(d), default_doc=str(default))
    return dataclasses.replace(p, **changes)
