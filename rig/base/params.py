"""Parameter tables: every ROS parameter a rig node has, written once.

Each node package holds one :class:`Table` (``<node>/parameters.py``). From it the node
declares its ROS parameters (``rig.runtime.parameters``: descriptors with the
description, the range and ``read_only``), the experiment loader validates an
experiment file (``rig.engines.experiment``) and ``python -m rig.engines.parameter_reference``
writes ``docs/parameters.md``. A row carries what a ``generate_parameter_library`` YAML
entry does (``type``, ``default_value``, ``description``, ``read_only``, ``validation:
bounds<> / one_of<> / fixed_size<>``) plus the units and who may set it. The tables are
Python, not YAML, because some rows are made from other facts: the gains from
:data:`controller_node.laws.GAIN_KEYS`, the influences (whose ranges
:mod:`robot_sim_node.influences` checks against these rows), array sizes and some defaults from the robot
file (``n`` joints, the plant's true gravity).

Checks come in two parts, as ROS applies them: :meth:`Param.type_reason` is how a ROS
parameter file types a value (``1`` is an integer, ``[1, 2]`` an integer array: a
double needs its decimal point), which rclpy enforces on a running node by itself;
:meth:`Param.value_reason` is the rest (range, choices, array size, finiteness), for a
value already of the right type. Both return a one-line reason, or None.
Pure Python; no ROS import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

__all__ = ["SCOPES", "SIZES", "Param", "Table", "markdown"]

#: Parameter types (the ROS ones the rig uses; names as generate_parameter_library spells them).
TYPES = ("bool", "int", "double", "string", "double_array")

#: Array sizes a row may name: size name → (robot file → number of values, text for the docs).
SIZES = {
    "joints": (lambda robot: robot["n"], "one per joint"),
    "gravity terms": (lambda robot: len(robot["nominal_gravity_nm"]), "one per gravity term of the robot model"),
}

#: Who sets a parameter: ``experiment``: an experiment file may; ``run``: ``rig run`` sets it
#: for each run from its options (an experiment file may not, so that every engine runs the
#: same experiment); ``rclpy``: rclpy declares it on every node itself.
SCOPES = ("experiment", "run", "rclpy")


@dataclass(frozen=True)
class Param:
    """One row of a node's parameter table.

    Attributes
    ----------
    name : str
        The ROS parameter name (dotted for a group: ``he1.kv_nm``).
    type : str
        One of :data:`TYPES`.
    default
        The declared default. For an array with a ``size``, the value of every element;
        None when ``default_from`` gives it.
    description : str
        One line for the descriptor and the reference.
    units : str
        ``""`` for a dimensionless or non-numeric parameter.
    min, max : int or float, optional
        Inclusive bounds (of every element, for an array); None: unbounded on that side.
    choices : tuple of str, optional
        The values a string may take.
    runtime : bool
        Settable while the node runs; otherwise declared read-only.
    size : str, optional
        For arrays: a key of :data:`SIZES` (the length the robot file implies).
    scope : str
        One of :data:`SCOPES`.
    default_from : callable, optional
        robot file → default, for a default the robot decides.
    default_doc : str
        The default as the reference states it when ``default_from`` gives it.
    range_doc_text : str
        A range checked outside the row (by the node's cross-parameter check), as the
        reference states it.
    """

    name: str
    type: str
    default: object
    description: str
    units: str = ""
    min: float | None = None
    max: float | None = None
    choices: tuple | None = None
    runtime: bool = False
    size: str | None = None
    scope: str = "experiment"
    default_from: object = None
    default_doc: str = ""
    range_doc_text: str = ""

    def __post_init__(self):
        if self.type not in TYPES or self.scope not in SCOPES or (self.size is not None and self.size not in SIZES):
            raise ValueError(f"parameter {self.name}: bad type, scope or size")

    def default_for(self, robot: dict):
        """The default value on ``robot`` (a robot file as :func:`rig.base.robots.load_robot` gives it)."""
        if self.default_from is not None:
            return self.default_from(robot)
        if self.size is not None:
            return [self.default] * self.length(robot)
        return self.default

    def length(self, robot: dict) -> int | None:
        """Number of values an array holds on ``robot`` (None: not an array of fixed size)."""
        return None if self.size is None else SIZES[self.size][0](robot)

    def type_reason(self, value) -> str | None:
        """Why a parameter file's ``value`` is not of this row's ROS type, or None."""
        if self.type == "bool":
            ok = isinstance(value, bool)
        elif self.type == "int":
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif self.type == "double":
            ok = isinstance(value, float)
        elif self.type == "string":
            ok = isinstance(value, str)
        else:
            return _double_array_type_reason(value)
        return None if ok else f"expected {self._what()}, got {value!r}"

    def value_reason(self, value, robot: dict | None = None) -> str | None:
        """Why ``value`` (of the right type) is out of this row's range, choices or size, or None.

        ``robot`` gives the size of an array; without it the size is not checked.
        """
        if self.type == "double_array":
            return self._array_reason(value, robot)
        if self.choices is not None and value not in self.choices:
            return f"unknown {self.name} {value!r} (known: {', '.join(self.choices)})"
        if self.type == "string" and not value and self.default != "":
            return f"expected {self._what()}, got {value!r}"
        if self.type in ("int", "double") and (not isinstance(value, Real) or not self._in_range(value)):
            return f"expected {self._what()}, got {value!r}"
        return None

    def reason(self, value, robot: dict | None = None) -> str | None:
        """:meth:`type_reason`, then :meth:`value_reason`."""
        return self.type_reason(value) or self.value_reason(value, robot)

    def item_reason(self, value) -> str | None:
        """Why one number (a scalar, or one element of an array) is out of range, or None."""
        if not isinstance(value, Real) or isinstance(value, bool) or not self._in_range(value):
            return f"expected {self._range_text() or 'a finite number'}, got {value!r}"
        return None

    def _in_range(self, value) -> bool:
        if isinstance(value, float) and not math.isfinite(value):
            return False
        return (self.min is None or value >= self.min) and (self.max is None or value <= self.max)

    def _array_reason(self, value, robot):
        n = None if robot is None else self.length(robot)
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            return f"expected an array of {n or 'some'} numbers, got {value!r}"
        if not all(isinstance(v, Real) and not isinstance(v, bool) and math.isfinite(v) for v in value):
            return "values must be finite numbers"
        if n is not None and len(value) != n:
            return f"expected {n} values ({SIZES[self.size][1]}), got {len(value)}"
        if not all(self._in_range(v) for v in value):
            return f"every value must be {self._range_text()} (got {[float(v) for v in value]})"
        return None

    def _range_text(self) -> str:
        if self.min is not None and self.max is not None:
            return f"in [{self.min}, {self.max}]"
        if self.min is not None:
            return f">= {self.min}"
        return "" if self.max is None else f"<= {self.max}"

    def _what(self) -> str:
        if self.type == "bool":
            return "true or false"
        if self.type == "string":
            return "a non-empty string"
        kind = "an integer" if self.type == "int" else "a double"
        text = " ".join(t for t in (kind, self._range_text()) if t)
        return text + (" (with a decimal point)" if self.type == "double" else "")

    def range_doc(self) -> str:
        """The range as the reference states it (``[1, 1000]``, ``>= 0.0``, ``pd | he1``)."""
        if self.choices is not None:
            return " | ".join(f"`{c}`" for c in self.choices)
        if self.range_doc_text:
            return self.range_doc_text
        text = self._range_text()
        return text.removeprefix("in ")

    def default_text(self) -> str:
        """The default as the reference states it."""
        if self.default_from is not None:
            return self.default_doc
        value = _yaml(self.default)
        return f"{value} ({SIZES[self.size][1]})" if self.size is not None else value


def _double_array_type_reason(value):
    """A ROS double array: a non-empty list of floats (ROS types an array by its items)."""
    if not isinstance(value, (list, tuple)) or not value:
        return f"expected a list of numbers, got {value!r}"
    if all(isinstance(v, float) for v in value):
        return None
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return (
            f"write every number with a decimal point (ROS reads {value!r} "
            "as integers or as a mixed list, not as doubles)"
        )
    return f"expected a list of numbers, got {value!r}"


def _yaml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value
    return repr(value)


class Table:
    """The parameter table of one node: its rows in declaration order, looked up by name.

    Parameters
    ----------
    node : str
        The node's name (``controller_node``).
    params : iterable of Param
    """

    def __init__(self, node: str, params):
        self.node = node
        self.params = tuple(params)
        self._by_name = {p.name: p for p in self.params}
        if len(self._by_name) != len(self.params):
            raise ValueError(f"{node}: a parameter is listed twice")

    def __iter__(self):
        return iter(self.params)

    def __contains__(self, name) -> bool:
        return name in self._by_name

    def __getitem__(self, name) -> Param:
        return self._by_name[name]

    def get(self, name) -> Param | None:
        return self._by_name.get(name)

    @property
    def names(self) -> tuple:
        return tuple(self._by_name)

    def declared(self):
        """The rows the node declares itself (every scope but ``rclpy``)."""
        return [p for p in self.params if p.scope != "rclpy"]

    def defaults(self, robot: dict) -> dict:
        """name → default on ``robot``, for every row the node declares."""
        return {p.name: p.default_for(robot) for p in self.declared()}


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def markdown(tables) -> str:
    """The parameter reference (``docs/parameters.md``) of ``tables``, one section per node."""
    lines = [
        "# Parameters",
        "",
        "Generated from the nodes' parameter tables (`<node>/parameters.py`) by",
        "`python -m rig.engines.parameter_reference`; do not edit by hand (a test compares).",
        "Runtime: settable while the node runs (`rig param set`); the others are read-only.",
        "Set by: `experiment` (an experiment file may set it), `run` (`rig run` sets it for each",
        "run from its options), `rclpy` (declared by rclpy on every node).",
    ]
    for table in tables:
        lines += [
            "",
            f"## {table.node}",
            "",
            "| name | type | default | range | runtime | units | set by | description |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for p in table:
            cells = (
                f"`{p.name}`",
                p.type,
                p.default_text(),
                p.range_doc(),
                "yes" if p.runtime else "no",
                p.units,
                p.scope,
                p.description,
            )
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


#: The rows every rig node has.
ROBOT = Param("robot", "string", "buap_3dof", "robot file: a name under config/robots/ or a path")
MODE = Param(
    "mode",
    "string",
    "realtime",
    "realtime (wall timers) or lockstep (simulated time, one step per command); `rig run` sets it from --mode",
    choices=("realtime", "lockstep"),
)
OBSERVERS = Param(
    "observers",
    "int",
    0,
    "lockstep: readers besides the graph's own (recorder, monitor) each output waits for",
    min=0,
    max=100,
    scope="run",
)
USE_SIM_TIME = Param(
    "use_sim_time",
    "bool",
    False,
    "the node's clock follows /clock (rclpy's own parameter)",
    runtime=True,
    scope="rclpy",
)
START_TYPE_DESCRIPTION_SERVICE = Param(
    "start_type_description_service",
    "bool",
    True,
    "offer the ~/get_type_description service (rclpy's own parameter)",
    scope="rclpy",
)
#: The rows every node table starts with, and those it ends with (rclpy's own).
COMMON_FIRST = (ROBOT, MODE, OBSERVERS)
COMMON_LAST = (USE_SIM_TIME, START_TYPE_DESCRIPTION_SERVICE)
