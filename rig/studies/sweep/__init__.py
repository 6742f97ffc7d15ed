"""``rig sweep SPEC.yaml``: gain sweeps and Monte Carlo studies on the batch engine.

A spec (YAML, :func:`load_spec`; ``docs/sweeps.md`` documents every key) names the
experiment file(s), the target(s), the law(s), the duration, the plant calibration, the
stochastic influences and their seeds, and the parameters to vary — a full grid, or
``count`` random points drawn with a seeded generator. The sweep expands into runs
(:func:`expand`):

    cases (experiment × target × law)  ×  points (the baseline, then the varied values)  ×  seeds

Every run goes through one function, :func:`rig.studies.sweep.run.run_one` (a run dict → a
table row; the engine call itself is :func:`rig.studies.sweep.run.result_of`), and runs are
handed to workers in chunks through :func:`rig.studies.sweep.run.run_chunk`, so a faster
engine is swapped in at one place. The workers are any ``concurrent.futures.Executor``
(:mod:`rig.studies.sweep.pool`): a process pool, a Dask cluster through
``Client.get_executor()``, or this process. One loop drives them all
(:mod:`rig.studies.sweep.execute`).

Results go to ``OUT/results.parquet`` (:mod:`rig.studies.sweep.table`), one row per run:
its identity (``run_key``), the varied values, L² 0–5 s and 4–5 s, steady errors, peak
torques, saturation fractions and a ``status`` (``ok``, ``diverged``, ``nan``, ``error``).
Rows are flushed to ``OUT/parts/`` as they arrive, so an interrupted sweep loses nothing
finished; ``resume`` skips every run whose ``run_key`` is already in the output.

Modules, one concern each: ``checks`` (value checks), ``parameters`` (what may vary; the
nodes' parameters), ``spec`` (the schema and its loader), ``expand``, ``run`` (one run →
one row), ``table`` (storage), ``pool`` (executors), ``progress``, ``execute`` (the loop),
``pareto`` (statistics, best, front), ``report`` (the printout), ``plots``, ``bags``. The
command line is :mod:`rig.cli.sweep`.
"""

from rig.studies.sweep.bags import save_bags
from rig.studies.sweep.execute import Outcome, sweep
from rig.studies.sweep.expand import expand, points
from rig.studies.sweep.parameters import Parameter, gain_parameters, node_parameter
from rig.studies.sweep.pareto import best, dominates, group_label, pareto, point_stats
from rig.studies.sweep.plots import write_plots
from rig.studies.sweep.report import report
from rig.studies.sweep.run import INDEX_COLUMNS, STATUSES, measure
from rig.studies.sweep.spec import KEYS, Spec, load_spec
from rig.studies.sweep.table import RESULTS, TIMING_COLUMNS, columns, read_table, write_csv

__all__ = [
    "INDEX_COLUMNS",
    "KEYS",
    "RESULTS",
    "STATUSES",
    "TIMING_COLUMNS",
    "Outcome",
    "Parameter",
    "Spec",
    "best",
    "columns",
    "dominates",
    "expand",
    "gain_parameters",
    "group_label",
    "load_spec",
    "measure",
    "node_parameter",
    "pareto",
    "point_stats",
    "points",
    "read_table",
    "report",
    "save_bags",
    "sweep",
    "write_csv",
    "write_plots",
]
