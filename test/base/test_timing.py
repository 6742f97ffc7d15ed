"""rig/base/timing.py: the nodes' period meter and the window statistics taken from two reports."""

from rig.base.timing import EDGES_US, PeriodMeter, window

from helpers import BUAP

T_S = BUAP["sample_period_s"]
T_NS = round(T_S * 1e9)
T_US = round(T_S * 1e6)


def test_meter_bins_counts_late_periods_and_maxima():
    m = PeriodMeter(T_S, "timer")
    t = 0
    m.tick(t)
    for error_us in (0, 10, -100, 500, 2600, 0):
        dt_us = T_US + error_us
        t += dt_us * 1000
        m.tick(t)
    v = m.values()
    hist = [int(x) for x in v["period_error_hist"].split(",")]
    assert sum(hist) == 6 == int(v["periods"])
    assert hist[0] == 2  # 0 µs twice: < 10
    assert hist[EDGES_US.index(25)] == 1  # 10 µs: 10 ≤ e < 25
    assert hist[EDGES_US.index(150)] == 1  # 100 µs: 100 ≤ e < 150
    assert hist[EDGES_US.index(1000)] == 1  # 500 µs
    assert hist[EDGES_US.index(5000)] == 1  # 2600 µs
    assert v["late_periods"] == str(int(T_US + 2600 > 2 * T_US))  # a period over 2T is late
    assert float(v["period_error_max_us"]) == 2600.0
    assert float(m.values()["period_error_max_since_report_us"]) == 0.0  # reset by the report


def test_window_is_the_difference_of_two_reports():
    m = PeriodMeter(T_S, "timer")
    t = 0
    m.tick(t)
    for _ in range(50):  # before the window: bad periods
        t += 7_000_000
        m.tick(t)
    first = m.values()
    for i in range(1000):  # the window: 990 good, 10 at 300 µs
        t += T_NS + (300_000 if i % 100 == 0 else 20_000)
        m.tick(t)
    last = m.values()
    w = window(first, last, [last["period_error_max_since_report_us"]])
    assert w["periods"] == 1000 and w["late_periods"] == 0
    assert w["period_error_p50_us_at_most"] == 25.0  # 20 µs lies in [10, 25)
    assert w["period_error_p99_us_at_most"] == 25.0  # 99 % are 20 µs
    assert w["fraction_within_250_us"] == 0.99
    assert w["period_error_max_us"] == 300.0
    assert sum(w["histogram"].values()) == 1000
