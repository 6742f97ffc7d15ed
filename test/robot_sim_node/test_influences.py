"""The stochastic influences' names and ranges live in the plant's parameter table alone:
robot_sim_node.influences checks against its rows and the sweep takes its names from it."""

from __future__ import annotations

import dataclasses
import math

import pytest

from rig.studies.sweep import parameters as sweep_parameters
from robot_sim_node import influences
from robot_sim_node import parameters as plant_parameters

TABLE = plant_parameters.TABLE


def _sizes(name, value) -> dict:
    return {n: (value if n == name else 0.0) for n in influences.NAMES}


@pytest.mark.parametrize("name", plant_parameters.INFLUENCES)
def test_check_accepts_exactly_the_tables_range(name):
    row = TABLE[name]
    inside = [row.min, row.max if row.max is not None else 1e6]
    outside = [row.min - 1e-9, math.nan, math.inf] + ([row.max + 1e-9] if row.max is not None else [])
    for v in inside:
        assert influences.check(**_sizes(name, v)) is None, v
    for v in outside:
        reason = influences.check(**_sizes(name, v))
        assert reason is not None and name in reason, v


def test_check_reads_the_table(monkeypatch):
    name = plant_parameters.INFLUENCES[0]
    row = TABLE[name]
    assert influences.check(**_sizes(name, row.max)) is None
    narrowed = dataclasses.replace(row, max=row.max / 2)
    monkeypatch.setitem(TABLE._by_name, name, narrowed)
    assert influences.check(**_sizes(name, row.max)) is not None


def test_the_influences_and_the_sweeps_plant_parameters_are_rows_of_the_plant_table():
    assert influences.NAMES == plant_parameters.INFLUENCES
    assert sweep_parameters.INFLUENCE_PARAMETERS == plant_parameters.INFLUENCES
    assert set(sweep_parameters.PLANT_PARAMETERS) <= set(TABLE.names)
    assert set(plant_parameters.INFLUENCES) < set(sweep_parameters.PLANT_PARAMETERS)
