"""How regular a node's 400 Hz beat is, measured inside the node. Pure Python.

:class:`PeriodMeter` takes the steady clock (``time.perf_counter_ns``) at the start of each
call of a periodic callback — the plant's timer, the estimator's counts callback, the
controller's state callback — and keeps, for the period error e = |Δt − T|:

* a cumulative histogram over :data:`EDGES_US` (bin i holds EDGES[i−1] ≤ e < EDGES[i]; the
  last bin e ≥ 10 ms), so that a reader who takes two snapshots gets the exact histogram
  of the window between them (``rig bench`` does);
* the count of periods longer than 2T (a missed beat), and the largest e since the last
  report and since the start.

The node reports :meth:`values` on /diagnostics (rig.runtime.ros_main.Diagnostics) about once a
second. :func:`window` turns two reports into p50/p99 bounds and the fractions.
"""

from __future__ import annotations

import bisect
import time

#: Upper edges of the period-error bins [µs]; one more bin for ≥ the last edge.
EDGES_US = (10, 25, 50, 100, 150, 250, 500, 1000, 2500, 5000, 10000)


class PeriodMeter:
    """Period error of a callback that should run every ``period_s`` seconds."""

    def __init__(self, period_s: float, what: str):
        self.period_ns = round(period_s * 1e9)
        self.what = what
        self.last_ns = None
        self.hist = [0] * (len(EDGES_US) + 1)
        self.periods = 0
        self.late = 0
        self.max_us = 0.0
        self.max_since_report_us = 0.0

    def tick(self, now_ns: int | None = None) -> None:
        """Call at the start of every callback."""
        now = time.perf_counter_ns() if now_ns is None else now_ns
        last, self.last_ns = self.last_ns, now
        if last is None:
            return
        dt = now - last
        err_us = abs(dt - self.period_ns) / 1000.0
        self.hist[bisect.bisect_right(EDGES_US, err_us)] += 1
        self.periods += 1
        if dt > 2 * self.period_ns:
            self.late += 1
        if err_us > self.max_us:
            self.max_us = err_us
        if err_us > self.max_since_report_us:
            self.max_since_report_us = err_us

    def values(self) -> dict:
        """The report (strings for diagnostic_msgs/KeyValue); resets the since-report maximum."""
        out = {
            "beat": self.what,
            "periods": str(self.periods),
            "late_periods": str(self.late),
            "period_error_edges_us": ",".join(str(e) for e in EDGES_US),
            "period_error_hist": ",".join(str(c) for c in self.hist),
            "period_error_max_us": f"{self.max_us:.1f}",
            "period_error_max_since_report_us": f"{self.max_since_report_us:.1f}",
        }
        self.max_since_report_us = 0.0
        return out


def window(first: dict, last: dict, maxima_us=()) -> dict:
    """Statistics of the periods between two reports of one meter.

    Parameters
    ----------
    first, last : dict
        Two :meth:`PeriodMeter.values` reports, ``first`` taken earlier.
    maxima_us : iterable of float
        The ``period_error_max_since_report_us`` of the reports received in the window.

    Returns
    -------
    dict
        periods, late_periods, p50/p99 as upper bin edges [µs] (``None`` past the last
        edge: e ≥ 10 ms), the fraction within 250 µs, the largest error reported [µs], and
        the window's histogram.
    """
    h0 = [int(v) for v in first["period_error_hist"].split(",")]
    h1 = [int(v) for v in last["period_error_hist"].split(",")]
    hist = [b - a for a, b in zip(h0, h1)]
    n = sum(hist)
    out = {
        "periods": n,
        "late_periods": int(last["late_periods"]) - int(first["late_periods"]),
        "histogram": dict(zip([f"<{e}" for e in EDGES_US] + [f">={EDGES_US[-1]}"], hist)),
    }
    for q, key in ((0.5, "period_error_p50_us_at_most"), (0.99, "period_error_p99_us_at_most")):
        out[key] = _quantile_edge(hist, n, q)
    within = sum(hist[: EDGES_US.index(250) + 1])
    out["fraction_within_250_us"] = within / n if n else None
    m = [float(v) for v in maxima_us]
    out["period_error_max_us"] = max(m) if m else None
    return out


def _quantile_edge(hist, n, q):
    if not n:
        return None
    need, acc = q * n, 0
    for i, c in enumerate(hist):
        acc += c
        if acc >= need:
            return float(EDGES_US[i]) if i < len(EDGES_US) else None
    return None
