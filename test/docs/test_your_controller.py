"""docs/your_controller.md works as written: its python block is examples/my_law.py, and every
``sh`` block runs, in order, in a scratch folder holding the repository's examples/ and docs/
(a line ``! cmd`` must fail: a refused set, a law that cannot be imported). The ``sh live`` block
runs when ``rig run`` has ``--live`` (the live branch), else it is reported as skipped."""

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from rig.bags import open_bag
from rig.base import contract

from helpers import REPO, rig

pytestmark = pytest.mark.timeout(900)
DOC = REPO / "docs" / "your_controller.md"
FENCE = re.compile(r"^```(\w*)([^\n]*)\n(.*?)^```", re.M | re.S)
EXAMPLE_DOMAIN = "export ROS_DOMAIN_ID=42"


def blocks(lang: str) -> list:
    """(info, body) of every fenced block of ``lang`` in the tutorial, in order."""
    return [(info.strip(), body) for kind, info, body in FENCE.findall(DOC.read_text()) if kind == lang]


def script(body: str) -> str:
    """A block as bash runs it: ``! cmd`` (with its continuation lines) must exit non-zero."""
    out, lines = [], body.replace("\\\n", " ").splitlines()
    for line in lines:
        if line.startswith("! "):
            out.append(f"rc=0; {line[2:]} || rc=$?; test $rc -ne 0")
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def test_the_tutorial_law_is_the_example_file():
    (python,) = blocks("python")
    assert python[1] == (REPO / "examples" / "my_law.py").read_text()


def test_every_command_of_the_tutorial_runs(tmp_path, domain_id):
    for name in ("examples", "docs"):
        (tmp_path / name).symlink_to(REPO / name)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH")) if p)
    live = "--live" in rig("run", "--help").stdout
    sh = blocks("sh")
    assert any(EXAMPLE_DOMAIN in body for _, body in sh)
    ran = []
    for info, body in sh:
        if info == "live" and not live:
            print("skipped (no rig run --live here):", body.strip())
            continue
        text = script(body.replace(EXAMPLE_DOMAIN, f"export ROS_DOMAIN_ID={domain_id}"))
        argv = ["bash", "-euo", "pipefail", "-c", text]
        pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True}
        proc = subprocess.Popen(argv, cwd=tmp_path, env=env, start_new_session=True, **pipes)
        try:
            out, _ = proc.communicate(timeout=400)
        finally:
            _stop_group(proc)
        assert proc.returncode == 0, f"{body}\n---\n{out[-4000:]}"
        ran.append(body)
    assert len(ran) >= len(sh) - 1
    # The swap is in the run's bag: the status topic gives HE1, then the user law.
    status = contract.controller_topic(contract.CONTROLLER_STATUS)
    laws = [
        json.loads(m.data.data)["law"]
        for m in open_bag(tmp_path / "bags/tutorial_swap").messages([status], decode=True)
    ]
    assert laws[0] == "he1" and laws[-1] == "examples/my_law.py:FilteredPd", laws
    assert json.loads((tmp_path / "swap.json").read_text())["samples"] > 0


def _stop_group(proc):
    """No process the block started outlives it (a failed block may leave ``rig run &`` behind)."""
    for sig in (signal.SIGINT, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            continue
