"""rig/runtime/ros_main.py: a process asks for what its nodes' rt parameters say, and a refusal is one WARN line."""

from rig.base import realtime
from rig.runtime import ros_main


class FakeParameter:
    def __init__(self, value):
        self.value = value


class FakeLogger:
    def __init__(self):
        self.warnings, self.infos = [], []

    def warning(self, text):
        self.warnings.append(text)

    def info(self, text):
        self.infos.append(text)


class FakeNode:
    """What go_realtime reads of a node: its parameters and its logger."""

    def __init__(self, **params):
        self.params = params
        self.logger = FakeLogger()

    def has_parameter(self, name):
        return name in self.params

    def get_parameter(self, name):
        return FakeParameter(self.params[name])

    def get_logger(self):
        return self.logger


def test_the_request_of_a_process_is_that_of_its_realtime_nodes():
    nodes = [
        FakeNode(mode="realtime", rt_priority=30, cpu_affinity_mask=0),
        FakeNode(mode="realtime", rt_priority=50, cpu_affinity_mask=1),
        FakeNode(mode="lockstep", rt_priority=90, cpu_affinity_mask=2),  # lockstep asks for nothing
        FakeNode(),  # a node without the rows
    ]
    assert ros_main.realtime_request_of(nodes) == realtime.Request(50, (0,))
    assert ros_main.realtime_request_of(nodes[2:]).empty


def test_a_refusal_is_exactly_one_warn_line_and_the_process_runs_on(monkeypatch):
    reasons = ["mlockall (Cannot allocate memory)", "SCHED_FIFO priority 50 (Operation not permitted)"]
    asked = []
    monkeypatch.setattr(realtime, "apply", lambda request: asked.append(request) or list(reasons))
    node = FakeNode(mode="realtime", rt_priority=50, cpu_affinity_mask=0)
    ros_main.go_realtime([node])  # returns: nothing raised
    assert asked == [realtime.Request(50)]
    assert node.logger.warnings == [realtime.refusal_line(reasons)]
    assert all(r in node.logger.warnings[0] for r in reasons)
    assert len(node.logger.infos) == 1 and "scheduling in force: SCHED_OTHER" in node.logger.infos[0]


def test_no_request_no_call_no_line(monkeypatch):
    monkeypatch.setattr(realtime, "apply", lambda request: (_ for _ in ()).throw(AssertionError("asked")))
    node = FakeNode(mode="realtime", rt_priority=0, cpu_affinity_mask=0)
    ros_main.go_realtime([node])
    assert node.logger.warnings == [] and node.logger.infos == []
