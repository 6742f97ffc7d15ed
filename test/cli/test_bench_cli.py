"""``rig bench`` is a rig command (rig/cli/bench.py)."""

from rig.cli import bench as bench_cli
from rig.cli import build_parser


def test_bench_is_a_rig_command():
    args = build_parser().parse_args(["bench", "--quick", "--json"])
    assert args.quick and args.json and args.func is bench_cli.cmd_bench
