"""The recorder as its own process, for a launcher: start it, wait until it records, read its status, stop it.

How a launcher runs it::

    proc = start_recorder_process(bag_dir, env=env)   # returns once it has subscribed
    ...                                                # start the nodes
    wait_recorder_ready(proc)                          # before enabling the plant's drives
    ...                                                # run the experiment
    stop_recorder_process(proc)                        # SIGINT, wait; the bag is complete

Nothing here imports rclpy: the recorder runs in the child (:mod:`rig.bags.recorder`)
and reports the publishers matched and messages received per topic in a JSON status file.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rig.bags.metadata import first_file_name
from rig.bags.recording import RecorderSettings
from rig.base import contract
from rig.base.processes import interrupt

__all__ = ["ESSENTIAL_TOPICS", "recorder_command", "recorder_status", "start_recorder_process",
           "stop_recorder_process", "wait_recorder_ready"]

#: The topics a run's analysis needs from the start (the launcher waits for them).
ESSENTIAL_TOPICS = (contract.TRUE_JOINT_STATES, contract.ENCODER_COUNTS, contract.JOINT_STATES,
                    contract.controller_topic(contract.CONTROLLER_TORQUE),
                    contract.controller_topic(contract.CONTROLLER_STATUS))


def recorder_command(output_dir, topics=None, all_topics=False, use_sim_time=False, python=None,
                     status_file=None, robot=None, start_topic=None, rt_priority=None) -> list[str]:
    """The command line that runs a quiet recorder as its own process (``python -m rig.bags.recorder JSON``).

    ``robot`` (a robot file's name): the bag gets the arm's ``/tf`` and ``/robot_description`` too.
    ``rt_priority``: its SCHED_FIFO priority when it records wall time (None: the recorder's
    default, rig.base.realtime.RECORDER_RT_PRIORITY; 0: none).
    """
    settings = RecorderSettings(str(output_dir), list(topics) if topics else None, all_topics, use_sim_time,
                                None if status_file is None else str(status_file), quiet=True, robot=robot,
                                start_topic=start_topic)
    if rt_priority is not None:
        settings.rt_priority = int(rt_priority)
    return [python or sys.executable, "-m", "rig.bags.recorder", settings.to_json()]


def start_recorder_process(output_dir, env=None, topics=None, all_topics=False, use_sim_time=False,
                           ready_timeout_s=15.0, status_file=None, robot=None, start_topic=None, rt_priority=None,
                           **popen_kwargs) -> subprocess.Popen:
    """Start ``python -m rig.bags.recorder`` (bag directory ``output_dir``) and return once it has subscribed.

    Ready means the bag's ``.mcap`` file exists (the recorder creates it right after its
    subscriptions). Raises RuntimeError if the process ends or is not ready in time.
    ``env`` is the environment of the child (e.g. with ``ROS_DOMAIN_ID``). The recorder
    reports the publishers matched on each topic in a JSON file (``status_file``, by
    default a temporary one), for :func:`wait_recorder_ready`; it is ``proc.status_file``.
    ``robot`` (a robot file's name): the bag also carries the arm's ``/tf`` and ``/robot_description``.
    ``start_topic``: :class:`rig.bags.recording.RecorderSettings`'s (the run starts at its first message).
    ``rt_priority``: as :func:`recorder_command`.
    """
    output_dir = Path(output_dir)
    if status_file is None:
        fd, status_file = tempfile.mkstemp(prefix="rig_recorder_", suffix=".json")
        os.close(fd)
        os.unlink(status_file)
    command = recorder_command(output_dir, topics, all_topics, use_sim_time, status_file=status_file,
                               robot=robot, start_topic=start_topic, rt_priority=rt_priority)
    proc = subprocess.Popen(command, env=env, **popen_kwargs)
    proc.status_file = Path(status_file)
    deadline = time.monotonic() + ready_timeout_s
    mcap = output_dir / first_file_name(output_dir)
    while not mcap.exists():
        if proc.poll() is not None:
            raise RuntimeError(f"recorder exited with code {proc.returncode} before it was ready")
        if time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            raise RuntimeError(f"recorder not ready after {ready_timeout_s} s")
        time.sleep(0.02)
    return proc


def recorder_status(proc_or_status_file, topics=ESSENTIAL_TOPICS) -> dict:
    """``{"matched": {topic: publishers}, "received": {topic: messages}}`` of the recorder, per topic."""
    path = Path(getattr(proc_or_status_file, "status_file", proc_or_status_file))
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        data = {}
    return {key: {t: int(data.get(key, {}).get(t, 0)) for t in topics} for key in ("matched", "received")}


def wait_recorder_ready(proc, topics=ESSENTIAL_TOPICS, received: bool = True, timeout_s: float = 30.0,
                        spin=None) -> None:
    """Wait until the recorder has matched a publisher on each of ``topics`` — and, with
    ``received`` (realtime), received a message on each.

    Call it once the graph's nodes run and **before** enabling the plant's drives:
    discovery between processes takes from ~0.1 s to a few seconds here, and a reader
    that has matched a writer is not yet a writer that has matched the reader. In
    realtime the braked plant, the estimator and the controller already publish, so a
    message received on every topic proves both directions. In lockstep nothing flows
    before the drives are enabled: use ``received=False`` and count the recorder among
    the plant's ``observers`` (its outputs then wait for the recorder's readers).
    ``spin(timeout_s)`` is called while waiting (e.g. the launcher's executor).
    Raises RuntimeError naming the topics still missing.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        st = recorder_status(proc, topics)
        missing = [t for t in topics if st["matched"][t] == 0 or (received and st["received"][t] == 0)]
        if not missing:
            return
        if proc.poll() is not None:
            raise RuntimeError(f"recorder exited with code {proc.returncode}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"the recorder has no {'message' if received else 'publisher'} on "
                               f"{', '.join(missing)} after {timeout_s:g} s")
        if spin is not None:
            spin(0.02)
        else:
            time.sleep(0.02)


def stop_recorder_process(proc: subprocess.Popen, timeout_s: float = 15.0) -> int:
    """SIGINT the recorder and wait for it to finish the bag; SIGKILL after ``timeout_s``.

    Returns its exit code (0 when the bag was finished; after a SIGKILL the bag needs
    ``rig recover``).
    """
    interrupt(proc, timeout_s)
    status_file = getattr(proc, "status_file", None)
    if status_file is not None:
        for f in (Path(status_file), Path(str(status_file) + ".tmp")):
            f.unlink(missing_ok=True)
    return proc.returncode

