"""A local relay for ``rig param``: the run's own node answers, no new DDS participant joins.

Why: a fresh ``rig param`` process is a new DDS participant. Before it can call a
service it discovers the whole graph (every participant, every endpoint), which takes
0.8–7 s on a loaded machine, and every node of the graph does the matching discovery
work on its executor thread — at 400 Hz that stalled the loop long enough to trip the
plant's watchdog (issue 14; ``bench/swaps.py``). ``ros2 param`` has the same cost, and
the ros2 daemon (a long-lived process that already knows the graph, reached over a local
XML-RPC socket) is ros2cli's answer to it. ``rig run`` does the same: for the life of
the run, :class:`Relay` is one more participant, started with the run (its discovery
happens before the drives are enabled, once), that serves parameter requests over a Unix
socket, :func:`socket_path` of the domain id: one JSON line in, one out.

The relay's thread owns everything rclpy of it: its own context, node and executor, and
one :class:`rig.runtime.param.ParamClient` per node of the graph (service clients
discovered once, not per call), so a request is two plain service calls of a few ms.
:func:`request` (the client, ``rig param``) is pure Python: no rclpy import, no
discovery; it returns None when no run serves the domain, and ``rig param`` then goes
over DDS as before.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
import threading
from pathlib import Path

#: How long a relay request may take before ``rig param`` reports it [s] (the node's own timeout applies inside).
CONNECT_TIMEOUT_S = 0.5
#: How often the relay's thread looks whether it is to stop [s].
POLL_S = 0.2


def socket_path(domain_id: int) -> Path:
    """The relay socket of ROS domain ``domain_id`` on this machine (one per user)."""
    return Path(tempfile.gettempdir()) / f"rig_param_{os.getuid()}_{int(domain_id)}.sock"


def request(domain_id: int, message: dict, timeout_s: float):
    """Send one request to the run serving ``domain_id``; its answer (a dict), or None when none serves it."""
    path = socket_path(domain_id)
    if not path.exists():
        return None
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(CONNECT_TIMEOUT_S)
        try:
            s.connect(str(path))
        except OSError:
            return None  # a stale socket of a run that ended without removing it
        s.settimeout(4 * timeout_s + CONNECT_TIMEOUT_S)  # a set: get + set, each wait and call
        s.sendall(json.dumps(message).encode() + b"\n")
        data = b""
        while not data.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    return json.loads(data) if data else None


class Relay:
    """Serve ``{"action": "get"|"set", "node", "name"[, "value"]}`` for ``nodes`` on ``domain_id``.

    A context manager: the thread, its participant and the socket live until exit. The
    environment (ROS_DOMAIN_ID, localhost-only discovery) must be set before it starts.
    """

    def __init__(self, domain_id: int, nodes, timeout_s: float = 5.0):
        self.path, self.nodes, self.timeout_s = socket_path(domain_id), tuple(nodes), timeout_s
        self.clients = {}
        self._server = self._thread = None
        self._stop = threading.Event()

    def __enter__(self):
        if self.path.exists():
            if request_alive(self.path):
                return self  # another run serves this domain: leave it be
            self.path.unlink(missing_ok=True)
        self._server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._server.bind(str(self.path))
        self._server.listen(8)
        self._server.settimeout(POLL_S)
        self._thread = threading.Thread(target=self._run, name="rig-param-relay", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=self.timeout_s + 2 * POLL_S)
        if self._server is not None:
            self._server.close()
            self.path.unlink(missing_ok=True)
            self._server = None

    def _run(self):
        """The relay's thread: its rclpy context and node, then the socket's requests, one by one."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from rig.runtime.param import ParamClient

        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node("rig_param_relay", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            for name in self.nodes:
                self.clients["/" + name.lstrip("/")] = ParamClient(node, name, self.timeout_s, executor)
            self._serve()
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=context)

    def _serve(self):
        while not self._stop.is_set():
            try:
                conn, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with conn:
                conn.settimeout(self.timeout_s)
                try:
                    answer = self.answer(json.loads(conn.makefile("rb").readline()))
                except (ValueError, OSError) as exc:
                    answer = {"error": f"bad request: {exc}"}
                try:
                    conn.sendall(json.dumps(answer).encode() + b"\n")
                except OSError:
                    pass

    def answer(self, req: dict) -> dict:
        """The answer to one request (on the relay's thread; the tests call it with fake clients)."""
        client = self.clients.get("/" + str(req.get("node", "")).lstrip("/"))
        if client is None:
            return {"fallback": True}
        try:
            if req.get("action") == "get":
                return {"value": client.get(req["name"])}
            ok, reason = client.set(req["name"], req.get("value"))
            return {"ok": ok, "reason": reason, "target": client.target}
        except (TimeoutError, KeyError, ValueError) as exc:
            return {"error": exc.args[0] if exc.args else str(exc)}


def request_alive(path: Path) -> bool:
    """Whether a relay answers on ``path``."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(CONNECT_TIMEOUT_S)
        try:
            s.connect(str(path))
        except OSError:
            return False
    return True
