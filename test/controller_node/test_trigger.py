"""controller_node/trigger.py: the trigger timer uses each state at most once, the freshest first."""

from controller_node.parameters import TABLE
from controller_node.trigger import TRIGGERS, FreshState, mode_reason


def test_the_default_trigger_is_sample_and_timer_is_refused_in_lockstep():
    assert TABLE["trigger"].default == "sample" and TABLE["trigger"].choices == TRIGGERS
    assert mode_reason("sample", lockstep=True) is None and mode_reason("timer", lockstep=False) is None
    assert "realtime" in mode_reason("timer", lockstep=True)


def test_a_tick_takes_the_freshest_state_once():
    f = FreshState()
    assert f.take() is None  # nothing yet
    f.put("q1", "qd1")
    assert f.take() == ("q1", "qd1")
    assert f.take() is None  # never the same state twice
    f.put("q2", "qd2")
    f.put("q3", "qd3")  # q2 is replaced before any tick: unused
    assert f.take() == ("q3", "qd3")
    assert f.values() == {
        "trigger_ticks": 4,
        "trigger_commands": 2,
        "trigger_ticks_without_new_state": 2,
        "trigger_states_unused": 1,
    }
