"""Robot files (``config/robots/<name>.yaml``): the one place for a rig's facts.

Joint names, actuator torque limits, encoder resolutions, joint travel, the nominal
gravity the controller compensates and the plant's physical parameters. Every node
reads the same file; this module validates it and names the file and key of any
problem. It imports nothing of the project and no ROS package.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import NamedTuple

import yaml

from rig.base.errors import ConfigError


class ModelFacts(NamedTuple):
    """What a robot model is, whatever its file says: joints and gravity coefficients."""

    joints: int
    gravity_terms: int


#: The robot models, each a closed form of docs/model.md (§1: the 3-DOF arm, §3: the 2-DOF robot).
MODELS = {"buap_3dof": ModelFacts(joints=3, gravity_terms=2), "sanchez_2dof": ModelFacts(joints=2, gravity_terms=1)}
ROBOTS = tuple(MODELS)


def read_yaml(path):
    """A YAML file's content; an unreadable or malformed file is a one-line :class:`ConfigError`."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(path, "-", f"cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(path, "-", f"not valid YAML: {str(exc).splitlines()[0]}") from None


def share_dir() -> Path:
    """The package's data folder (``config/``, ``description/``).

    Found, in order, through the ament index (a colcon or ``pip install .`` install with
    ``AMENT_PREFIX_PATH`` set), under ``sys.prefix/share/dd_rig``, or in the source tree.
    """
    for prefix in [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]:
        share = Path(prefix) / "share" / "dd_rig"
        if (share / "config" / "robots").is_dir():
            return share
    return Path(__file__).resolve().parents[2]


def config_dir() -> Path:
    return share_dir() / "config"


def robot_file(name: str) -> Path:
    """Path of the robot file of ``name`` (one of :data:`ROBOTS`)."""
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r} (known: {', '.join(ROBOTS)})")
    return config_dir() / "robots" / f"{name}.yaml"


def _floats(path, key, value, n=None, positive=False, nonnegative=False):
    if not isinstance(value, (list, tuple)) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        raise ConfigError(path, key, f"expected a list of numbers, got {value!r}")
    if n is not None and len(value) != n:
        raise ConfigError(path, key, f"expected {n} values (one per joint), got {len(value)}")
    out = [float(v) for v in value]
    if not all(math.isfinite(v) for v in out):
        raise ConfigError(path, key, "values must be finite")
    if positive and not all(v > 0 for v in out):
        raise ConfigError(path, key, f"values must be > 0, got {out}")
    if nonnegative and not all(v >= 0 for v in out):
        raise ConfigError(path, key, f"values must be >= 0, got {out}")
    return out


def _get(path, data, dotted):
    node = data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(path, dotted, "missing")
        node = node[part]
    return node


def load_robot(name_or_path) -> dict:
    """Load and validate a robot file; returns a dict with every list as floats.

    Parameters
    ----------
    name_or_path : str or Path
        A robot name (``buap_3dof``, ``sanchez_2dof``) or the path of a robot file.

    Raises
    ------
    ConfigError
        Naming the file, the key and the problem.
    """
    path = Path(name_or_path) if str(name_or_path).endswith((".yaml", ".yml")) else robot_file(str(name_or_path))
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(path, "-", "expected a mapping at the top level")
    model = _model(path, data)
    n = len(_joint_names(path, data, model))
    out = {
        "path": str(path),
        "name": data.get("name", model),
        "model": model,
        "n": n,
        "sample_period_s": _sample_period(path, data),
        "joint_names": list(_get(path, data, "joints.names")),
        **_joints(path, data, n),
        "physical": _get(path, data, "physical"),
        "friction": friction_section(path, data, n),
    }
    out["nominal_gravity_nm"] = _nominal_gravity(path, data, model, out["physical"])
    return out


def _model(path, data) -> str:
    model = _get(path, data, "model")
    if model not in ROBOTS:
        raise ConfigError(path, "model", f"unknown model {model!r} (known: {', '.join(ROBOTS)})")
    return model


def _joint_names(path, data, model) -> list:
    names = _get(path, data, "joints.names")
    if not isinstance(names, list) or not all(isinstance(s, str) for s in names) or len(set(names)) != len(names):
        raise ConfigError(path, "joints.names", "expected a list of distinct joint names")
    if len(names) != MODELS[model].joints:
        raise ConfigError(path, "joints.names", f"model {model} has {MODELS[model].joints} joints, got {len(names)}")
    return names


def _sample_period(path, data) -> float:
    period = _get(path, data, "sample_period_s")
    if not isinstance(period, (int, float)) or not 0 < period < 1:
        raise ConfigError(path, "sample_period_s", f"expected a period in (0, 1) s, got {period!r}")
    return float(period)


def _joints(path, data, n) -> dict:
    """The per-joint facts: torque limits [N·m], encoder counts per revolution, travel [deg]."""

    def floats(key, **kw):
        return _floats(path, f"joints.{key}", _get(path, data, f"joints.{key}"), n, **kw)

    out = {
        "torque_limit_nm": floats("torque_limit_nm", positive=True),
        "counts_per_rev": floats("counts_per_rev", positive=True),
        "position_min_deg": floats("position_min_deg"),
        "position_max_deg": floats("position_max_deg"),
    }
    if not all(float(c).is_integer() for c in out["counts_per_rev"]):
        raise ConfigError(path, "joints.counts_per_rev", "counts per revolution must be integers")
    out["counts_per_rev"] = [int(c) for c in out["counts_per_rev"]]
    if any(lo >= hi for lo, hi in zip(out["position_min_deg"], out["position_max_deg"])):
        raise ConfigError(path, "joints.position_min_deg", "each minimum must be below its maximum")
    return out


def friction_section(path, data, n) -> dict:
    """``data``'s ``friction`` section, checked: viscous [N·m·s/rad], Coulomb and static [N·m]
    friction and the Stribeck velocity [rad/s], n values each (a robot file's, or a calibration
    file's, which has the same schema). A problem is a :class:`ConfigError` naming ``path`` and the key."""
    fr = {
        key: _floats(path, f"friction.{key}", _get(path, data, f"friction.{key}"), n, nonnegative=True)
        for key in ("viscous_nms_per_rad", "coulomb_nm", "static_nm", "stribeck_velocity_rad_per_s")
    }
    if any(s < c for s, c in zip(fr["static_nm"], fr["coulomb_nm"])):
        raise ConfigError(path, "friction.static_nm", "static friction must be >= Coulomb friction")
    if not all(v > 0 for v in fr["stribeck_velocity_rad_per_s"]):
        raise ConfigError(path, "friction.stribeck_velocity_rad_per_s", "values must be > 0")
    return fr


def _nominal_gravity(path, data, model, physical) -> list:
    """The gravity coefficients the controller compensates [N·m] (implied by ``physical`` if absent)."""
    try:
        from_physical = _implied_gravity(model, physical)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(path, "physical", f"incomplete or malformed ({exc})") from None
    if "nominal_gravity_nm" in data:
        return _floats(path, "nominal_gravity_nm", data["nominal_gravity_nm"], MODELS[model].gravity_terms)
    if model == "buap_3dof":
        raise ConfigError(path, "nominal_gravity_nm", "missing")
    return from_physical


def _implied_gravity(model: str, ph: dict) -> list:
    """Gravity coefficients [N·m] the physical parameters imply, for files that leave them out.

    The one place of the equation: the 2-DOF robot's c = g0 m2 lc2 sin β (docs/model.md §3);
    the plant's dynamics take it as the loaded robot's ``nominal_gravity_nm``. The 3-DOF arm's
    file must state [a, b] (its lc2, lc3 are derived from them): its keys are only checked here.
    """
    if model == "sanchez_2dof":
        g0, m2, lc2, beta = (float(ph[k]) for k in ("g0_m_per_s2", "m2_kg", "lc2_m", "beta_deg"))
        return [g0 * m2 * lc2 * math.sin(math.radians(beta))]
    for key in ("g0_m_per_s2", "l2_m", "l3_m", "m2_kg", "m3_kg", "I1_kgm2"):
        float(ph[key])
    for key in ("I2_kgm2", "I3_kgm2"):
        if len(ph[key]) != 3:
            raise ValueError(f"{key} needs 3 values")
    return []
