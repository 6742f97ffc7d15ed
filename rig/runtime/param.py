"""Parameters of a running node, over its services: what ``ros2 param`` uses.

:class:`ParamClient` gets and sets the parameters of one remote node through a local
rclpy node (``rig param``, the graph monitor and the tests use it). Values go over the
wire as rcl_interfaces/ParameterValue: :func:`to_parameter_value` shapes a Python value
like the parameter it replaces (integers widened to doubles when the parameter holds
doubles), :func:`from_parameter_value` reads one back. :func:`exchange` is the one
get / set conversation (a generator of service calls), which ParamClient drives by
blocking calls and ``rig run``'s relay (rig/runtime/param_relay.py) from its executor's
thread without blocking. rclpy is imported when used.
"""

from __future__ import annotations


def _node_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def to_parameter_value(value, like=None):
    """A Python value (from YAML) as rcl_interfaces/ParameterValue, shaped like ``like`` if given."""
    from rcl_interfaces.msg import ParameterType, ParameterValue

    pv = ParameterValue()
    want = like.type if like is not None else None
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int) and want != ParameterType.PARAMETER_DOUBLE:
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, (int, float)):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, float(value)
    elif isinstance(value, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, list) and value and all(isinstance(v, bool) for v in value):
        pv.type, pv.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, value
    elif (
        isinstance(value, list)
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        and want != ParameterType.PARAMETER_DOUBLE_ARRAY
        and value
    ):
        pv.type, pv.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, value
    elif isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(v) for v in value]
    elif isinstance(value, list) and all(isinstance(v, str) for v in value):
        pv.type, pv.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, value
    else:
        raise ValueError(f"cannot send {value!r} as a parameter value")
    return pv


def from_parameter_value(pv):
    """rcl_interfaces/ParameterValue → a plain Python value (None when unset)."""
    from rclpy.parameter import parameter_value_to_python

    value = parameter_value_to_python(pv)
    return list(value) if hasattr(value, "tolist") or isinstance(value, (tuple, list)) else value


def exchange(client, action: str, name: str, value=None):
    """The service calls of one get or set, as a generator: it yields (service client, request)
    and is sent each response; it returns ``{"value": …}`` (get), ``{"ok", "reason", "target"}``
    (set) or ``{"error": reason}``. A set first gets the parameter, to shape the value like it."""
    from rcl_interfaces.msg import Parameter, ParameterType
    from rcl_interfaces.srv import GetParameters, SetParameters

    values = (yield client.get_service, GetParameters.Request(names=[name])).values
    known = bool(values) and values[0].type != ParameterType.PARAMETER_NOT_SET
    if action == "get":
        if not known:
            return {"error": f"node {client.target} has no parameter {name!r}"}
        return {"value": from_parameter_value(values[0])}
    try:
        pv = to_parameter_value(value, values[0] if known else None)
    except ValueError as exc:
        return {"error": str(exc)}
    request = SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
    result = (yield client.set_service, request).results[0]
    return {"ok": result.successful, "reason": result.reason, "target": client.target}


class ParamClient:
    """Parameter services of one remote node, through a local rclpy node."""

    def __init__(self, node, target: str, timeout_s: float = 5.0, executor=None):
        from rcl_interfaces.srv import GetParameters, SetParameters

        self.node, self.target, self.timeout_s = node, _node_name(target), timeout_s
        self.executor = executor  # the one the node is spun by, if any (a node has one executor)
        self.get_service = node.create_client(GetParameters, f"{self.target}/get_parameters")
        self.set_service = node.create_client(SetParameters, f"{self.target}/set_parameters")

    def _call(self, client, request):
        import rclpy

        if not client.wait_for_service(timeout_sec=self.timeout_s):
            raise TimeoutError(f"node {self.target} not found (no {client.srv_name} within {self.timeout_s:g} s)")
        future = client.call_async(request)
        if self.executor is not None:
            self.executor.spin_until_future_complete(future, timeout_sec=self.timeout_s)
        else:
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=self.timeout_s)
        if not future.done():
            raise TimeoutError(f"node {self.target} did not answer within {self.timeout_s:g} s")
        return future.result()

    def _run(self, action: str, name: str, value=None) -> dict:
        steps = exchange(self, action, name, value)
        try:
            step = next(steps)
            while True:
                step = steps.send(self._call(*step))
        except StopIteration as done:
            return done.value

    def get(self, name: str):
        answer = self._run("get", name)
        if "error" in answer:
            raise KeyError(answer["error"])
        return answer["value"]

    def set(self, name: str, value):
        """Set one parameter; returns (successful, reason). ValueError for a value it cannot send."""
        answer = self._run("set", name, value)
        if "error" in answer:
            raise ValueError(answer["error"])
        return answer["ok"], answer["reason"]
