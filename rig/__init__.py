"""dd_rig's tools: the topic contract, robot files, and the ``rig`` command.

Kept light on purpose: importing ``rig`` imports neither rclpy nor numpy, so the pure
cores may use :mod:`rig.base.contract` and :mod:`rig.base.robots`.
"""
