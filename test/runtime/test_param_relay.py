"""rig param's relay (rig/runtime/param_relay.py): one JSON line each way over a Unix socket."""

import os
import subprocess
import sys

from rig.runtime import param_relay

from helpers import REPO, rig


class FakeClient:
    """A node's parameters as ParamClient sees them: law is a string that refuses 'xx'."""

    target = "/controller_node"

    def __init__(self):
        self.values = {"law": "he1"}

    def get(self, name):
        if name not in self.values:
            raise KeyError(f"node /controller_node has no parameter {name!r}")
        return self.values[name]

    def set(self, name, value):
        if value == "xx":
            return False, "law: unknown law 'xx'"
        self.values[name] = value
        return True, ""


class Fake(param_relay.Relay):
    """A relay whose thread serves fake clients (rig run's has its own rclpy node)."""

    def __init__(self, domain):
        super().__init__(domain, (), timeout_s=1.0)

    def _run(self):
        self.clients = {"/controller_node": FakeClient()}
        self._serve()


def ask(domain, **req):
    return param_relay.request(domain, req, 1.0)


def test_no_run_serves_the_domain_so_the_client_says_none():
    assert param_relay.request(98765, {"action": "get"}, 1.0) is None


def test_get_set_refuse_and_unknown_node_through_the_socket():
    with Fake(98764) as r:
        assert ask(98764, action="get", node="controller_node", name="law") == {"value": "he1"}
        ok = ask(98764, action="set", node="/controller_node", name="law", value="pd")
        assert ok["ok"] and r.clients["/controller_node"].values["law"] == "pd"
        refused = ask(98764, action="set", node="controller_node", name="law", value="xx")
        assert not refused["ok"] and "unknown law" in refused["reason"]
        assert "no parameter" in ask(98764, action="get", node="controller_node", name="x")["error"]
        assert ask(98764, action="get", node="other", name="law") == {"fallback": True}
    assert not param_relay.socket_path(98764).exists()


def test_rig_param_answers_through_the_relay_without_rclpy():
    with Fake(98763):
        env = {**os.environ, "ROS_DOMAIN_ID": "98763"}
        got = rig("param", "get", "controller_node", "law", env=env, timeout_s=30)
        assert (got.returncode, got.stdout.strip()) == (0, "he1")
        refused = rig("param", "set", "controller_node", "law", "xx", env=env, timeout_s=30)
        assert refused.returncode == 1 and "refused law: law: unknown law 'xx'" in refused.stderr


def test_a_stale_socket_is_replaced():
    path = param_relay.socket_path(98762)
    path.write_text("")
    assert param_relay.request(98762, {"action": "get"}, 1.0) is None
    with Fake(98762):
        assert ask(98762, action="get", node="controller_node", name="law")["value"] == "he1"
    assert not path.exists()


def test_rig_param_imports_neither_numba_nor_rclpy_before_it_needs_them():
    code = (
        "import sys\n"
        "from rig.cli import main\n"
        "try:\n    main(['param', '--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('numba', 'rclpy', 'rig.engines.launcher') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert done.stdout.strip().splitlines()[-1] == "[]", done.stdout + done.stderr
