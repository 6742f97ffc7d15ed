"""A run's numbers and figures: from a bag (``rig analyze``, ``rig compare``) or from the batch engine.

=================  ==================================================================
module             concern
=================  ==================================================================
``metrics``        every index, once (L², steady error, settling, …; docs/model.md §2.4)
``run``            a run's time series and settings history, read from its bag
``summary``        the indices of a loaded run, over its window and each segment
``anomalies``      watchdog trips, dropped commands, extra command writers
``report``         the report, the Table-VI-style comparison and the CSV
``plots``          the figures (matplotlib, imported when they are drawn)
=================  ==================================================================
"""

from rig.analysis import metrics
from rig.analysis.metrics import RULES, l2_deg, steady_error_deg
from rig.analysis.plots import write_plots
from rig.analysis.report import compare, format_compare, format_report, write_csv
from rig.analysis.run import Run, load_run, match_estimates
from rig.analysis.summary import analyze, analyze_run, window_indices
from rig.base.errors import AnalysisError

__all__ = [
    "RULES",
    "AnalysisError",
    "Run",
    "analyze",
    "analyze_run",
    "compare",
    "format_compare",
    "format_report",
    "l2_deg",
    "load_run",
    "match_estimates",
    "metrics",
    "steady_error_deg",
    "window_indices",
    "write_csv",
    "write_plots",
]
