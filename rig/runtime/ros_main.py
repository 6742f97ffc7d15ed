"""How every rig node process starts and stops (the ``main`` of each console script).

rclpy.init / spin / shutdown with the Jazzy traps handled: no ``with rclpy.init()``,
ExternalShutdownException on SIGINT/SIGTERM, the EventsExecutor driven by
``spin_once`` so that it notices the shutdown. A configuration error ends the process
with its one-line message and exit code 2, without a traceback.

SIGINT and SIGTERM are the rig's own (:class:`StopSignals`), not rclpy's: rclpy's handler
invalidates the context at once, and a timer or subscription callback the executor still
runs then fails to publish ("publisher's context is invalid": a FATAL line and a traceback
in every node's log after any stop, also after a peer's death). Here a signal while
spinning only ends the spin loop; the nodes are destroyed and rclpy shut down after it,
and the process logs one line. A signal while the nodes are still being built interrupts
the build (KeyboardInterrupt), as before.

Before spinning, every object built so far is moved out of the garbage collector's sight
(``gc.freeze``) and the young-generation threshold raised, so that a collection pass
(which walks every tracked object) does not land inside a 2.5 ms period; the nodes'
per-message garbage is acyclic and freed by reference counting.
"""

from __future__ import annotations

import gc
import signal
import sys
import time

from rig.base import contract, realtime
from rig.base.errors import ConfigError

#: gc.set_threshold for the spinning nodes (Python's default is (700, 10, 10)).
GC_THRESHOLD = (50_000, 20, 100)


def run_node(node_factory, args=None) -> int:
    """Create the node with ``node_factory()`` and spin it until shutdown; returns the exit code."""
    return run_nodes(lambda: [node_factory()], args)


def run_nodes(nodes_factory, args=None, realtime_request=None, realtime_log=None) -> int:
    """Create the nodes with ``nodes_factory()`` and spin them under one executor until shutdown.

    Once they are built (and their kernels warm), the process asks for real-time
    scheduling (:func:`go_realtime`): ``realtime_request`` (a rig.base.realtime.Request),
    or by default what the nodes' ``rt_priority`` / ``cpu_affinity_mask`` parameters say;
    ``realtime_log(level, line)`` says what came of it (default: the first node's logger).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    nodes = []
    try:
        try:
            nodes = nodes_factory()
        except (ConfigError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except Exception:
            # SIGINT/SIGTERM while the node was still being built (e.g. while the kernel
            # compiles on a first start from a fresh install): rclpy has shut the context
            # down, so the constructor's next rcl call failed. That is a clean stop.
            if not rclpy.ok():
                return 0
            raise
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        gc.collect()
        gc.freeze()
        gc.set_threshold(*GC_THRESHOLD)
        stop.spinning = True
        go_realtime(nodes, realtime_request, realtime_log)
        spin_until_shutdown(executor, stop=stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stop.spinning = True  # a second signal while the nodes are destroyed (a bag finished) is ignored
        if stop.received and nodes:
            print(f"[{nodes[0].get_name()}] {stop.received}: stopping", file=sys.stderr, flush=True)
        for node in nodes:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        stop.restore()
    return 0


class StopSignals:
    """SIGINT/SIGTERM handlers for a node process: while spinning, a signal only asks the
    spin loop to end (``received`` names it); before, it interrupts (KeyboardInterrupt)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.spinning = False
        self.received = ""
        self._previous = {sig: signal.signal(sig, self._on_signal) for sig in self.SIGNALS}

    def _on_signal(self, signum, _frame) -> None:
        self.received = signal.Signals(signum).name
        if not self.spinning:
            raise KeyboardInterrupt

    def restore(self) -> None:
        """Put the handlers that were there before back."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def realtime_request_of(nodes) -> realtime.Request:
    """The request of a process's nodes: the highest ``rt_priority`` of those in realtime mode, the first CPU mask."""
    requests = [
        realtime.request_of(
            {name: node.get_parameter(name).value for name in ("rt_priority", "cpu_affinity_mask")},
            node.get_parameter("mode").value == "realtime",
        )
        for node in nodes
        if node.has_parameter("rt_priority") and node.has_parameter("mode")
    ]
    return realtime.Request(
        max((r.priority for r in requests), default=0), next((r.cpus for r in requests if r.cpus), ())
    )


def go_realtime(nodes, request=None, log=None) -> None:
    """Ask the OS for ``request`` (default :func:`realtime_request_of` ``nodes``); log what is in force.

    A refusal is one WARN line naming what was refused (the process runs on as without
    it); what the OS then applies is one INFO line, and on /diagnostics (:class:`Diagnostics`).
    ``log(level, line)`` (level ``"WARN"`` or ``"INFO"``): where the lines go (default the
    first node's logger; the recorder keeps them out of /rosout, which it records).
    """
    request = realtime_request_of(nodes) if request is None else request
    if request.empty or not nodes:
        return
    log = log or _logger_of(nodes[0])
    reasons = realtime.apply(request)
    if reasons:
        log("WARN", realtime.refusal_line(reasons))
    s = realtime.in_force()
    log(
        "INFO",
        f"scheduling in force: {s.policy} {s.priority} ({s.threads_at_policy}/{s.threads} threads), "
        f"memory locked {s.memory_locked_kb} kB, CPUs {','.join(map(str, s.cpus))}",
    )


def _logger_of(node):
    """``log(level, line)`` through ``node``'s logger (one call site per severity: rclpy refuses
    two severities from one line)."""
    logger = node.get_logger()

    def log(level, line):
        if level == "WARN":
            logger.warning(line)
        else:
            logger.info(line)

    return log


def make_executor():
    """The executor every rig process spins: rclpy's EventsExecutor, else (an older rclpy) SingleThreadedExecutor."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:  # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    return EventsExecutor()


def spin_until_shutdown(executor, timeout_s: float = 0.1, stop: StopSignals | None = None) -> None:
    """Spin ``executor`` until rclpy shuts down or ``stop`` received a signal; SIGINT/SIGTERM end it quietly.

    ``spin_once`` with a timeout rather than ``spin``: the EventsExecutor notices the
    shutdown of the context (and Python runs a signal handler) only between two calls.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    try:
        while rclpy.ok() and not (stop is not None and stop.received):
            executor.spin_once(timeout_sec=timeout_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


class HoldUntilMatched:
    """Publish through ``publisher`` only once it has a matched subscription (lockstep).

    In lockstep every message is a step of the run: one published before its reader
    has matched would be lost and stall the graph (or be missing from the bag).
    ``publish`` holds the latest message until ``min_subscriptions`` readers are
    matched (the graph's own reader plus the declared observers), and a 10 ms wall
    timer of ``node`` retries. Once they have matched, every later message goes straight
    out (no matched-count query per sample: in lockstep the readers do not come and go).
    """

    def __init__(self, node, publisher, min_subscriptions: int = 1):
        self.publisher = publisher
        self.min_subscriptions = int(min_subscriptions)
        self.pending = None
        self.matched = False
        from rclpy.clock import Clock, ClockType

        # A wall timer: on sim time a node's timers only fire when /clock moves, which it
        # does not while this message is held.
        self._timer = node.create_timer(0.01, self._retry, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self, msg) -> None:
        if self.matched:
            self.publisher.publish(msg)
        elif self.pending is None and self._count_reached():
            self.publisher.publish(msg)
        else:
            self.pending = msg

    def _count_reached(self) -> bool:
        self.matched = self.publisher.get_subscription_count() >= self.min_subscriptions
        if self.matched:
            self._timer.cancel()
        return self.matched

    def _retry(self) -> None:
        if self.pending is not None and self._count_reached():
            msg, self.pending = self.pending, None
            self.publisher.publish(msg)


class WhenRead:
    """Publish through ``publisher`` only while a reader is matched.

    For a per-sample topic that the loop itself does not read (the controller's
    ``torque_raw``, the plant's /clock): with no reader a message costs one matched-count
    query instead of a write; a reader that matches later gets every message from then on.
    """

    def __init__(self, publisher):
        self.publisher = publisher

    def publish(self, msg) -> None:
        if self.publisher.get_subscription_count():
            self.publisher.publish(msg)


class Diagnostics:
    """Publish a node's health on ``contract.DIAGNOSTICS`` about once a second (wall clock).

    ``report()`` returns ``(level, message, values)``: level 0 OK, 1 WARN, 2 ERROR (as
    diagnostic_msgs/DiagnosticStatus), values a flat dict (stringified). A steady-clock
    timer, so it also runs in lockstep (where the node's clock is simulated and only moves
    with /clock); it touches no rig topic, so lockstep payloads stay the same bytes.
    """

    def __init__(self, node, name: str, report, period_s: float = 1.0, meter=None):
        """``meter``: a rig.base.timing.PeriodMeter whose values are added to every report."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType

        self.node, self.name, self.report, self.meter = node, name, report, meter
        self.pub = node.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        self._wall = Clock(clock_type=ClockType.SYSTEM_TIME)
        self.timer = node.create_timer(period_s, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        level, message, values = self.report()
        if self.meter is not None:
            values = {**values, **self.meter.values()}
        values = {**values, **realtime.in_force().values()}  # read back from the OS at each report
        msg = DiagnosticArray()
        msg.header.stamp = self._wall.now().to_msg()
        msg.status = [
            DiagnosticStatus(
                level=bytes([int(level)]),
                name=self.name,
                message=message,
                hardware_id=self.node.get_fully_qualified_name(),
                values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
            )
        ]
        self.pub.publish(msg)


def log_rejection(node, rejections, what: str, reason: str) -> None:
    """Count a rejected input and log it, throttled by ``rejections`` (rig.base.guard.Rejections)."""
    if rejections.reject(reason, time.monotonic()):
        n = rejections.take_unlogged()
        node.get_logger().warning(
            f"dropped {n} malformed {what} message(s) since the last report (last: {reason}); {rejections.total} in all"
        )
