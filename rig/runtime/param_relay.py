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
of the graph, created once the graph is connected (their service clients are discovered
once, before the run, not per call); its socket thread queues each request and a timer
on the node (the run's executor thread) makes the service calls and hands back the
answers. :func:`request` (the client, ``rig param``) is
pure Python: no rclpy import, no discovery; it returns None when no run serves the
domain, and ``rig param`` then goes over DDS as before.
"""

from __future__ import annotations

import json
import os
import queue
import socket
import tempfile
import threading
import time
from pathlib import Path

from rig.runtime.param import exchange

#: How long a relay request may take before ``rig param`` reports it [s] (the node's own timeout applies inside).
CONNECT_TIMEOUT_S = 0.5
#: Period of the relay's timer on the run's node, which starts and completes the service calls [s].
PUMP_PERIOD_S = 0.005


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
        self.node, self.nodes = node, tuple(nodes)
        self.path = socket_path(domain_id)
        self.timeout_s = timeout_s
        self.clients = {}
        self._ready = threading.Event()
        self._server = self._thread = None

    def connect(self) -> None:
        """Create the parameter clients and the relay's timer, from the thread that spins the
        node, once the graph is connected (every rclpy call of the relay runs on that thread:
        its timer starts each request's service calls and picks up their responses, so no
        call blocks the executor and none comes from another thread). A request that comes
        before waits for this."""
        from rclpy.clock import Clock, ClockType

        from rig.runtime.param import ParamClient

        for name in self.nodes:
            self.clients["/" + name.lstrip("/")] = ParamClient(self.node, name, self.timeout_s)
        self._jobs, self._active = queue.SimpleQueue(), []
        self.node.create_timer(PUMP_PERIOD_S, self._pump, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._ready.set()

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
        if not self._ready.wait(self.timeout_s):
            return {"error": f"the run's graph is not connected yet (waited {self.timeout_s:g} s)"}
        client = self.clients.get("/" + str(req.get("node", "")).lstrip("/"))
        if client is None:
            return {"fallback": True}
        if req.get("action") not in ("get", "set") or not isinstance(req.get("name"), str):
            return {"error": f"bad request {req!r}"}
        job = _Job(client, exchange(client, req["action"], req["name"], req.get("value")), self.timeout_s)
        self._jobs.put(job)
        if not job.done.wait(self.timeout_s + 1.0):
            return {"error": f"node {client.target} did not answer within {self.timeout_s:g} s"}
        return job.answer

    def _pump(self) -> None:
        """The relay's timer (the node's executor thread): advance every request by what is ready."""
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                break
            job.advance(None)
            self._active.append(job)
        for job in list(self._active):
            job.poll()
            if job.done.is_set():
                self._active.remove(job)


class _Job:
    """One request: its :func:`rig.runtime.param.exchange`, the call in flight, the answer."""

    def __init__(self, client, steps, timeout_s: float):
        self.client, self.steps, self.deadline = client, steps, time.monotonic() + timeout_s
        self.step = self.future = self.answer = None
        self.done = threading.Event()

    def finish(self, answer: dict) -> None:
        self.answer = answer
        self.done.set()

    def advance(self, response) -> None:
        """Send ``response`` (None to start) and keep the next call to make."""
        try:
            self.step = next(self.steps) if response is None else self.steps.send(response)
        except StopIteration as stop:
            self.finish(stop.value)
        self.future = None

    def poll(self) -> None:
        if self.done.is_set():
            return
        service, request = self.step
        if self.future is None:
            if service.service_is_ready():
                self.future = service.call_async(request)
            elif time.monotonic() > self.deadline:
                self.finish({"error": f"node {self.client.target} not found (no {service.srv_name})"})
        elif self.future.done():
            self.advance(self.future.result())
        elif time.monotonic() > self.deadline:
            self.finish({"error": f"node {self.client.target} did not answer in time"})


def request_alive(path: Path) -> bool:
    """Whether a relay answers on ``path``."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(CONNECT_TIMEOUT_S)
        try:
            s.connect(str(path))
        except OSError:
            return False
    return True
