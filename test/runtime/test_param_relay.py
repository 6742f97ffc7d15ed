"""rig param's relay (rig/runtime/param_relay.py): one JSON line each way over a Unix socket,
the service calls made by the relay's pump (the run's executor thread in rig run; a thread here)."""

import os
import queue
import subprocess
import sys
import threading

from rcl_interfaces.msg import ParameterType, SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParameters

from rig.runtime import param_relay
from rig.runtime.param import to_parameter_value

from helpers import REPO, rig


class Done:
    def __init__(self, result):
        self._result = result

    def done(self):
        return True

    def result(self):
        return self._result


class FakeService:
    """A node's get/set_parameters service: law is a string parameter that refuses 'xx'."""

    srv_name = "/controller_node/x"

    def __init__(self, values):
        self.values = values

    def service_is_ready(self):
        return True

    def call_async(self, request):
        if isinstance(request, GetParameters.Request):
            out = GetParameters.Response()
            for name in request.names:
                pv = to_parameter_value(self.values[name]) if name in self.values else None
                if pv is None:
                    pv = to_parameter_value("x")
                    pv.type = ParameterType.PARAMETER_NOT_SET
                out.values.append(pv)
            return Done(out)
        p = request.parameters[0]
        ok = p.value.string_value != "xx"
        if ok:
            self.values[p.name] = p.value.string_value
        reason = "" if ok else "law: unknown law 'xx'"
        return Done(SetParameters.Response(results=[SetParametersResult(successful=ok, reason=reason)]))


class FakeClient:
    target = "/controller_node"

    def __init__(self):
        self.values = {"law": "he1"}
        self.get_service = self.set_service = FakeService(self.values)


class Pumped(param_relay.Relay):
    """A relay whose pump a thread runs (rig run's executor runs it through a timer)."""

    def __init__(self, domain):
        super().__init__(None, domain, (), timeout_s=1.0)
        self.clients = {"/controller_node": FakeClient()}
        self._jobs, self._active = queue.SimpleQueue(), []
        self._ready.set()
        self._stop = threading.Event()
        self._pumper = threading.Thread(target=self._pump_loop, daemon=True)

    def _pump_loop(self):
        while not self._stop.wait(0.005):
            self._pump()

    def __enter__(self):
        self._pumper.start()
        return super().__enter__()

    def __exit__(self, *exc):
        self._stop.set()
        super().__exit__(*exc)


def ask(domain, **req):
    return param_relay.request(domain, req, 1.0)


def test_no_run_serves_the_domain_so_the_client_says_none():
    assert param_relay.request(98765, {"action": "get"}, 1.0) is None


def test_get_set_refuse_and_unknown_node_through_the_socket():
    with Pumped(98764) as r:
        assert ask(98764, action="get", node="controller_node", name="law") == {"value": "he1"}
        ok = ask(98764, action="set", node="/controller_node", name="law", value="pd")
        assert ok["ok"] and r.clients["/controller_node"].values["law"] == "pd"
        refused = ask(98764, action="set", node="controller_node", name="law", value="xx")
        assert not refused["ok"] and "unknown law" in refused["reason"]
        assert "no parameter" in ask(98764, action="get", node="controller_node", name="x")["error"]
        assert ask(98764, action="get", node="other", name="law") == {"fallback": True}
    assert not param_relay.socket_path(98764).exists()


def test_rig_param_answers_through_the_relay_without_rclpy():
    with Pumped(98763):
        env = {**os.environ, "ROS_DOMAIN_ID": "98763"}
        got = rig("param", "get", "controller_node", "law", env=env, timeout_s=30)
        assert (got.returncode, got.stdout.strip()) == (0, "he1")
        refused = rig("param", "set", "controller_node", "law", "xx", env=env, timeout_s=30)
        assert refused.returncode == 1 and "refused law: law: unknown law 'xx'" in refused.stderr


def test_a_stale_socket_is_replaced():
    path = param_relay.socket_path(98762)
    path.write_text("")
    assert param_relay.request(98762, {"action": "get"}, 1.0) is None
    with Pumped(98762):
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
