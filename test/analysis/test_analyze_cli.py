"""``rig analyze``, ``rig compare`` and ``rig info`` (rig/cli/analyze.py, rig/cli/bag.py) on the
synthetic bags of test/analysis/test_analysis.py, whose indices are known."""

from __future__ import annotations

import argparse
import json

import pytest
from test_analysis import DURATION, NAMES, QD, STATUS, closed_l2, sampled_l2, status, write_synthetic

from rig.bags import BagWriter, Serializer, joint_state
from rig.base import contract
from rig.cli import analyze as analyze_cli
from rig.cli import bag as bag_cli


@pytest.fixture(scope="module")
def bag_path(tmp_path_factory):
    return write_synthetic(tmp_path_factory.mktemp("an") / "synthetic")


def _run_cli(capsys, *argv):
    p = argparse.ArgumentParser(prog="rig")
    sub = p.add_subparsers(dest="command", required=True)
    analyze_cli.register(sub)
    bag_cli.register(sub)
    args = p.parse_args(list(map(str, argv)))
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_analyze_json_and_report(capsys, bag_path, tmp_path):
    code, out, _err = _run_cli(
        capsys, "analyze", bag_path, "--json", "--csv", tmp_path / "x.csv", "--plots", tmp_path / "p"
    )
    assert code == 0
    r = json.loads(out)
    assert r["l2_deg"] == pytest.approx(sampled_l2(0.0, DURATION), rel=1e-12)
    code, out, _err = _run_cli(capsys, "analyze", bag_path, "--json", "--rule", "trapezoid")
    assert code == 0 and json.loads(out)["l2_deg"] == pytest.approx(closed_l2(0.0, DURATION), rel=1e-6)
    code, out, _err = _run_cli(capsys, "analyze", bag_path)
    assert code == 0 and "L²[q̃]" in out
    code, out, _err = _run_cli(capsys, "compare", bag_path, bag_path, "--json")
    assert code == 0 and len(json.loads(out)["rows"]) == 2


def test_cli_bad_input_is_one_line_exit_2(capsys, tmp_path, bag_path):
    no_status = tmp_path / "no_status"
    with BagWriter(no_status) as w:
        ser = Serializer()
        w.write(
            contract.TRUE_JOINT_STATES,
            1,
            ser("sensor_msgs/msg/JointState", joint_state(1, NAMES, [0] * 3, [0] * 3, [0] * 3)),
            type_name="sensor_msgs/msg/JointState",
        )
    no_truth = tmp_path / "no_truth"
    with BagWriter(no_truth) as w:
        w.write(
            STATUS, 1, Serializer()("std_msgs/msg/String", {"data": status("pd", QD)}), type_name="std_msgs/msg/String"
        )
    cut = tmp_path / "cut"
    cut.mkdir()
    data = (bag_path / "synthetic_0.mcap").read_bytes()
    (cut / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    (tmp_path / "empty").mkdir()
    cases = [
        (["analyze", tmp_path / "missing"], "no such file"),
        (["analyze", tmp_path / "empty"], "not a bag"),
        (["analyze", cut], "rig recover"),
        (["analyze", no_status], STATUS),
        (["analyze", no_truth], contract.TRUE_JOINT_STATES),
        (["analyze", bag_path, "--window", "8", "9"], "window"),
        (["compare", bag_path, tmp_path / "missing"], "no such file"),
        (["info", cut], "rig recover"),
    ]
    for argv, needle in cases:
        code, _out, err = _run_cli(capsys, *argv)
        assert code == 2, argv
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("rig: error:") and needle in lines[0], (argv, err)
