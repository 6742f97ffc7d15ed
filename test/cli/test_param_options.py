"""`rig param`'s --domain-id and --timeout count before and after the action (before, argparse dropped them)."""

import pytest

from rig.cli import build_parser
from rig.cli.param import options_of


@pytest.mark.parametrize(
    "argv",
    [
        ["param", "--domain-id", "97", "--timeout", "2.5", "get", "controller_node", "law"],
        ["param", "get", "controller_node", "law", "--domain-id", "97", "--timeout", "2.5"],
        ["param", "--domain-id", "97", "set", "controller_node", "law", "pd", "--timeout", "2.5"],
    ],
)
def test_options_before_or_after_the_action(argv):
    args = options_of(build_parser("rig.cli.param").parse_args(argv))
    assert (args.domain_id, args.timeout) == (97, 2.5)


def test_defaults_without_options():
    args = options_of(build_parser("rig.cli.param").parse_args(["param", "get", "controller_node", "law"]))
    assert (args.domain_id, args.timeout) == (None, 5.0)
