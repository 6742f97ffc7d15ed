"""``rig reproduce --via-graph`` (rig/studies/reproduce.py) hands every run to the lockstep graph
of ROS processes; its rows equal the batch engine's."""

import json

from rig.studies import reproduce


def test_via_graph_rows_equal_the_batch_rows():
    """--via-graph hands every run to the lockstep graph (ROS processes: run under the flock; 4.25 s:
    the L² 4-5 s window needs samples past 4 s);
    the engines agree bit for bit, so the rows are equal, influences and calibration on."""
    kw = {"influences": reproduce.DEFAULT_INFLUENCES, "calibration": "auto", "duration_s": 4.25, "seed": 5}
    graph_rows, kept, _ = reproduce.reproduce(["sanchez"], 1, via_graph=True, **kw)
    batch_rows, _, _ = reproduce.reproduce(["sanchez"], 1, via_graph=False, **kw)
    assert all(r.extra.get("engine") == "lockstep-graph" for rs in kept.values() for r in rs)
    assert json.dumps(graph_rows) == json.dumps(batch_rows)
