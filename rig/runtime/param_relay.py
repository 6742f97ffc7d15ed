"""A local relay for ``rig param``: the run's own node answers, no new DDS participant joins.

Why: a fresh ``rig param`` process is a new DDS participant. Before it can call a
service it discovers the whole graph (every participant, every endpoint), which takes
0.8–7 s on a loaded machine, and every node of the graph does the matching discovery
work on its executor thread — at 400 Hz that stalled the loop long enough to trip the
plant's watchdog (issue 14; ``bench/swaps.py``). ``ros2 param`` has the same cost, and
the ros2 daemon (a long-lived process that already knows the graph, reached over a local
XML-RPC socket) is ros2cli's answer to it. ``rig run`` already holds a node that knows
its graph (the monitor), so it serves parameter requests over a Unix socket,
:func:`socket_path` of the domain id: one JSON line in, one out.

:class:`Relay` (the server) keeps one :class:`rig.runtime.param.ParamClient` per node
of the graph, created when the relay starts (their service clients are discovered once,
before the run, not per call), and answers each request from its own thread while the
run's thread spins the node's executor. :func:`request` (the client, ``rig param``) is
pure Python: no rclpy import, no discovery; it returns None when no run serves the
domain, and ``rig param`` then goes over DDS as before.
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
        s.settimeout(timeout_s + CONNECT_TIMEOUT_S)
        s.sendall(json.dumps(message).encode() + b"\n")
        data = b""
        while not data.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    return json.loads(data) if data else None


class Relay:
    """Serve ``{"action": "get"|"set", "node", "name"[, "value"]}`` for ``nodes`` through ``node``.

    ``node`` must be spun by another thread for the whole life of the relay (``rig run``'s
    monitor is). A context manager: the socket is removed on exit.
    """

    def __init__(self, node, domain_id: int, nodes, timeout_s: float = 5.0):
        from rig.runtime.param import ParamClient

        self.path = socket_path(domain_id)
        self.timeout_s = timeout_s
        self.clients = {
            "/" + name.lstrip("/"): ParamClient(node, name, timeout_s, spun_elsewhere=True) for name in nodes
        }
        self._server = self._thread = None

    def __enter__(self):
        if self.path.exists():
            if request_alive(self.path):
                return self  # another run serves this domain: leave it be
            self.path.unlink(missing_ok=True)
        self._server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._server.bind(str(self.path))
        self._server.listen(8)
        self._thread = threading.Thread(target=self._serve, name="rig-param-relay", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        if self._server is not None:
            self._server.close()
            self.path.unlink(missing_ok=True)
            self._server = None

    def _serve(self):
        while self._server is not None:
            try:
                conn, _ = self._server.accept()
            except OSError:
                return
            with conn:
                try:
                    line = conn.makefile("rb").readline()
                    answer = self.answer(json.loads(line))
                except (ValueError, OSError) as exc:
                    answer = {"error": f"bad request: {exc}"}
                try:
                    conn.sendall(json.dumps(answer).encode() + b"\n")
                except OSError:
                    pass

    def answer(self, req: dict) -> dict:
        """The answer to one request (also what the tests call directly)."""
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
