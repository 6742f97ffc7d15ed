"""The live server: a running graph's topics over the Foxglove WebSocket protocol (``rig live``, ``rig run --live``).

One rclpy node (``rig_live``) with **raw** subscriptions — the topics the recorder takes
(:func:`rig.bags.recording.default_topics`, every controller's private topics, found by
graph discovery) and ``/diagnostics`` — hands each message's CDR bytes, as DDS delivered
them, to a ``foxglove-sdk`` WebSocket server (``foxglove.websocket.v1``) on a channel with
``message_encoding: cdr`` and the type's ``ros2msg`` schema
(:func:`rig.bags.typesys.message_definition`, what a bag's schema holds): nothing is
deserialised on the way. Beside them, the arm in 3D (:class:`rig.bags.tf.ArmFrames`):
``/tf`` derived from each ``/sim/joint_states``, and the URDF on ``/robot_description``,
sent again to every client that subscribes to it (WebSocket channels do not latch).

It serves on localhost only (default port 8765, as foxglove_bridge) and advertises no
capability: a client can watch, never publish, call services or set parameters. It runs
in its own process (:func:`start_live_process`; like the recorder), so the 400 Hz loop
shares nothing with it but the DDS fan-out. ``docs/foxglove_layout.json`` is a layout
for it. As its own process: ``python -m rig.engines.live_server SETTINGS_JSON``
(:mod:`rig.engines.live_server`: the node, rclpy and foxglove-sdk).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from dataclasses import asdict, dataclass

from rig.bags.recording import default_topics
from rig.base import contract
from rig.base.processes import interrupt

__all__ = ["DEFAULT_PORT", "LiveSettings", "start_live_process", "stop_live_process"]

#: foxglove_bridge's default port.
DEFAULT_PORT = 8765
NODE_NAME = "rig_live"
#: Subscription depth (as the rig's writers, in lockstep: a slow client never stalls the graph).
LIVE_DEPTH = contract.LOCKSTEP_QOS_DEPTH
#: The URDF goes out again this often [s of wall time] (and to each client that subscribes to it).
DESCRIPTION_PERIOD_S = 1.0


@dataclass
class LiveSettings:
    """How the live server runs.

    Attributes
    ----------
    port : int
        TCP port on ``host`` (0: any free one).
    host : str
        Address to bind (localhost: the server is for this machine).
    robot : str or None
        Robot file (name or path) for ``/tf`` and ``/robot_description``; None: neither.
    use_sim_time : bool
        Log times from ``/clock`` (lockstep runs).
    discovery_period_s : float
        Wall-time period [s] of graph discovery (new controllers' topics).
    max_rate_hz : float
        At most this many messages per second forwarded per topic (0: every message): the
        400 Hz topics go out decimated, whole messages at their own log times (a plot needs
        ≈ 50 Hz; the WebSocket sends are most of the server's work).
    nice : int
        The server process's nice value increment (it yields the cores to the loop).
    """

    port: int = DEFAULT_PORT
    host: str = "127.0.0.1"
    robot: str | None = "buap_3dof"
    use_sim_time: bool = False
    discovery_period_s: float = 0.5
    max_rate_hz: float = 50.0
    nice: int = 10

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> LiveSettings:
        return cls(**json.loads(text))


def wanted_topics() -> dict[str, str]:
    """The topics served from the start (name → type): the recorder's and ``/diagnostics``."""
    return {**default_topics(), contract.DIAGNOSTICS: contract.DIAGNOSTICS_TYPE}


def start_live_process(settings: LiveSettings, env=None, ready_timeout_s: float = 30.0, **popen_kwargs):
    """Start ``python -m rig.engines.live`` and return once its port accepts connections.

    Raises RuntimeError if the process ends first (e.g. the port is taken) or is not ready in time.
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "rig.engines.live_server", settings.to_json()], env=env, **popen_kwargs
    )
    deadline = time.monotonic() + ready_timeout_s
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"the live server exited with code {proc.returncode} (is port {settings.port} taken?)")
        try:
            with socket.create_connection((settings.host, settings.port), timeout=0.2):
                return proc
        except OSError:
            pass
        if time.monotonic() > deadline:
            stop_live_process(proc)
            raise RuntimeError(
                f"the live server is not listening on {settings.host}:{settings.port} after {ready_timeout_s:g} s"
            )
        time.sleep(0.05)


def stop_live_process(proc, timeout_s: float = 10.0) -> int:
    """SIGINT the live server, wait; SIGKILL after ``timeout_s``. Returns its exit code."""
    return interrupt(proc, timeout_s)
