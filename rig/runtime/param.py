"""Parameters of a running node, over its services: what ``ros2 param`` uses.

:class:`ParamClient` gets and sets the parameters of one remote node through a local
rclpy node (``rig param``, the graph monitor and the tests use it). Values go over the
wire as rcl_interfaces/ParameterValue: :func:`to_parameter_value` shapes a Python value
like the parameter it replaces (integers widened to doubles when the parameter holds
doubles), :func:`from_parameter_value` reads one back. rclpy is imported when used.
"""

from __future__ import annotations

import time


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


class ParamClient:
    """Parameter services of one remote node, through a local rclpy node."""

    def __init__(self, node, target: str, timeout_s: float = 5.0, executor=None, spun_elsewhere: bool = False):
        from rcl_interfaces.srv import GetParameters, SetParameters

        self.node, self.target, self.timeout_s = node, _node_name(target), timeout_s
        self.executor = executor  # the one the node is spun by, if any (a node has one executor)
        # spun_elsewhere: another thread spins the node (rig.runtime.param_relay): wait on the future only.
        self.spun_elsewhere = spun_elsewhere
        self._get = node.create_client(GetParameters, f"{self.target}/get_parameters")
        self._set = node.create_client(SetParameters, f"{self.target}/set_parameters")

    def _call(self, client, request):
        import rclpy

        if not client.wait_for_service(timeout_sec=self.timeout_s):
            raise TimeoutError(f"node {self.target} not found (no {client.srv_name} within {self.timeout_s:g} s)")
        future = client.call_async(request)
        if self.spun_elsewhere:
            deadline = time.monotonic() + self.timeout_s
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.002)
        elif self.executor is not None:
            self.executor.spin_until_future_complete(future, timeout_sec=self.timeout_s)
        else:
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=self.timeout_s)
        if not future.done():
            raise TimeoutError(f"node {self.target} did not answer within {self.timeout_s:g} s")
        return future.result()

    def get_raw(self, name: str):
        from rcl_interfaces.msg import ParameterType
        from rcl_interfaces.srv import GetParameters

        values = self._call(self._get, GetParameters.Request(names=[name])).values
        if not values or values[0].type == ParameterType.PARAMETER_NOT_SET:
            raise KeyError(f"node {self.target} has no parameter {name!r}")
        return values[0]

    def get(self, name: str):
        return from_parameter_value(self.get_raw(name))

    def set(self, name: str, value):
        """Set one parameter; returns (successful, reason)."""
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters

        try:
            like = self.get_raw(name)
        except KeyError:
            like = None
        request = SetParameters.Request(parameters=[Parameter(name=name, value=to_parameter_value(value, like))])
        result = self._call(self._set, request).results[0]
        return result.successful, result.reason
