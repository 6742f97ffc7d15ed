"""encoder_node: encoder counts in, estimated joint states (rad, rad/s) out.

Parameters (``encoder_node/parameters.py``, ``docs/parameters.md``): ``robot`` (read-only;
the counts per revolution and T come from its file), ``mode`` (realtime | lockstep).
Each counts message is one sample: it is converted and published at once. The estimate
is stamped with the node's clock in realtime, and with k·T (k = samples received) in
lockstep, so that a lockstep run's payloads are the same bytes every time.

Guard (rig/base/guard.py): a reading of the wrong length, outside int32, or whose change from
the last accepted one exceeds ``max_speed_rad_s`` × T (× the samples since, wrap-safe)
is dropped and counted; the estimator never sees it. Counts on /diagnostics (~1 Hz).
"""

import sys

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32MultiArray

from rig.base import cdr, contract
from rig.base.counter import rad_per_count
from rig.base.guard import Rejections, check_counts
from rig.base.timing import PeriodMeter
from rig.runtime.parameters import declare, run_mode
from rig.runtime.ros_main import Diagnostics, HoldUntilMatched, log_rejection, run_node

from .estimator import BackwardDifference
from .parameters import TABLE


class EncoderNode(Node):
    def __init__(self):
        super().__init__(contract.ESTIMATOR_NODE)
        robot, values = declare(self, TABLE)
        self.lockstep, observers, qos = run_mode(values)
        self.n = robot["n"]
        self.estimator = BackwardDifference(robot["counts_per_rev"], robot["sample_period_s"])
        self.estimator.warm()
        self.pub = self.create_publisher(JointState, contract.JOINT_STATES, qos)
        self.out = HoldUntilMatched(self, self.pub, 1 + observers) if self.lockstep else self.pub
        self.k = 0
        speed = values["max_speed_rad_s"]
        self.max_jump = speed * robot["sample_period_s"] / rad_per_count(robot["counts_per_rev"]) if speed > 0 else None
        self.previous, self.missed = None, 0
        self.rejections = Rejections()
        # Realtime: the period error of the counts callback, measured in the node (rig/base/timing.py).
        self.meter = None if self.lockstep else PeriodMeter(robot["sample_period_s"], "counts callback")
        self.diagnostics = Diagnostics(self, f"{contract.ESTIMATOR_NODE}: counts input", self._report, meter=self.meter)
        self.create_subscription(Int32MultiArray, contract.ENCODER_COUNTS, self._on_counts, qos)
        self.enc = cdr.JointStateEncoder(robot["joint_names"], (self.n, self.n, 0))  # rig/base/cdr.py

    def _on_counts(self, msg):
        if self.meter is not None:
            self.meter.tick()
        jump = self.max_jump if self.max_jump is None or not self.missed else self.max_jump * (1 + self.missed)
        counts, reason = check_counts(msg.data, self.n, self.previous, jump)
        if reason:
            self.missed += 1
            log_rejection(self, self.rejections, "counts", reason)
            return
        self.rejections.accept()
        self.previous, self.missed = counts, 0
        q, v = self.estimator.update(counts)
        if self.lockstep:
            t_ns = contract.sample_time_ns(self.k, self.estimator.period_s)
        else:
            t_ns = self.get_clock().now().nanoseconds
        self.k += 1
        self.out.publish(self.enc.encode(t_ns, q.tolist(), v.tolist()))

    def _report(self):
        r = self.rejections
        if r.total:
            return 1, f"{r.total} malformed counts dropped (last: {r.last_reason})", r.values()
        return 0, "ok", r.values()


def main(args=None):
    sys.exit(run_node(EncoderNode, args))


if __name__ == "__main__":
    main()
