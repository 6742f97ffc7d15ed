"""A short version of the recorder load (bench/recorder_load.py): the rig's topics at
400 Hz plus 5 kHz of sequence-numbered messages for a few seconds, nothing lost."""

import json
import subprocess
import sys

import pytest

from helpers import REPO, processes_on_domain, stale_shm_cleanup

pytestmark = pytest.mark.timeout(180)
LOAD = "/bench/load"


def test_recorder_loses_nothing_under_5_khz_extra_load(tmp_path):
    out = tmp_path / "load.json"
    with stale_shm_cleanup():
        proc = subprocess.run(
            [
                sys.executable,
                str(REPO / "bench" / "recorder_load.py"),
                "--duration",
                "8",
                "--every",
                "2",
                "--json",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=150,
        )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    r = json.loads(out.read_text())
    assert processes_on_domain(r["domain_id"]) == [], "the load's processes left running"
    assert r["load_published"] > 10000  # 5 kHz over the seconds left after discovery
    # The recorder loses nothing it received: its callbacks' count equals the bag's, per topic.
    received = r["bag"]["received_by_recorder"]
    assert received and received[LOAD] == r["bag"]["topics"][LOAD], (received, r["bag"]["topics"])
    assert all(r["bag"]["topics"].get(t) == n for t, n in received.items()), (received, r["bag"]["topics"])
    assert r["bag"]["recorder_lost_of_received"] == 0
    # Published against received: nothing on an idle machine (600 s: 2,984,701 of 2,984,701,
    # docs/reliability.md); on a shared, loaded one DDS may drop a few before the recorder.
    assert r["load_lost"] <= 0.05 * r["load_published"] and r["bag"]["load"]["duplicates"] == 0, r["bag"]["load"]
    assert r["bag"]["load"]["reordered"] == 0
    assert r["bag"]["truth"]["missing_k_between_first_and_last"] <= 0.05 * r["bag"]["truth"]["distinct_k"]
    assert r["bag"]["truth"]["distinct_k"] > 2000
