"""The recorder's real-time request (rig/bags/recording.py, recorder_process.py): below the nodes, none in lockstep."""

import json

from rig.bags.recorder_process import recorder_command
from rig.bags.recording import RecorderSettings
from rig.base import realtime


def test_the_recorder_asks_below_the_nodes_and_nothing_when_it_records_simulated_time():
    assert RecorderSettings("b").realtime_request() == realtime.Request(realtime.RECORDER_RT_PRIORITY)
    assert RecorderSettings("b", use_sim_time=True).realtime_request().empty


def test_the_launcher_passes_the_priority_to_the_recorder_process(tmp_path):
    def settings(cmd):
        return RecorderSettings.from_json(cmd[-1])

    assert settings(recorder_command(tmp_path / "b")).rt_priority == realtime.RECORDER_RT_PRIORITY
    assert settings(recorder_command(tmp_path / "b", rt_priority=0)).realtime_request().empty
    assert json.loads(recorder_command(tmp_path / "b", rt_priority=7)[-1])["rt_priority"] == 7
