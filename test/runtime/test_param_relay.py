"""rig param's relay (rig/runtime/param_relay.py): one JSON line each way over a Unix socket."""

import os

from rig.runtime import param_relay

from helpers import rig


class FakeClient:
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


def relay(domain):
    r = param_relay.Relay.__new__(param_relay.Relay)
    r.path, r.timeout_s, r._server, r._thread = param_relay.socket_path(domain), 1.0, None, None
    r.clients = {"/controller_node": FakeClient()}
    return r


def test_no_run_serves_the_domain_so_the_client_says_none():
    assert param_relay.request(98765, {"action": "get"}, 1.0) is None


def test_get_set_refuse_and_unknown_node_through_the_socket():
    with relay(98764) as r:
        assert param_relay.request(98764, {"action": "get", "node": "controller_node", "name": "law"}, 1.0) == {
            "value": "he1"
        }
        ok = param_relay.request(98764, {"action": "set", "node": "/controller_node", "name": "law", "value": "pd"}, 1)
        assert ok["ok"] and r.clients["/controller_node"].values["law"] == "pd"
        refused = param_relay.request(
            98764, {"action": "set", "node": "controller_node", "name": "law", "value": "xx"}, 1
        )
        assert not refused["ok"] and "unknown law" in refused["reason"]
        assert (
            "no parameter"
            in param_relay.request(98764, {"action": "get", "node": "controller_node", "name": "x"}, 1)["error"]
        )
        assert param_relay.request(98764, {"action": "get", "node": "other", "name": "law"}, 1) == {"fallback": True}
    assert not param_relay.socket_path(98764).exists()


def test_rig_param_answers_through_the_relay_without_rclpy():
    with relay(98763):
        env = {**os.environ, "ROS_DOMAIN_ID": "98763"}
        got = rig("param", "get", "controller_node", "law", env=env, timeout_s=30)
        assert (got.returncode, got.stdout.strip()) == (0, "he1")
        refused = rig("param", "set", "controller_node", "law", "xx", env=env, timeout_s=30)
        assert refused.returncode == 1 and "refused law: law: unknown law 'xx'" in refused.stderr


def test_a_stale_socket_is_replaced():
    path = param_relay.socket_path(98762)
    path.write_text("")
    assert param_relay.request(98762, {"action": "get"}, 1.0) is None
    with relay(98762):
        assert param_relay.request(98762, {"action": "get", "node": "controller_node", "name": "law"}, 1)["value"]
    assert not path.exists()
