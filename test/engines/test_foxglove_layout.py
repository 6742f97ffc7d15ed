"""docs/foxglove_layout.json is the generated layout (rig/engines/foxglove_layout.py) and shows what it says."""

import json

import pytest

from rig.base import contract

from helpers import BUAP, REPO

pytest.importorskip("foxglove.layouts")

from rig.engines.foxglove_layout import TRACKING_TOPIC, layout_json, tracking_script

COMMITTED = REPO / "docs" / "foxglove_layout.json"


def test_committed_layout_equals_the_generated_one():
    assert COMMITTED.read_text() == layout_json(), (
        "regenerate: python -m rig.engines.foxglove_layout > docs/foxglove_layout.json"
    )


def test_layout_shows_the_arm_the_tracking_the_torque_limits_and_the_diagnostics():
    text = COMMITTED.read_text()
    data = json.loads(text)
    panels = {p for p in ("ThreeDee", "Plot", "RawMessages", "DiagnosticsSummary") if f'"panelType": "{p}"' in text}
    assert len(panels) == 4 and "/robot_description" in text and '"fixedFrame": "base_link"' in text
    script = next(iter(data["userScripts"].values()))["sourceCode"]
    assert script == tracking_script(BUAP)
    assert json.dumps(BUAP["torque_limit_nm"]) in script  # the limits come from the robot file
    assert contract.TRUE_JOINT_STATES in script and contract.controller_topic(contract.CONTROLLER_STATUS) in script
    for i in range(BUAP["n"]):
        for field in ("q_deg", "q_d_deg", "error_deg", "tau_fraction"):
            assert f"{TRACKING_TOPIC}.{field}[{i}]" in text
