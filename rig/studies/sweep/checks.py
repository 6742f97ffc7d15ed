"""The value checks a spec's keys share: a number in a range, a list.

Each raises :class:`rig.base.errors.ConfigError` naming the spec file and the key, and
returns the value in its parsed form.
"""

from __future__ import annotations

import math

from rig.base.errors import ConfigError


def number(path, key, v, lo=None, hi=None, integer=False, positive=False):
    """``v`` as a float (an int with ``integer``), checked finite and in ``[lo, hi]`` (or > 0).

    Parameters
    ----------
    path, key : str
        The spec file and the key, for the error.
    v : object
        The value as read from YAML (``bool`` is refused: YAML's ``true`` is not 1).
    lo, hi : float, optional
        Inclusive bounds; None: unbounded on that side.
    """
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if ok and integer:
        ok = float(v).is_integer()
    if not ok:
        raise ConfigError(path, key, f"expected {'an integer' if integer else 'a finite number'}, got {v!r}")
    if positive and not v > 0:
        raise ConfigError(path, key, f"must be > 0, got {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ConfigError(path, key, f"must lie in [{lo}, {hi}], got {v!r}")
    return int(v) if integer else float(v)


def listed(path, key, v, nonempty=True) -> list:
    """``v``, checked to be a list (non-empty unless told)."""
    if not isinstance(v, list) or (nonempty and not v):
        raise ConfigError(path, key, f"expected a {'non-empty ' if nonempty else ''}list, got {v!r}")
    return v


def one_or_list(path, key, v, single: type) -> list:
    """A single value of type ``single`` (``str``, ``int``) as a one-element list; a list checked non-empty."""
    if isinstance(v, single) and not isinstance(v, bool):
        return [v]
    return listed(path, key, v)


def unique(path, key, values, what) -> None:
    """Refuse a list that names a value twice: ``"{what} is named twice: [...]"`` (``what``: "a law")."""
    if len(set(values)) != len(values):
        raise ConfigError(path, key, f"{what} is named twice: {values}")
